"""Wiring from config to objects: plants, transforms, controllers, loggers. Experiments call only these.

One rule builds every object the config chooses the class of: ``hydra.utils.instantiate`` on a ``_target_`` node,
written in the YAML (plants, transforms, measurements) or made by the typed schema from the name of a closed set's
member (``SupervisorConf.target``, ``LoggingConf.target``). Hyperparameters come typed from
:func:`esdrl.config.validate` (:class:`~esdrl.config.Settings`) and go to the one class that takes them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded
from torchrl.envs import Compose, EnvBase, Transform, TransformedEnv

from esdrl import keys
from esdrl.config import SUPERVISORS, ConfigError, ControllerConf, LoggingConf, Settings, SupervisorConf, config_errors
from esdrl.control import BoundedES, HybridPolicy, Supervisor, SupervisorBank, Threshold
from esdrl.control.feasibility import FeasibleScaling, Predictor, SafetyLimit
from esdrl.training.policies import actor_file_errors


def config_node(conf) -> DictConfig:
    """``conf`` as a config node: a typed settings dataclass (``settings.plant``) or a node already."""
    return conf if isinstance(conf, DictConfig) else OmegaConf.structured(conf)


def make_plant(plant_cfg, batch_size: int, seed: int, **overrides) -> EnvBase:
    """Instantiate the plant named by ``plant_cfg._target_`` (its typed settings, ``settings.plant``, or a config
    node) with ``batch_size`` envs (``overrides`` replace config arguments)."""
    return instantiate(config_node(plant_cfg), batch_size=batch_size, seed=seed, **overrides)


def make_perturbations(perturbation_cfg, overrides: dict | None = None) -> list[Transform]:
    """The time-variation transforms of ``perturbation_cfg`` (``settings.perturbation`` or a config node), in order;
    ``overrides[name]`` replaces arguments (e.g. one frequency per env)."""
    perturbation_cfg = config_node(perturbation_cfg)
    overrides = overrides or {}
    unknown = set(overrides) - set(perturbation_cfg.transforms)
    if unknown:
        raise ValueError(
            f"perturbation.transforms has no {sorted(unknown)}; it has {sorted(perturbation_cfg.transforms)}"
        )
    return [
        instantiate(spec, **overrides.get(name, {}))
        for name, spec in OmegaConf.to_container(perturbation_cfg.transforms, resolve=True).items()
    ]


def with_transforms(env: EnvBase, *transforms: Transform) -> TransformedEnv:
    """``env`` wrapped in the given transforms, in order."""
    return TransformedEnv(env, Compose(*transforms)) if transforms else TransformedEnv(env)


def plant_predictor(env: EnvBase) -> Predictor | None:
    """The plant's ``predict`` (what an action would do now, without applying it), if the plant has one: the
    LEBT's (``LEBTEnv.predict``); ``env`` may be the plant or a TransformedEnv around it."""
    return getattr(getattr(env, "base_env", env), "predict", None)


def make_supervisor(conf: SupervisorConf, predictor: Predictor | None = None, what: str = "supervisor") -> Supervisor:
    """A supervisor from its config (``kind``: :data:`esdrl.config.SUPERVISORS` names the class); a predictive
    kind gets ``predictor`` (:func:`plant_predictor`)."""
    if not SUPERVISORS[conf.kind].predictive:
        return instantiate(conf.target())
    return instantiate(conf.target(), predictor=_require_predictor(predictor, conf, what))


def _require_predictor(predictor: Predictor | None, conf: SupervisorConf, what: str) -> Predictor:
    if predictor is None:
        raise ConfigError(
            f"{what}: kind={conf.kind!r} (or a checked warm start / recovery) needs a plant that "
            "predicts an action's outcome (a predict method, as the LEBT's); allowed on this plant: "
            "kinds without prediction and no recovery_scales / warm_start_checked"
        )
    return predictor


def es_adjustments(
    conf: SupervisorConf, controller: ControllerConf, predictor: Predictor | None, what: str
) -> list[FeasibleScaling]:
    """The modules between the supervisor and ES that ``conf`` asks for: the warm start's scaling of u_RL
    (``warm_start_scales``) and the recovery after a failed ES step (``recovery_scales``)."""
    limit = SafetyLimit([keys.from_dotted(k) for k in conf.keys], conf.threshold) if conf.keys else None
    out = []
    if conf.warm_start_scales:
        check = _require_predictor(predictor, conf, what) if conf.warm_start_checked else None
        out.append(
            FeasibleScaling(
                keys.ACTION_RL, keys.ES_START, conf.warm_start_scales, "handoff", check, limit if check else None
            )
        )
    if conf.recovery_scales:
        track = controller.key("track_key")
        if track is None:
            raise ConfigError(
                f"{what}: recovery_scales={list(conf.recovery_scales)} needs controller.track_key "
                "(the setting in force it scales); allowed: recovery_scales=[] without a track_key"
            )
        out.append(
            FeasibleScaling(
                track, keys.ES_TRACK, conf.recovery_scales, "failed", _require_predictor(predictor, conf, what), limit
            )
        )
    return out


