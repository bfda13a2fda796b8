"""LEBT robustness under magnet perturbation and geometric drift (paper, "Simulation Results", Fig. combined).

Q1 and Q10 are driven exogenously (``MagnetPerturbation``: Q_j(t) = Q_j* + A(t) sin(νt)) and Q10 is moved
(``GeometricDrift``: ΔL_9-10(t)), so the controllers act through the other 20 quadrupoles: the actor still outputs
22 values and the plant overrides the two. Each controller of ``experiment.controllers`` runs ``experiment.steps``
steps in one batched env (one env per seed, each a random beam from the Phase III box), after the ``hold``
baseline (the initial setting held: no control). The controllers are one hybrid chain each (conf/controller/lebt.yaml):

* ``drl``: the DDPG actor alone (the shipped one, ``experiment.actor``; ``experiment.retrain=true`` trains one
  with ``experiment.training``, the lebt_train preset);
* ``es``: bounded ES alone (parameter form, eq. ES, k = 15), from the setting in force;
* ``es_warm``: ES engaged from step 1, warm-started from the RL setting;
* ``esdrl``: the paper's supervisor (eq. beta) on the predicted solve of the RL action (``LEBTEnv.predict``): RL
  while u_RL is predicted to solve with both mean envelopes below 0.7 r_max, ES when it would fail or reach it,
  with the ES options chosen on the tuning beams (a warm start inside the feasible set, a recovery after a failed
  ES step, the graded failure cost, back to RL once u_RL is predicted better); ``esdrl_reward``: also ES while the
  predicted reward of u_RL is low; ``esdrl_reactive``: the limit on the envelopes of the setting already in force.

The beams are ``experiment.beams`` draws from ``experiment.seed``. Every option chosen by measurement
(conf/controller/lebt.yaml) was chosen on the beams of ``experiment.tuning_seed``, which the study refuses to
report (scripts/tune_lebt_hybrid.py runs there).

Over the wire (``plant=epics``, a machine or the soft IOC ``esdrl-ioc``, which the user starts): one machine, so
the beams run one after another, each a control run of its own at batch 1. Beam i seeds the machine with
``experiment.seed + i`` (the soft IOC then draws the beam ``LEBTEnv(batch_size=1, seed=seed + i)`` draws), and
the time variation runs in the machine, not in the client (``cfg.perturbation`` is not applied). Only
controllers that need no prediction of the plant run there (a predictive supervisor, a checked warm start or a
recovery are refused at preflight). A lost machine (:class:`~esdrl.plants.epics.env.MachineLost`) stops the study
after it has written ``metrics.json`` (under ``stopped``: the PV, the controller and the beams finished) and the
traces of the beams finished; the per-step I/O latency is logged and written under ``wire_latency_ms``.
:func:`run_controller_per_beam` runs the same per-beam protocol in process (``plant=lebt``), the reference the
wire's numbers are compared with.

Writes ``metrics.json`` (per controller and metric: mean ± std, the 95 % confidence half-width over beams, the
median, the minimum and the per-beam values, under ``per_seed``: mean reward, mean reward on the drift plateau,
mean and minimum reward and the share of steps in ES mode on ``experiment.windows``, minimum and final reward,
fraction of steps with R > ``good_reward``, failed steps in all and split by the mode whose action produced them,
steps in ES mode, RL → ES hand-offs and the first ES step) and ``figures/lebt_robustness.png`` (the perturbation
schedules above, one panel per controller below, each hybrid's ES mode shaded).
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from esdrl import keys
from esdrl.config import SUPERVISORS, ConfigError, Settings, config_errors
from esdrl.config.plant import PLANTS
from esdrl.fused.lebt import closed_loop
from esdrl.harness.build import (
    check_actor_files,
    check_controller,
    check_study,
    config_node,
    make_controller,
    make_measurement,
    make_perturbations,
    make_plant,
    plant_predictor,
    uses_rl,
    with_transforms,
)
from esdrl.harness.evaluation import run_closed_loop
from esdrl.harness.figures import plot_lebt_robustness
from esdrl.harness.lebt_actor import load_actor, policy_actor
from esdrl.harness.lebt_training import train
from esdrl.harness.metrics import failed, mean_std, write_metrics
from esdrl.plants.epics.env import MachineLost
from esdrl.plants.lebt.env import INITIAL_SETTING_KEY, SETTING_KEY, SHIFT_KEY
from esdrl.rng import seed_everything
from esdrl.stats import ci_summary
from esdrl.training.networks import actor_net
from esdrl.training.policies import shipped_path

log = logging.getLogger(__name__)

X_MEAN, Y_MEAN = ("diag", "x_mean"), ("diag", "y_mean")
RECORD = (keys.OBJECTIVE, SETTING_KEY, SHIFT_KEY, X_MEAN, Y_MEAN, keys.STATUS, keys.BETA)


HOLD = "hold"  # baseline: no controller, the episode's initial setting held (perturbed magnets still move)


class HoldInitialSetting(TensorDictModuleBase):
    """Asks for Q(t+1) = Q(0) every step: an uncontrolled machine, the baseline the controllers must beat."""

    def __init__(self, relative: bool):
        super().__init__()
        self.relative = relative
        self.in_keys, self.out_keys = [INITIAL_SETTING_KEY], [keys.ACTION]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        initial = tensordict.get(INITIAL_SETTING_KEY)
        tensordict.set(keys.ACTION, torch.zeros_like(initial) if self.relative else initial.clone())
        tensordict.set(keys.BETA, torch.ones_like(initial[..., :1]))  # not ES
        return tensordict


def robustness_metrics(
    trace: dict, plateau: tuple[int, int], good: float, windows: list[list[int]] = ()
) -> dict[str, torch.Tensor]:
    """Per-env summary of one controller's run (rows = envs); step t of a window [a, b) is the reward after the
    (t+1)-th control step."""
    r = trace[keys.OBJECTIVE][..., 0].double()
    lo, hi = plateau
    es = trace[keys.BETA][..., 0] < 0.5
    handoff = es[:, 1:] & ~es[:, :-1]
    first_es = torch.where(es.any(-1), es.double().argmax(-1) + 1.0, torch.tensor(float("nan")))
    failed_step = trace[keys.STATUS][..., 0] != 0
    out = {
        "mean_reward": r.mean(-1),
        "plateau_mean_reward": r[:, lo:hi].mean(-1),
        "min_reward": r.min(-1).values,
        "final_reward": r[:, -1],
        "fraction_reward_above": (r > good).double().mean(-1),
        "solver_failures": failed_step.double().sum(-1),
        # a failed step belongs to the mode whose action produced it
        "failed_steps_rl_mode": (failed_step & ~es).double().sum(-1),
        "failed_steps_es_mode": (failed_step & es).double().sum(-1),
        "steps_in_es_mode": es.double().sum(-1),
        "handoffs_to_es": handoff.double().sum(-1) + es[:, 0].double(),
        "first_es_step": first_es,
        # what the paper's supervisor watches (eq. beta): the larger mean envelope, at its worst step [mm]
        "max_mean_envelope_mm": 1e3 * torch.maximum(trace[X_MEAN][..., 0], trace[Y_MEAN][..., 0]).double().amax(-1),
    }
    for a, b in windows:
        out[f"mean_reward_steps_{a}_{b}"] = r[:, a:b].mean(-1)
        out[f"min_reward_steps_{a}_{b}"] = r[:, a:b].amin(-1)
        out[f"es_share_steps_{a}_{b}"] = es[:, a:b].double().mean(-1)
    return out


def summary(values: torch.Tensor) -> dict:
    """A metric over beams: mean ± std, the 95 % interval, the median, the minimum and the per-beam values."""
    finite = values[torch.isfinite(values)]
    spread = (
        {"median": float(finite.median()), "minimum": float(finite.min())}
        if finite.numel()
        else {"median": None, "minimum": None}
    )
    return {**mean_std(values), **ci_summary(values), **spread, "per_seed": values.tolist()}


def rl_actor(cfg: DictConfig, run_dir: Path, settings: Settings):
    """The DDPG actor writing ``action_rl``: the shipped one, or (``experiment.retrain``) one trained now."""
    exp = settings.experiment
    if not exp.retrain:
        return load_actor(exp.actor)
    agent, summary, _, pre = train(cfg, exp.training, run_dir / "train", settings)
    log.info("retrained the actor: %s", summary)
    return policy_actor(actor_net(agent.actor), pre, float(settings.plant.relative_range)).eval()


def on_machine(settings: Settings) -> bool:
    """Whether the study drives a machine over the wire (``plant=epics``)."""
    return PLANTS.get(settings.plant._target_) == "epics"


def needs_prediction(conf) -> str | None:
    """Why the supervisor config ``conf`` needs the plant's predictor (a predictive kind, a checked warm start, a
    recovery), or ``None``."""
    if SUPERVISORS[conf.kind].predictive:
        return f"kind={conf.kind} predicts the solve of u_RL"
    if conf.warm_start_checked:
        return "warm_start_checked predicts the warm start's solve"
    if conf.recovery_scales:
        return "recovery_scales predicts the recovery's solve"
    return None


def _refuse_predictive(settings: Settings) -> None:
    for name in settings.experiment.controllers:
        why = needs_prediction(settings.controller.supervisors[name])
        if why:
            raise ConfigError(
                f"experiment.controllers names {name!r}, which cannot run on plant=epics: {why} (a machine has no "
                "model to predict with); allowed there: controllers without prediction (drl, es, es_warm, "
                "esdrl_reactive)"
            )


def _machine_plant(settings: Settings, seed: int | None):
    with config_errors(config_node(settings.plant), "plant"):
        return make_plant(settings.plant, batch_size=1, seed=seed)


def preflight(cfg: DictConfig, settings: Settings) -> None:
    """Build the plant (one env, the study's initial condition), the perturbations and every controller, and find
    the shipped actor, before any work. On the machine: refuse the controllers that need a prediction, connect
    (without seeding or resetting it) and check each controller on it."""
    exp = settings.experiment
    if on_machine(settings):
        _refuse_predictive(settings)
        plant = _machine_plant(settings, seed=None)
        try:
            with config_errors(config_node(settings.controller), "controller"):
                env = with_transforms(plant, *make_measurement(settings.controller))
                for name in exp.controllers:
                    check_controller(name, settings.controller, env)
        finally:
            plant.close()
        build = lambda: _machine_plant(settings, seed=None)  # noqa: E731
    else:
        build = lambda: make_plant(settings.plant, batch_size=1, seed=0, initial_condition=exp.initial_condition)  # noqa: E731
        check_study(settings, build)
    if uses_rl(settings.controller, exp.controllers) and not exp.retrain:
        check_actor_files(
            "experiment.actor",
            exp.actor,
            [shipped_path(exp.actor)],
            "an actor saved by experiment=lebt_train, or experiment.retrain=true",
            load_actor,
            build,
        )


def run_controller(cfg: DictConfig, settings: Settings, name: str, actor) -> dict:
    """One controller (or the ``hold`` baseline) on ``experiment.beams`` random beams drawn from
    ``experiment.seed``, over the whole schedule: its trace of :data:`RECORD` (the fused rollout,
    :mod:`esdrl.fused.lebt`, where it runs the env and policy: the tensordict path's numbers)."""
    exp = settings.experiment
    seed_everything(int(exp.seed))
    plant = make_plant(
        settings.plant, batch_size=int(exp.beams), seed=int(exp.seed), initial_condition=exp.initial_condition
    )
    plant.max_steps = None  # one uninterrupted run of the whole schedule
    if name == HOLD:
        policy = HoldInitialSetting(relative=plant.action_mode == "relative")
        env = with_transforms(plant, *make_perturbations(settings.perturbation))
    else:
        policy = make_controller(name, settings.controller, actor=actor, predictor=plant_predictor(plant))
        env = with_transforms(
            plant,
            *make_perturbations(settings.perturbation),
            *make_measurement(settings.controller),
            policy.make_primer(),
        )
    return closed_loop(
        env,
        policy,
        int(exp.steps),
        RECORD,
        progress=settings.progress,
        desc=f"lebt_robustness {name}",
        policies=(HoldInitialSetting,),
    )


def run_controller_per_beam(
    cfg: DictConfig, settings: Settings, name: str, actor, done: list | None = None, latencies: list | None = None
) -> dict:
    """One controller (or ``hold``) on the beams one after another, each a run of its own at batch 1 seeded
    ``experiment.seed + i``: over the wire (``plant=epics``: the machine seeded, its own time variation) or in
    process (``LEBTEnv(batch_size=1, seed=seed + i)`` under ``settings.perturbation``). Each beam's trace is appended
    to ``done`` as it finishes (what a lost machine leaves), the wire's step latencies [s] to ``latencies``; returns
    the traces stacked over beams."""
    exp = settings.experiment
    machine = on_machine(settings)
    done = [] if done is None else done
    for i in range(int(exp.beams)):
        seed_everything(int(exp.seed) + i)
        if machine:
            plant = make_plant(settings.plant, batch_size=1, seed=int(exp.seed) + i)
            drifts = []
        else:
            plant = make_plant(
                settings.plant, batch_size=1, seed=int(exp.seed) + i, initial_condition=exp.initial_condition
            )
            drifts = make_perturbations(settings.perturbation)
        plant.max_steps = None
        try:
            if name == HOLD:
                policy = HoldInitialSetting(relative=plant.action_mode == "relative")
                env = with_transforms(plant, *drifts)
            else:
                policy = make_controller(name, settings.controller, actor=actor, predictor=plant_predictor(plant))
                env = with_transforms(plant, *drifts, *make_measurement(settings.controller), policy.make_primer())
            trace = run_closed_loop(
                env, policy, int(exp.steps), RECORD, progress=settings.progress, desc=f"lebt_robustness {name} beam {i}"
            )
        finally:
            if latencies is not None and hasattr(plant, "latencies"):
                latencies.extend(plant.latencies)
            plant.close()
        done.append(trace)
    return {k: torch.cat([t[k] for t in done]) for k in done[0]}


def controller_metrics(trace: dict, exp: DictConfig) -> dict:
    """metrics.json's entry of one controller: every metric of :func:`robustness_metrics` summarised over beams,
    and the fraction of failed steps."""
    windows = [list(w) for w in exp.windows]
    per_env = robustness_metrics(trace, tuple(exp.plateau), exp.good_reward, windows)
    out = {m: summary(v) for m, v in per_env.items()}
    out["failed_fraction"] = float(failed(trace[keys.STATUS][..., 0]).double().mean())
    return out


def _latency(latencies: list) -> dict:
    t = torch.tensor(latencies, dtype=torch.float64) * 1e3
    if t.numel() == 0:
        return {"steps": 0}
    return {
        "steps": int(t.numel()),
        "mean_ms": float(t.mean()),
        "median_ms": float(t.median()),
        "p95_ms": float(torch.quantile(t, 0.95)),
        "max_ms": float(t.max()),
    }


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Check every object (:func:`preflight`), then run the hold baseline and every controller; metrics.json, the
    figure and the traces (on the machine: the beams one after another, module docstring)."""
    preflight(cfg, settings)
    exp = settings.experiment
    seed, beams = int(exp.seed), int(exp.beams)
    machine = on_machine(settings)
    rl_users = [c for c in exp.controllers if settings.controller.supervisors[c].uses_rl]
    actor = rl_actor(cfg, run_dir, settings) if rl_users else None
    traces, metrics = {}, {}
    latencies: list[float] = []
    result = {
        "experiment": "lebt_robustness",
        "seed": seed,
        "beams": beams,
        "tuning_seed": int(exp.tuning_seed),
        "steps": int(exp.steps),
        "metrics": metrics,
        "actor": None if actor is None else ("retrained" if exp.retrain else str(exp.actor)),
    }
    if machine:
        result["protocol"] = "per_beam_wire"
    for name in ([HOLD] if exp.hold_baseline else []) + list(exp.controllers):
        given = actor if name in rl_users else None
        if not machine:
            traces[name] = run_controller(cfg, settings, name, given)
            metrics[name] = controller_metrics(traces[name], exp)
            continue
        done: list = []
        try:
            traces[name] = run_controller_per_beam(cfg, settings, name, given, done, latencies)
        except MachineLost as err:
            if done:
                traces[name] = {k: torch.cat([t[k] for t in done]) for k in done[0]}
            for finished, trace in traces.items():
                metrics[finished] = controller_metrics(trace, exp)
            result["stopped"] = {"pv": err.pv, "controller": name, "beams_done": len(done), "message": str(err)}
            result["wire_latency_ms"] = _latency(latencies)
            write_metrics(run_dir / "metrics.json", result)
            _save_traces(traces, run_dir)
            log.error("lebt_robustness stopped: %s; metrics.json and traces.pt hold the beams finished", err)
            raise
        metrics[name] = controller_metrics(traces[name], exp)
    if machine:
        result["wire_latency_ms"] = _latency(latencies)
        lat = result["wire_latency_ms"]
        log.info(
            "wire: %d control steps, I/O per step mean %.2f ms, median %.2f ms, p95 %.2f ms",
            lat["steps"],
            lat.get("mean_ms", float("nan")),
            lat.get("median_ms", float("nan")),
            lat.get("p95_ms", float("nan")),
        )
    result = write_metrics(run_dir / "metrics.json", result)
    caption = (
        f"n = {beams} random beams (experiment.seed = {seed}), {int(exp.steps)} steps. Line: mean reward over "
        "beams; band: 95 % t-interval of the mean; dotted: the worst beam at each step; grey line: no control; "
        f"dashed: R = {exp.good_reward:g}; shaded: share of beams in ES mode (hybrids)."
    )
    figure = plot_lebt_robustness(traces, run_dir / "figures" / "lebt_robustness.png", caption, float(exp.good_reward))
    _save_traces(traces, run_dir)
    log.info("wrote %s, %s and traces.pt", run_dir / "metrics.json", figure)
    return result


def _save_traces(traces: dict, run_dir: Path) -> None:
    torch.save({name: {str(k): v for k, v in t.items()} for name, t in traces.items()}, run_dir / "traces.pt")
