"""Score a FetchPush actor on fresh stationary-goal episodes, beside the zero-action policy on the same episodes.

``esdrl experiment=fetch_eval [experiment.actor=<actor.pt>] [experiment.episodes=N] [experiment.seed=S]`` — the
shipped actor by default, so anyone can check its manifest's numbers on episodes of their own. Writes
``metrics.json``: for the actor and for a = 0, the reach rate (some step with d1 < 0.05 m), the success rate
(d2 < 0.05 m at the last step), the success-at-any-step rate and the mean final d1, d2.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from esdrl import keys
from esdrl.config import Settings
from esdrl.harness.fetch_actor import evaluate_with_floor, load_actor
from esdrl.harness.metrics import write_metrics
from esdrl.training.policies import shipped_path

log = logging.getLogger(__name__)


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    exp = settings.experiment
    path = shipped_path(exp.actor)
    actor = load_actor(path, out_key=keys.ACTION)
    metrics = evaluate_with_floor(settings.plant, actor, exp, progress=settings.progress)
    result = {
        "experiment": "fetch_eval",
        "actor": str(path),
        "episodes": int(exp.episodes),
        "steps": int(exp.steps),
        "seed": int(exp.seed),
        "metrics": metrics,
    }
    write_metrics(run_dir / "metrics.json", result)
    log.info("fetch_eval: %s", metrics)
    return result
