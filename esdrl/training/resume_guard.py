"""Resume only what a checkpoint can honour: the composed config is stored with the checkpoint, and a resume
under different settings is refused, naming every differing key.

Without this guard a resumed run keeps the optimisers' old learning rates while ``.hydra/config.yaml`` records the
new ones, and a changed network fails deep inside ``load_state_dict``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from esdrl.errors import UserError


class ResumeRefused(UserError, ValueError):
    """``resume=true`` on a checkpoint written under other settings (or storing none): the message lists them."""


RESUME_MAY_CHANGE = ("total_frames", "progress", "logging", "threads", "resume", "eval", "ship_to", "ship_note")
"""Config keys that may differ on resume: a key is exempt when any part of its dotted name is one of these
(``experiment.train.total_frames``, ``logging.backend``, ``experiment.train.progress``; the final evaluation and
the shipping of an actor happen after training, ``experiment.eval.*``, ``experiment.ship_to``)."""


def config_snapshot(cfg: DictConfig | Mapping) -> dict:
    """The composed config as plain, resolved containers (what a checkpoint stores: loadable with
    ``weights_only``)."""
    return OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)


def _flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(value, Mapping):
        flat: dict[str, Any] = {}
        for key, sub in value.items():
            flat.update(_flatten(sub, f"{prefix}.{key}" if prefix else str(key)))
        return flat if flat or not prefix else {prefix: {}}
    return {prefix: value}


def changed_keys(stored: Mapping, current: Mapping, may_change: Iterable[str] = RESUME_MAY_CHANGE) -> list[str]:
    """Dotted keys whose values differ between ``stored`` and ``current`` (present in one only counts), except
    those exempt by ``may_change``."""
    exempt = set(may_change)
    old, new = _flatten(stored), _flatten(current)
    return sorted(
        key
        for key in old.keys() | new.keys()
        if old.get(key, "<absent>") != new.get(key, "<absent>") and not exempt & set(key.split("."))
    )


def check_resume_config(
    stored: Mapping | None,
    current: DictConfig | Mapping,
    path: str | Path,
    may_change: Iterable[str] = RESUME_MAY_CHANGE,
) -> None:
    """Raise :class:`ResumeRefused` if the checkpoint at ``path`` was written under settings other than ``current``,
    listing each differing key with its stored and current value; ``stored`` ``None`` (a checkpoint written
    before configs were stored) is refused too."""
    if stored is None:
        raise ResumeRefused(
            f"resume=true: checkpoint {path} stores no config, so its settings cannot be checked; "
            "allowed: resume a checkpoint that stores its config, or resume=false"
        )
    old, new = _flatten(stored), _flatten(config_snapshot(current))
    diff = changed_keys(stored, config_snapshot(current), may_change)
    if diff:
        shown = "; ".join(f"{k}: {old.get(k, '<absent>')!r} -> {new.get(k, '<absent>')!r}" for k in diff)
        raise ResumeRefused(
            f"resume=true: checkpoint {path} was written with other settings ({shown}); allowed to change on "
            f"resume: {', '.join(may_change)} — resume with the stored values, or start a new run folder"
        )
