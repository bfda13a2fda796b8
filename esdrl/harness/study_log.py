"""A finished study as a wandb run (``logging=wandb``): the resolved config as the run's config, the study's numbers
as its summary, every figure of its run folder as an image and, for the main job, the claims table.

Offline unless ``WANDB_MODE`` says otherwise: the run lands in ``<run dir>/wandb/offline-run-*`` and nothing is
sent (``wandb sync`` it later). The main job logs each of its studies as its own run, grouped under the main job's
run folder, and its claims in a run of its own. A study that cannot log (wandb missing, or failing to start) says
so once and carries on: logging never costs a result. Training studies keep their training curves in the run
TorchRL's ``WandbLogger`` writes while they train.
"""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)

CLAIM_COLUMNS = ("claim", "section", "paper", "value", "verdict", "why")


def summary_numbers(result, prefix: str = "") -> dict[str, float]:
    """The finite numbers of a study's results as flat ``a/b/c`` keys (lists — per-seed and per-episode values — are
    left to the run folder's metrics.json)."""
    if isinstance(result, dict):
        return {k: v for key, value in result.items() for k, v in summary_numbers(value, f"{prefix}{key}/").items()}
    if isinstance(result, bool) or not isinstance(result, (int, float)) or not math.isfinite(result):
        return {}
    return {prefix[:-1]: float(result)}


def log_study(cfg: DictConfig, run_dir: Path, name: str, result: dict, group: str | None = None) -> Path | None:
    """With ``logging.backend=wandb``, one wandb run for study ``name`` finished in ``run_dir``; returns the run's
    folder (``None`` without wandb logging, or if wandb could not start, which is logged once)."""
    if cfg.logging.backend != "wandb":
        return None
    try:
        import wandb

        run = wandb.init(
            project=cfg.logging.project,
            name=name,
            group=group,
            dir=str(run_dir),
            mode=os.environ.get("WANDB_MODE", "offline"),
            config=OmegaConf.to_container(cfg, resolve=True),
            settings=wandb.Settings(silent=True),
            reinit="create_new",
        )
    except Exception as err:  # wandb missing or refusing to start: say so, keep the results
        log.warning(
            "logging=wandb: %s could not start a wandb run (%s: %s); its results are in %s",
            name,
            type(err).__name__,
            err,
            run_dir,
        )
        return None
    try:
        run.summary.update(summary_numbers(result))
        images = {f"figures/{png.stem}": wandb.Image(str(png)) for png in sorted(Path(run_dir).glob("figures/*.png"))}
        claims = result.get("claims") if isinstance(result, dict) else None
        if claims:
            images["claims"] = wandb.Table(
                columns=list(CLAIM_COLUMNS), data=[[str(row.get(c, "")) for c in CLAIM_COLUMNS] for row in claims]
            )
        if images:
            run.log(images)
        return Path(run.dir).parent
    finally:
        run.finish()
