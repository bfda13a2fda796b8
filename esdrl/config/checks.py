"""The checks every schema runs and the error they raise: a value no run could honour, named by its config key."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from esdrl.errors import ConfigError
from esdrl.errors import require as _require


def _require_writable_folder(key: str, value: str) -> None:
    """``value`` can become a folder this process writes into: its nearest existing ancestor is a writable folder
    (a path under a file, or in a read-only place, is refused now, not after hours of training)."""
    path = Path(value).expanduser()
    ancestor = path
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError(
            f"{key}={value!r} is invalid: {ancestor} is a file, so no folder can be made under it; "
            "allowed: a folder path (it is created if missing)"
        )
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(
            f"{key}={value!r} is invalid: {ancestor} is not writable; allowed: a folder this user can write into"
        )


def _require_fresh(conf, where: str, what: str, script: str) -> None:
    """A study whose options were chosen by measurement reports only fresh ``what``: ``conf.seed`` may equal
    ``conf.tuning_seed`` (the seed they were chosen on) only with ``conf.tuning`` (``script`` runs there)."""
    _require(
        conf.tuning or conf.seed != conf.tuning_seed,
        where,
        "seed",
        conf.seed,
        f"any seed but tuning_seed = {conf.tuning_seed}, the {what} the options were chosen on (their numbers "
        f"would overstate the options; {script} runs there with tuning=true)",
    )
    _require(
        not conf.tuning or conf.seed == conf.tuning_seed,
        where,
        "tuning",
        conf.tuning,
        f"false, or true with seed = tuning_seed = {conf.tuning_seed}",
    )


def _require_root(ok: bool, key: str, value: Any, allowed: str) -> None:
    """Raise :class:`ConfigError` for the config key ``key`` unless ``ok`` (a check across keys of the root)."""
    if not ok:
        raise ConfigError(key=key, value=value, allowed=allowed)
