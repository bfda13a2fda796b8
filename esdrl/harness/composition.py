"""How the main job composes its studies: each exactly as ``esdrl experiment=<study>`` would, under the run's root
switches and ``experiment.overrides.<study>``; the settings that differ from the defaults (the report's header); and
the refusal of a root override of a group the studies compose themselves."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, OmegaConf

from esdrl.config import CONF_DIR, ConfigError

ROOT_SWITCHES = ("threads", "progress", "resume")
"""Root keys of the main job handed to every study (and the ``logging`` group)."""


@contextmanager
def hydra_context() -> Iterator[None]:
    """Hydra's config search path: the running app's (``esdrl``), or the project's ``conf/`` when called as a
    library."""
    if GlobalHydra.instance().is_initialized():
        yield
        return
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        yield


def study_config(cfg: DictConfig, name: str) -> DictConfig:
    """Study ``name`` composed as ``esdrl experiment=<name>`` with ``experiment.overrides.<name>``, under this run's
    root switches and logging."""
    overrides = [
        f"experiment={name}",
        *(f"{k}={str(cfg[k]).lower()}" for k in ROOT_SWITCHES),
        *cfg.experiment.overrides.get(name, []),
    ]
    with hydra_context():
        study = compose(config_name="config", overrides=overrides)
    study.logging = cfg.logging
    return study


NOT_SETTINGS = ("hydra", "progress", "resume", "logging", "experiment.workers")
"""Keys (and the keys under them) that change how a run shows, logs or spreads itself, not its numbers: left out
of the report's overrides."""


def _leaves(node, prefix: str = "") -> dict:
    if isinstance(node, dict):
        return {k: v for key, value in node.items() for k, v in _leaves(value, f"{prefix}{key}.").items()}
    return {prefix[:-1]: node}


def overrides_from_defaults(cfg: DictConfig) -> list[str]:
    """Every setting of ``cfg`` that differs from the main job's defaults, as ``key=value`` (sorted; lists compared
    whole), leaving out :data:`NOT_SETTINGS`: what the report must say about how it was run, whether the overrides
    came from the command line or from a caller's compose."""
    with hydra_context():
        default = compose(config_name="config")
    mine, theirs = (
        {
            k: v
            for k, v in _leaves(OmegaConf.to_container(c, resolve=True)).items()
            if not any(k == n or k.startswith(n + ".") for n in NOT_SETTINGS)
        }
        for c in (cfg, default)
    )
    keys = sorted(set(mine) | set(theirs))
    return [f"{k}={mine.get(k, '<unset>')}" for k in keys if mine.get(k, "<unset>") != theirs.get(k, "<unset>")]


STUDY_GROUPS = ("plant", "perturbation", "controller", "agent", "buffer")
"""Groups each study composes for itself: a root override of one would reach no study, so it is refused."""


def refuse_root_study_overrides(overrides: list[str], studies: list[str]) -> None:
    """The main job hands its studies only :data:`ROOT_SWITCHES` and ``logging``; a root override of a group a study
    composes itself (``controller.es.k=5``, ``agent=...``) would be accepted and dropped, so it is refused in one
    line that says how to give it to a study (``experiment.overrides.<study>``). ``overrides``: the command line's
    (the CLI passes them: one equal to the main job's default reaches no study either), or, called as a library,
    the settings that differ from the defaults (:func:`overrides_from_defaults`)."""

    def group(override: str) -> str:
        return override.lstrip("+~").removeprefix("override ").split("=", 1)[0].split(".")[0].split("/")[0]

    routed = [o for o in overrides if group(o) in STUDY_GROUPS]
    if routed:
        raise ConfigError(
            f"{routed[0]} is invalid for the main job: each study composes its own {group(routed[0])}; "
            f"allowed: experiment.overrides.<study>=['{routed[0]}'] for each study that should get it "
            f"({', '.join(studies)}), or esdrl experiment=<study> {routed[0]}"
        )