def make_es(controller: ControllerConf, init_key=None, track_key=None, cost_key=None, changes=None) -> BoundedES:
    """Bounded ES from ``controller.es`` (with ``changes`` to its fields, a controller's own ``es``), warm-started
    from ``init_key`` on engagement, following ``track_key`` (default ``controller.track_key``, if set) as its θ(t),
    climbing ``cost_key`` (default ``controller.cost_key``, else the plant's objective)."""
    cost_key = cost_key or controller.key("cost_key") or keys.OBJECTIVE
    config = dataclasses.replace(controller.es, **changes) if changes else controller.es
    return BoundedES(config, cost_key=cost_key, init_key=init_key, track_key=track_key or controller.key("track_key"))


def make_measurement(controller: ControllerConf) -> tuple:
    """The transform that writes ``controller.cost_key`` (``controller.measurement``, a ``_target_``), if any."""
    spec = controller.measurement
    return (instantiate(spec),) if spec else ()


def make_controller(
    name: str, controller: ControllerConf, actor: TensorDictModuleBase | None, predictor: Predictor | None = None
) -> HybridPolicy:
    """The hybrid chain for controller ``name`` (a key of ``controller.supervisors``).

    Controllers that ever use RL need ``actor`` (writing ``action_rl``); the warm start of ES then reads the
    RL action at every RL → ES handoff. A predictive supervisor, a checked warm start and a recovery need the
    plant's ``predictor`` (:func:`plant_predictor`).
    """
    sup_cfg = controller.supervisors[name]
    path = f"controller.supervisors.{name}"
    what = f"{path} (kind {sup_cfg.kind!r})"
    return _hybrid(
        make_supervisor(sup_cfg, predictor, what),
        sup_cfg.uses_rl,
        controller,
        actor,
        what,
        es_adjustments(sup_cfg, controller, predictor, what),
        sup_cfg,
        path,
    )


def _hybrid(
    supervisor: Supervisor,
    rl: bool,
    controller: ControllerConf,
    actor: TensorDictModuleBase | None,
    what: str,
    adjust: Sequence[FeasibleScaling] = (),
    own: SupervisorConf | None = None,
    path: str = "controller",
) -> HybridPolicy:
    """The chain around ``supervisor``: with the actor and ES warm-started from its action where RL ever drives
    (``rl``), else ES alone from ``controller.init_key``; ``adjust`` (:func:`es_adjustments`) between the
    supervisor and ES; ``own``: the controller's own config at ``path`` (its ES cost key, ES changes and mix)."""
    if rl and actor is None:
        raise ValueError(f"{what} needs a trained actor")
    outs = {m.out_key for m in adjust}
    init_key = (keys.ES_START if keys.ES_START in outs else keys.ACTION_RL) if rl else controller.key("init_key")
    es = own_es(controller, own, path, init_key=init_key, track_key=keys.ES_TRACK if keys.ES_TRACK in outs else None)
    return HybridPolicy(supervisor, es, actor if rl else None, adjust, own.mix if own else "switch")


def own_es(
    controller: ControllerConf, own: SupervisorConf | None, path: str, init_key=None, track_key=None
) -> BoundedES:
    """:func:`make_es` with a controller's own ES changes and cost key (``own``, the config at ``path``; none for
    ``None``), a bad change named by its key (``<path>.es.k``)."""
    cost_key = None if own is None or own.cost_key is None else keys.from_dotted(own.cost_key)
    changes = dict(own.es) if own else {}
    with config_errors(OmegaConf.create({"es": changes}), path):
        return make_es(controller, init_key=init_key, track_key=track_key, cost_key=cost_key, changes=changes or None)


def check_bankable(controller: ControllerConf) -> None:
    """Controllers can share one ES (:func:`make_controller_bank`) only in the feedback form at constant amplitude."""
    es_cfg = controller.es
    if es_cfg.form != "feedback" or es_cfg.amplitude != "constant":
        raise ConfigError(
            f"controller.es.form={es_cfg.form!r} (amplitude {es_cfg.amplitude!r}) is invalid "
            "for controllers batched in one env; allowed: form=feedback with amplitude=constant"
        )


def make_controller_bank(
    names: Sequence[str], controller: ControllerConf, actor: TensorDictModuleBase | None, group: torch.Tensor
) -> HybridPolicy:
    """Controllers ``names`` in one hybrid chain: env i runs the supervisor of ``names[group[i]]``
    (:class:`~esdrl.control.SupervisorBank`), so they all step in one batched env.

    They share one ES, which is exact only where ES's output does not depend on its warm start: the feedback form
    with a constant amplitude (the 1-D plant's ES)."""
    check_bankable(controller)
    supervisors = [make_supervisor(controller.supervisors[name]) for name in names]
    return _hybrid(
        SupervisorBank(supervisors, group), uses_rl(controller, names), controller, actor, f"controllers {list(names)}"
    )


