"""The fused LEBT rollout gives the tensordict path's numbers bit for bit — every controller of the robustness study
as the study builds it (every key of the chain and the plant, the plant's generator and memory), under a schedule
squeezed into a short horizon so that the magnets move, the quad drifts, solves fail and the supervisors hand over —
and refuses, before touching the env, what it does not run."""

import re
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torchrl.envs import StepCounter

import esdrl.cli  # noqa: F401  (the config resolvers and schemas)
from esdrl import keys
from esdrl.config import validate
from esdrl.control import HybridPolicy
from esdrl.control.feasibility import FeasibleScaling
from esdrl.control.supervisors import Predictive
from esdrl.experiments import lebt_robustness
from esdrl.fused.lebt import NotFusable, closed_loop, fusable, fused_closed_loop
from esdrl.harness.evaluation import run_closed_loop
from esdrl.plants.lebt import env as lebt_env
from esdrl.plants.lebt.env import SETTING_KEY
from esdrl.resources import CONF_DIR

STEPS = 30
SQUEEZED = [
    "experiment.beams=4",
    f"experiment.steps={STEPS}",
    "experiment.plateau=[10,20]",
    f"experiment.windows=[[0,{STEPS}]]",
    # the paper's schedule within the horizon, stronger and faster: failures, hand-offs and recoveries
    f"perturbation.transforms.magnets.amplitude_steps=[0,{STEPS}]",
    "perturbation.transforms.magnets.amplitude_values=[0.5,1.5]",
    "perturbation.transforms.magnets.nu=0.3",
    "perturbation.transforms.geometric.steps=[0,8,20,30]",
]
BITS = {torch.float32: torch.int32, torch.float64: torch.int64}


@pytest.fixture(scope="module")
def study():
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["experiment=lebt_robustness", "progress=false", *SQUEEZED])
    settings = validate(cfg)
    return cfg, settings, lebt_robustness.rl_actor(cfg, Path("."), settings)


NAMES = [lebt_robustness.HOLD, "drl", "es", "es_warm", "esdrl", "esdrl_reward", "esdrl_reactive"]


def built(study, name, monkeypatch):
    """The env and policy ``run_controller`` builds for controller ``name`` (nothing run)."""
    cfg, settings, actor = study
    seen = {}
    grab = lambda env, policy, *args, **kwargs: seen.update(env=env, policy=policy)  # noqa: E731
    monkeypatch.setattr(lebt_robustness, "closed_loop", grab)
    lebt_robustness.run_controller(cfg, settings, name, actor_of(settings, name, actor))
    return seen["env"], seen["policy"]


def actor_of(settings, name, actor):
    """The actor the study hands controller ``name``: its own where it uses RL, else none."""
    conf = settings.controller.supervisors.get(name)
    return actor if conf is not None and conf.uses_rl else None


@torch.no_grad()
def every_key(env, policy) -> list:
    """Every key of a step's input and output (one step tried, the plant's generator and memory put back)."""
    plant = env.base_env
    state = plant.plant_state()
    td = env.step(policy(env.reset()))
    plant.load_plant_state(state)
    return sorted({*td.exclude("next").keys(True, True), *td.get("next").keys(True, True)}, key=str)


def assert_same(got: dict, want: dict) -> None:
    """The same keys, dtypes, shapes and bits (NaN included)."""
    assert list(got) == list(want)
    for key, value in want.items():
        assert got[key].dtype == value.dtype and got[key].shape == value.shape, key
        bits = BITS.get(value.dtype)
        assert torch.equal(got[key].view(bits), value.view(bits)) if bits else torch.equal(got[key], value), key


def rollout(study, name, monkeypatch, run):
    """Controller ``name`` as the study runs it, by ``run`` (the tensordict or the fused rollout), recording every
    key (the setting and the counter from the reset on); the trace and the plant's state after it."""
    cfg, settings, actor = study
    out = {}

    def patched(env, policy, steps, record, progress=True, desc="rollout", policies=()):
        extra = {"policies": policies} if run is fused_closed_loop else {}
        from_reset = (SETTING_KEY, keys.PLANT_STEP)
        out["trace"] = run(env, policy, steps, every_key(env, policy), progress, desc, from_reset, **extra)
        out["plant"] = env.base_env.plant_state()
        return out["trace"]

    monkeypatch.setattr(lebt_robustness, "closed_loop", patched)
    lebt_robustness.run_controller(cfg, settings, name, actor_of(settings, name, actor))
    return out


@pytest.mark.parametrize("name", NAMES)
def test_every_controller_of_the_study_gives_the_same_numbers(study, name, monkeypatch):
    want = rollout(study, name, monkeypatch, run_closed_loop)
    got = rollout(study, name, monkeypatch, fused_closed_loop)
    assert_same(got["trace"], want["trace"])
    assert_same(got["plant"], want["plant"])  # the generator drew the same beams; the same last feasible settings
    trace = got["trace"]
    assert trace[keys.PLANT_STEP].shape == (4, STEPS + 1, 1) and trace[keys.PLANT_STEP][0, :, 0].tolist() == list(
        range(STEPS + 1)
    )
    assert (trace[keys.STATUS] != 0).any()  # failed solves: the kept setting observed
    if name in ("es_warm", "esdrl", "esdrl_reward"):  # hand-offs: the warm start and the recovery ran
        es = trace[keys.BETA][..., 0] < 0.5
        assert (es[:, 1:] & ~es[:, :-1]).any() and not es.all()
    assert not any(v.is_inference() for v in trace.values())  # ordinary tensors, whatever the loop ran under


