"""The paper's "Solutions of the KV equations" figure: X(z), Y(z) with the G(z) profile beneath, for one setting."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from esdrl.config import Settings
from esdrl.harness.figures import plot_kv_solution
from esdrl.harness.metrics import write_metrics
from esdrl.plants.lebt.kernel import KVStatus, solve_kv
from esdrl.plants.lebt.lattice import load_lattice

log = logging.getLogger(__name__)


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Solve the nominal setting (scaled by ``experiment.scale``) and plot it into ``figures/kv_solution.png``."""
    lattice = load_lattice(settings.plant.lattice)
    gradients = np.asarray(lattice.quad_nominal) * float(settings.experiment.scale)
    result = solve_kv(lattice, gradients)
    figure = plot_kv_solution(lattice, gradients, lattice.init_nominal, run_dir / "figures" / "kv_solution.png")
    traj = result.traj[0]
    summary = {
        "experiment": "lebt_kv",
        "status": KVStatus(int(result.status[0])).name,
        "x_peak_mm": float(traj[0].max() * 1e3),
        "y_peak_mm": float(traj[1].max() * 1e3),
        "x_mean_mm": float(result.x_mean[0] * 1e3),
        "y_mean_mm": float(result.y_mean[0] * 1e3),
        "r_max_mm": float(lattice.r_max * 1e3),
    }
    summary = write_metrics(run_dir / "metrics.json", summary)
    log.info("wrote %s", figure)
    return summary