def check_controller(name: str, controller: ControllerConf, env: EnvBase) -> None:
    """Build controller ``name``'s supervisor and ES (their own checks), and check that a threshold supervisor can
    switch both ways on ``env``: for a watched key with bounded values (the scalar plant's V ∈ [0, 1]) the
    threshold and the return point (threshold ± hysteresis) must lie inside the bounds, else ES latches on (or
    never engages)."""
    sup_cfg = controller.supervisors[name]
    what = f"controller.supervisors.{name}"
    predictor = plant_predictor(env)
    supervisor = make_supervisor(sup_cfg, predictor, what)
    es_adjustments(sup_cfg, controller, predictor, what)
    own_es(controller, sup_cfg, what)
    if not isinstance(supervisor, Threshold):
        return
    below = sup_cfg.es_when == "below"
    back = supervisor.threshold + (supervisor.hysteresis if below else -supervisor.hysteresis)
    for key in supervisor.watch:
        spec = env.full_observation_spec.get(key, None)
        if not isinstance(spec, Bounded):
            continue
        dotted = key if isinstance(key, str) else ".".join(key)
        low, high = float(spec.space.low.min()), float(spec.space.high.max())
        if not low < supervisor.threshold < high:
            raise ConfigError(
                f"controller.supervisors.{name}.threshold={supervisor.threshold!r} is invalid: "
                f"{dotted} lies in [{low:g}, {high:g}]; allowed: a threshold inside it"
            )
        if not (back < high if below else back > low):
            raise ConfigError(
                f"controller.supervisors.{name}.hysteresis={supervisor.hysteresis!r} is invalid: ES hands back to "
                f"RL only once {dotted} {'>' if below else '<'} {back:g}, outside [{low:g}, {high:g}], so ES "
                f"stays on for good; allowed: hysteresis < "
                f"{(high - supervisor.threshold) if below else (supervisor.threshold - low):g}"
            )


def uses_rl(controller: ControllerConf, names: Sequence[str]) -> bool:
    """Whether any controller of ``names`` ever runs the DDPG actor (:attr:`SupervisorConf.uses_rl`)."""
    return any(controller.supervisors[name].uses_rl for name in names)


def hybrids(controller: ControllerConf, names: Sequence[str]) -> list[str]:
    """The controllers of ``names`` that use both RL and ES (a supervisor other than always-RL and always-ES): the
    ones paired with each of their parts, and whose switch β(t) is worth a figure."""
    return [n for n in names if controller.supervisors[n].uses_rl and controller.supervisors[n].kind != "always_rl"]


def check_study(
    settings: Settings,
    build_plant: Callable[[], EnvBase],
    perturbation_overrides: Sequence[dict | None] = (None,),
) -> None:
    """A study's preflight: build its plant (``build_plant``, one env), its perturbations (once per entry of
    ``perturbation_overrides``), the controller's measurement, and every controller of ``experiment.controllers``
    on that env (:func:`check_controller`), so a bad value fails in seconds, named by its config key."""
    with config_errors(config_node(settings.plant), "plant"):
        plant = build_plant()
    with config_errors(config_node(settings.perturbation), "perturbation"):
        drifts = [make_perturbations(settings.perturbation, overrides) for overrides in perturbation_overrides]
    with config_errors(config_node(settings.controller), "controller"):
        env = with_transforms(plant, *drifts[-1], *make_measurement(settings.controller))
        for name in getattr(settings.experiment, "controllers", []):
            check_controller(name, settings.controller, env)
    env.close()


def require_files(key: str, value, paths: Sequence[Path], alternative: str) -> None:
    """Every path of ``paths`` (what config ``key`` = ``value`` names) exists, else a :class:`ConfigError` naming
    the key, the first missing file and ``alternative``."""
    missing = [Path(p) for p in paths if not Path(p).exists()]
    if missing:
        raise ConfigError(
            f"{key}={value!r} is invalid: {missing[0]} does not exist"
            f"{f' ({len(missing)} files missing)' if len(missing) > 1 else ''}; allowed: {alternative}"
        )


def check_actor_files(
    key: str, value, paths: Sequence[Path], alternative: str, load: Callable, build_plant: Callable[[], EnvBase]
) -> None:
    """What a study will load, loaded now: every actor file of ``paths`` (config ``key`` = ``value``) exists
    (:func:`require_files`), matches its manifest and loads (``load``), and acts on the plant's first observation
    (``build_plant``: one env) — a damaged, replaced or other plant's actor fails here, naming its file, not after
    the studies before it ran."""
    require_files(key, value, paths, alternative)
    env = build_plant()
    try:
        observation = env.reset()
        for path in paths:
            actor = load(path)
            with actor_file_errors(path, "does not fit this study's plant"), torch.no_grad():
                actor(observation.clone())
    finally:
        env.close()


def make_logger(logging_cfg: LoggingConf | DictConfig, run_dir: Path, exp_name: str):
    """A TorchRL logger writing into ``run_dir`` (``None`` for backend ``none``; :data:`esdrl.config.LOGGERS`)."""
    conf = logging_cfg if isinstance(logging_cfg, LoggingConf) else OmegaConf.to_object(logging_cfg)
    node = conf.target(run_dir, exp_name)
    return None if node is None else instantiate(node)