class Foreign(TensorDictModuleBase):
    """A module the fused loop does not know."""

    in_keys, out_keys = [keys.OBSERVATION], [keys.ACTION_RL]

    def forward(self, tensordict):
        return tensordict


def _with_modules(policy, **changes):
    parts = dict(supervisor=policy.supervisor, es=policy.es, actor=policy.actor, adjust=list(policy.module)[2:-2])
    return HybridPolicy(**{**parts, **changes})


@pytest.mark.parametrize(
    "name, change, named",
    [
        ("es", lambda env, policy: (env.base_env, policy), "env LEBTEnv"),
        ("es", lambda env, policy: (env.append_transform(StepCounter()) or env, policy), "transform StepCounter"),
        ("es", lambda env, policy: (env, lambda td: td), "policy function"),
        (lebt_robustness.HOLD, lambda env, policy: (env, policy), "policy HoldInitialSetting"),
        ("drl", lambda env, policy: (env, _with_modules(policy, actor=Foreign())), "actor module Foreign"),
        (
            "drl",
            lambda env, policy: (
                env,
                _with_modules(
                    policy,
                    actor=TensorDictModule(lambda x: x, in_keys={"x": keys.OBSERVATION}, out_keys=[keys.ACTION_RL]),
                ),
            ),
            "actor module TensorDictModule",  # keyword inputs
        ),
        (
            "esdrl",
            lambda env, policy: (
                env,
                _with_modules(
                    policy,
                    supervisor=Predictive(lambda td, a: td, policy.supervisor.limit.watch, 0.1),
                ),
            ),
            "supervisor Predictive",
        ),
        (
            "esdrl",
            lambda env, policy: (
                env,
                _with_modules(
                    policy,
                    adjust=[
                        FeasibleScaling(
                            keys.ACTION_RL,
                            keys.ES_START,
                            [0.5],
                            "handoff",
                            lambda td, a: td,
                            policy.supervisor.limit,
                        )
                    ],
                ),
            ),
            "module FeasibleScaling",
        ),
    ],
)
def test_what_it_does_not_run_is_refused_before_the_reset(study, name, change, named, monkeypatch):
    env, policy = change(*built(study, name, monkeypatch))
    plant = getattr(env, "base_env", env)
    generator = plant.rng.get_state()
    with pytest.raises(NotFusable, match=f"fused rollout: {re.escape(named)}.* (is|are) not fusable; allowed: "):
        fused_closed_loop(env, policy, 5, (SETTING_KEY,), progress=False)
    assert torch.equal(plant.rng.get_state(), generator)


def test_a_batch_of_one_env_is_refused(study, monkeypatch):
    cfg, settings, actor = study
    settings.experiment.beams = 1
    try:
        env, policy = built(study, "es", monkeypatch)
    finally:
        settings.experiment.beams = 4
    with pytest.raises(NotFusable, match="a batch of 1 env is not fusable"):
        fusable(env, policy)


def test_closed_loop_fuses_what_it_can_and_runs_the_rest_on_tensordicts(study, monkeypatch):
    record = (SETTING_KEY, keys.OBJECTIVE, keys.BETA)
    env, policy = built(study, "esdrl", monkeypatch)
    assert fusable(env, policy).plant is env.base_env
    want = run_closed_loop(env, policy, 8, record, progress=False)
    env, policy = built(study, "esdrl", monkeypatch)
    assert_same(closed_loop(env, policy, 8, record, progress=False), want)
    env, policy = built(study, "esdrl", monkeypatch)
    env.append_transform(StepCounter())
    with pytest.raises(NotFusable):
        fusable(env, policy)
    assert_same(closed_loop(env, policy, 8, record, progress=False), want)  # refused: the tensordict path


def test_every_solve_goes_through_the_kernel_name_the_main_job_benchmark_times(study, monkeypatch):
    """scripts/bench_main_job.py times the kernel by patching ``esdrl.plants.lebt.env.solve_kv``: the fused loop's
    solves (the steps, the fallback observations, the predictions) all reach it there."""
    calls = []
    original = lebt_env.solve_kv
    monkeypatch.setattr(lebt_env, "solve_kv", lambda *args, **kwargs: calls.append(1) or original(*args, **kwargs))
    env, policy = built(study, "esdrl", monkeypatch)
    fused_closed_loop(env, policy, 3, (SETTING_KEY,), progress=False)
    assert len(calls) >= 1 + 3 + 3  # the reset, each step's solve and each step's prediction of u_RL
