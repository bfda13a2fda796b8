"""Validation at start: every key known to its schema, every float finite, the plant the experiment was written
for, and every typed config built (:func:`validate`, which returns them as :class:`Settings`); an error raised by
an object built from a config node restated with the config key (:func:`config_errors`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from hydra.errors import InstantiationException
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import InterpolationResolutionError

from esdrl.config.checks import ConfigError, _require_root, _require_writable_folder
from esdrl.config.controller import ControllerConf
from esdrl.config.loggers import LoggingConf
from esdrl.config.plant import PLANTS, PerturbationConf
from esdrl.hparams import DDPGConfig, ReplayConfig


def _key_of_field(node: DictConfig, owner: str | None, name: str, value: Any, path: str) -> str:
    """The dotted key under ``node`` of the field ``name`` whose ``value`` the check of ``owner`` rejected: of the
    nodes holding such a field (breadth first), the first whose schema is named ``owner`` and whose value is
    ``value``, else the first whose value is ``value``, else the first; ``path.name`` if none holds it."""
    found, level = [], [(path, node)]
    while level:
        found += [(f"{where}.{name}", sub) for where, sub in level if name in sub]
        level = [
            (f"{where}.{k}", sub._get_node(k))
            for where, sub in level
            for k in sub
            if isinstance(sub._get_node(k), DictConfig) and not sub._get_node(k)._is_none()
        ]
    rejected = repr(value)

    def holds(sub: DictConfig) -> bool:  # the object may have converted it (a list to a tuple, a float to a tensor)
        return rejected.startswith(repr(sub._get_node(name)._value()))

    for wanted in (lambda sub: getattr(OmegaConf.get_type(sub), "__name__", "") == owner and holds(sub), holds):
        for key, sub in found:
            if wanted(sub):
                return key
    return found[0][0] if found else f"{path}.{name}"


def _named(err: ValueError, node: DictConfig, path: str) -> ConfigError:
    """``err`` named by its config key under ``path``: a structured :class:`ConfigError` of an object built from
    ``node`` gets the key of its field; any other error is stated as raised under ``path``."""
    if isinstance(err, ConfigError):
        if err.structured and err.key is None:
            return err.at(_key_of_field(node, err.owner, err.field, err.value, path))
        return err
    return ConfigError(f"{path}: {err}")


@contextmanager
def config_errors(node: DictConfig, path: str) -> Iterator[None]:
    """Inside, a ``ValueError`` raised by an object built from ``node`` (``ScalarTVEnv``'s ``x_max``) becomes a
    :class:`ConfigError` naming the config key under ``path`` (``plant.x_max``)."""
    try:
        yield
    except ValueError as err:
        named = _named(err, node, path)
        if named is err:
            raise
        raise named from err
    except InstantiationException as err:  # hydra.utils.instantiate wraps the object's own error
        if isinstance(err.__cause__, ValueError):
            raise _named(err.__cause__, node, path) from err
        raise


def unknown_keys(node: DictConfig, path: str = "") -> list[str]:
    """Dotted keys under ``node`` that its schema does not have (``+experiment.seedz=3``: Hydra's ``+`` adds a key
    even to a typed node). Nodes without a dataclass schema (free dicts: supervisors, transforms) take any key."""
    schema = OmegaConf.get_type(node)
    known = {f.name for f in dataclasses.fields(schema)} if dataclasses.is_dataclass(schema) else None
    found = []
    for key in node:
        full = f"{path}.{key}" if path else str(key)
        if known is not None and key not in known:
            found.append(full)
        child = node._get_node(key)
        if child._is_none() or child._is_missing() or child._is_interpolation():
            continue
        children = (
            [(full, child)]
            if isinstance(child, DictConfig)
            else (
                [(f"{full}[{i}]", c) for i, c in enumerate(child._iter_ex(resolve=False)) if isinstance(c, DictConfig)]
                if isinstance(child, ListConfig)
                else []
            )
        )
        for where, sub in children:
            found += unknown_keys(sub, where)
    return found


def _nonfinite(value: Any, path: str) -> list[tuple[str, float]]:
    if isinstance(value, dict):
        return [bad for k, v in value.items() for bad in _nonfinite(v, f"{path}.{k}" if path else str(k))]
    if isinstance(value, list):
        return [bad for i, v in enumerate(value) for bad in _nonfinite(v, f"{path}[{i}]")]
    return [(path, value)] if isinstance(value, float) and not math.isfinite(value) else []


def check_plant_fits(cfg: DictConfig) -> None:
    """The experiment runs on a plant it was written for (its controller and perturbation read that plant's
    keys): ``plant=lebt`` with ``experiment=scalar_tv`` is refused by name, not by a missing interpolation; the
    message names the plants the experiment accepts and the experiments for the plant asked for."""
    from esdrl.config.studies import EXPERIMENT_PLANTS  # the registry imports the schemas this package defines

    name = cfg.experiment.get("name")
    plant = PLANTS.get(cfg.plant.get("_target_"))
    wanted = EXPERIMENT_PLANTS.get(name)
    if wanted is None or plant is None or plant in wanted:
        return
    others = sorted(e for e, p in EXPERIMENT_PLANTS.items() if plant in p)
    runs_on = " or ".join(f"plant={p}" for p in wanted)
    raise ConfigError(
        f"plant={plant} is invalid with experiment={name}, which runs on {runs_on}; allowed: "
        f"{', '.join(f'plant={p}' for p in wanted)}, "
        + (
            f"or an experiment for plant={plant}: {', '.join(others)}"
            if others
            else f"(no study runs on plant={plant})"
        )
    )


@dataclass(frozen=True)
class Settings:
    """The typed configs of a validated run (:func:`validate`): everything a study reads. The plant (its schema,
    e.g. :class:`~esdrl.config.plant.ScalarPlantConf`, whose ``_target_`` names the class) and the perturbations
    (``_target_`` nodes) are built by the study, which knows their batch and seed
    (:func:`esdrl.harness.build.make_plant`)."""

    agent: DDPGConfig
    buffer: ReplayConfig
    controller: ControllerConf
    logging: LoggingConf
    experiment: Any  # the experiment's schema (ScalarTVExperimentConf, ...)
    plant: Any = None  # the plant's schema (ScalarPlantConf, LEBTPlantConf, ...)
    perturbation: PerturbationConf | None = None
    progress: bool = True
    resume: bool = False
    threads: int = 1


def validate(cfg: DictConfig) -> Settings:
    """Check ``cfg`` before any work: every key known to its schema, every float finite, the plant the experiment
    was written for, and every typed config built (their range checks); returns them. Raises :class:`ConfigError`
    naming the config key (``agent.actor_lr``), whatever object checked it."""
    extra = unknown_keys(cfg)
    if extra:
        raise ConfigError(
            f"{extra[0]}={OmegaConf.select(cfg, extra[0])!r} is invalid: no such key; allowed: the "
            f"keys of {extra[0].rpartition('.')[0] or 'the root config'} (esdrl --cfg job lists them)"
        )
    check_plant_fits(cfg)
    _require_root(cfg.threads >= 1, "threads", cfg.threads, "an integer ≥ 1 (torch and numba threads)")
    try:
        resolved = OmegaConf.to_container(cfg, resolve=True)
    except InterpolationResolutionError as err:  # e.g. a plant override under the main job, whose studies choose theirs
        main_job = cfg.experiment.get("name") == "paper"
        hint = (
            (
                "the main job's studies each choose their plant: run one study with it (esdrl experiment=<study> "
                "plant=...) or set it per study with experiment.overrides.<study>=[...]"
            )
            if main_job
            else "a value that the keys it refers to can give"
        )
        raise ConfigError(f"{err.full_key} cannot be resolved ({str(err).splitlines()[0]}); allowed: {hint}") from None
    bad = _nonfinite(resolved, "")
    if bad:
        raise ConfigError(f"{bad[0][0]}={bad[0][1]!r} is invalid; allowed: a finite number")
    built = {}
    for group in ("agent", "buffer", "experiment", "logging", "controller"):
        with config_errors(cfg[group], group):
            built[group] = OmegaConf.to_object(cfg[group])
    for group in ("plant", "perturbation"):  # their schemas' checks (the objects are built by the study)
        with config_errors(cfg[group], group):
            built[group] = OmegaConf.to_object(cfg[group])
    controller = built["controller"]
    unknown = [c for c in cfg.experiment.get("controllers", []) if c not in controller.supervisors]
    if unknown:
        raise ConfigError(
            f"experiment.controllers={list(cfg.experiment.controllers)} names {unknown}; "
            f"allowed: {sorted(controller.supervisors)} (controller.supervisors)"
        )
    dt, horizon = cfg.plant.get("dt"), cfg.experiment.get("horizon_s")
    if dt is not None and horizon is not None:
        _require_root(horizon >= dt, "experiment.horizon_s", horizon, f"≥ plant.dt = {dt:g} s (one control step)")
    if dt is not None:
        _require_sampled(cfg, float(dt))
    _require_known_studies(cfg.experiment.get("studies"))
    ship_to = cfg.experiment.get("ship_to")
    if ship_to:
        _require_writable_folder("experiment.ship_to", str(ship_to))
    return Settings(**built, progress=bool(cfg.progress), resume=bool(cfg.resume), threads=int(cfg.threads))


def _require_known_studies(studies) -> None:
    """Every name of the main job's ``experiment.studies`` is a study of :data:`esdrl.config.studies.STUDIES` (the main
    job itself excepted)."""
    if studies is None:
        return
    from esdrl.config.studies import EXPERIMENT_PLANT  # the table imports the experiment schemas this package defines

    _require_root(
        all(s in EXPERIMENT_PLANT for s in studies),
        "experiment.studies",
        list(studies),
        f"one or more distinct names of {sorted(EXPERIMENT_PLANT)}",
    )


def _require_sampled(cfg: DictConfig, dt: float) -> None:
    """A time variation b(t) = b0·cos(2πft) sampled every ``dt`` is what it claims only below the Nyquist
    frequency 1/(2·dt): at f = 1/dt every sample is b0 and the "time-varying" plant is stationary."""
    nyquist = 1.0 / (2.0 * dt)
    for key in ("f_values", "train_f"):
        value = cfg.experiment.get(key)
        values = list(value) if isinstance(value, (list, ListConfig)) else [] if value is None else [value]
        fast = [f for f in values if f >= nyquist]
        _require_root(
            not fast,
            f"experiment.{key}",
            values if key == "f_values" else value,
            f"frequencies below the Nyquist limit 1/(2·plant.dt) = {nyquist:g} Hz (above it b(t) "
            f"sampled every {dt:g} s aliases: {fast} Hz would not be the plant it names)",
        )
