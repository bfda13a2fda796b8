"""Quality of an LEBT actor against a direct optimiser, beam by beam (``esdrl experiment=lebt_eval``).

``experiment.beams`` initial beams are drawn from the Phase III box (X, Y ~ U[1.5, 4.5] mm, X', Y' ~ U[−10, 10]
mrad) with ``experiment.seed``; nominal lattice, no perturbation, Q(0) = the nominal setting. For each beam:

* actor: the reward of the actor's setting, one step from Q(0) (Q(1) = Q(0) + û(o(0)), the paper's u_RL);
* optimiser: the best reward a batched (1+λ) evolution strategy finds for that beam — the calibration script's
  (``scripts/lebt_reward_calibration.py``: multiplicative Gaussian steps from nominal, step size ×1.5 on success,
  ×0.7 otherwise, failed solves score 0) — restricted to the settings the actor can reach (Q(0) ± the plant's
  ``relative_range``, inside the gradient limits), so the ratio measures the actor, not its action range;
* nominal: the reward of Q(0) itself;
* closed loop: the actor's runtime law applied ``closed_loop_steps`` times in a row on the same beam
  (Q(t+1) = Q(0) + û(o(t)), o(t) the profile of the setting the actor itself chose), as the robustness study runs
  it: the reward of each step against the same optimum, and the solver failures along the way. A policy that
  maps only the nominal setting's profile well scores high one step from Q(0) and collapses here.

Writes ``metrics.json``: per-beam rewards and ratios actor/optimiser and nominal/optimiser, their median, 10th
percentile and mean, the actor's solver failures, and the closed-loop ratios (median and 10th percentile per step,
and over the last step).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from omegaconf import DictConfig

from esdrl import keys
from esdrl.config import Settings
from esdrl.harness.lebt_actor import load_actor
from esdrl.harness.lebt_actor_eval import evaluate_actor, meets_target

log = logging.getLogger(__name__)


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:

    exp = settings.experiment
    actor = load_actor(exp.actor, out_key=keys.ACTION)
    metrics = evaluate_actor(
        settings.plant, actor, exp.beams, exp.seed, exp.generations, exp.lam, exp.optimiser_seed, exp.closed_loop_steps
    )
    metrics["meets_target"] = meets_target(metrics)
    result = {"experiment": "lebt_eval", "actor": str(exp.actor), "metrics": metrics}
    (run_dir / "metrics.json").write_text(json.dumps(result, indent=2))
    summary = {
        k: metrics[k]
        for k in ("ratio_actor_to_optimiser", "ratio_nominal_to_optimiser", "actor_failures", "meets_target")
    }
    summary["closed_loop"] = {k: metrics["closed_loop"][k] for k in ("steps", "failures", "ratio_last_step")}
    log.info("lebt_eval: %s", summary)
    return {"experiment": "lebt_eval", "metrics": summary}
