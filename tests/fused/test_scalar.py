"""The fused 1-D rollout gives the tensordict path's numbers bit for bit — the Fig. 1 batch as the study builds it
(every recorded key, the supervisors' modes, the ES state), failures and truncation, the plant's generator — and
refuses, before touching the env, what it does not run."""

import json
import re

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.envs import StepCounter, TensorDictPrimer

import esdrl.cli  # noqa: F401  (the config resolvers and schemas)
from esdrl import keys
from esdrl.config import validate
from esdrl.control import BoundedES, HybridPolicy, SupervisorBank
from esdrl.control.feasibility import FeasibleScaling
from esdrl.control.supervisors import AlwaysES, AlwaysRL, HandoffOnce, Predictive, Threshold
from esdrl.experiments import scalar_tv
from esdrl.fused import NotFusable, closed_loop, fusable, fused_closed_loop
from esdrl.harness.build import with_transforms
from esdrl.harness.evaluation import GroupedActor, run_closed_loop
from esdrl.hparams import ESConfig, NetworkConfig
from esdrl.plants.scalar import B_KEY, X_KEY, ScalarStatus, ScalarTVEnv
from esdrl.resources import CONF_DIR
from esdrl.training.networks import FlatMLP
from esdrl.transforms.control_direction import ControlDirectionDrift

EVERY_KEY = (
    *scalar_tv.RECORD,
    keys.OBSERVATION,
    keys.ACTION,
    keys.ACTION_RL,
    keys.ACTION_ES,
    keys.REWARD,
    keys.PLANT_STEP,
    keys.ES_THETA,
    keys.ES_STEP,
    keys.ES_ENGAGED,
    keys.SUPERVISOR_ES_MODE,
    keys.SUPERVISOR_STEP,
    "done",
    "terminated",
    "truncated",
)


def fig1_cfg(overrides=()):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "experiment=scalar_tv",
                "experiment.controllers=[drl,es,es_warm,esdrl]",
                "experiment.horizon_s=1.5",
                "progress=false",
                *overrides,
            ],
        )
    return cfg, validate(cfg)


BITS = {torch.float32: torch.int32, torch.float64: torch.int64}


def assert_same(got: dict, want: dict) -> None:
    """The same keys, dtypes, shapes and bits (NaN included)."""
    assert list(got) == list(want)
    for key, value in want.items():
        assert got[key].dtype == value.dtype and got[key].shape == value.shape, key
        bits = BITS.get(value.dtype)
        assert torch.equal(got[key].view(bits), value.view(bits)) if bits else torch.equal(got[key], value), key


def evaluate_with(monkeypatch, rollout, record=None, from_reset=()):
    """scalar_tv.evaluate on the shipped actors with its rollout call (``closed_loop``) replaced by ``rollout``
    (recording ``record`` instead of the study's keys, if given); returns its traces and metrics and the raw
    rollout."""
    cfg, settings = fig1_cfg()
    raw = {}

    def run(env, policy, steps, study_record, progress=True, desc="rollout"):
        raw.update(rollout(env, policy, steps, record or study_record, progress=progress, desc=desc, from_reset=()))
        if from_reset:  # a second rollout of a fresh plant from the same seed, starting its traces at the reset
            env.base_env.set_seed(int(cfg.experiment.seeds[0]) + 10_000)
            raw["from_reset"] = rollout(env, policy, 3, from_reset, progress=False, from_reset=from_reset)
        return {k: raw[k] for k in study_record}

    monkeypatch.setattr(scalar_tv, "closed_loop", run)
    traces, metrics = scalar_tv.evaluate(settings, scalar_tv.shipped_actors(cfg.experiment))
    return traces, metrics, raw


def test_the_fig1_study_gives_the_same_traces_and_metrics(monkeypatch):
    td_traces, td_metrics, _ = evaluate_with(monkeypatch, run_closed_loop)
    traces, metrics, _ = evaluate_with(monkeypatch, fused_closed_loop)
    assert json.dumps(metrics, sort_keys=True) == json.dumps(td_metrics, sort_keys=True)  # NaN where undefined
    assert list(traces) == list(td_traces) == ["drl", "es", "es_warm", "esdrl"]
    for name in traces:
        assert_same(traces[name], td_traces[name])
    beta = traces["esdrl"][keys.BETA]
    assert 0 < beta.mean() < 1  # the hybrid switched both ways within the horizon: its modes are compared


def test_every_key_of_the_chain_and_the_plant_is_the_same(monkeypatch):
    from_reset = (keys.PLANT_STEP, X_KEY, keys.ES_STEP)
    *_, want = evaluate_with(monkeypatch, run_closed_loop, EVERY_KEY, from_reset)
    *_, got = evaluate_with(monkeypatch, fused_closed_loop, EVERY_KEY, from_reset)
    assert_same({k: got[k] for k in EVERY_KEY}, {k: want[k] for k in EVERY_KEY})
    assert_same(got["from_reset"], want["from_reset"])
    assert got["from_reset"][keys.PLANT_STEP][0, :, 0].tolist() == [0, 1, 2, 3]
    assert got[keys.PLANT_STEP].shape == (40, 1500, 1)
    assert not any(got[k].is_inference() for k in EVERY_KEY)  # ordinary tensors, whatever the loop ran under
    got[X_KEY].add_(1.0)


def small_loop(seed=0, max_steps=None, x0=(-0.5, 0.5), nan_bias=False):
    """Eight envs — RL, ES, hand-off and threshold, each at a low and a high f — and two tiny random actors, the
    second (the RL-only envs') at the action bound, which the plant at the low f leaves x_max under (with
    ``nan_bias``: acting NaN)."""
    torch.manual_seed(seed)
    config = NetworkConfig(width=8, depth=1, layer_norm=True)
    nets = [FlatMLP([torch.Size([1])], 1, config) for _ in range(2)]
    with torch.no_grad():
        nets[1].body[-1].bias.fill_(float("nan") if nan_bias else 40.0)  # saturates at the action bound
    plant = ScalarTVEnv(batch_size=8, seed=seed, max_steps=max_steps, x0_low=x0[0], x0_high=x0[1], paired_starts=4)
    spec = plant.action_spec_unbatched
    group = torch.tensor([1, 1, 0, 0, 0, 0, 0, 0])
    bank = SupervisorBank(
        [
            AlwaysRL(),
            AlwaysES(),
            HandoffOnce(5),
            Threshold([keys.OBJECTIVE], threshold=0.99, es_when="below", hysteresis=0.009),
        ],
        torch.arange(4).repeat_interleave(2),
    )
    es = BoundedES(
        ESConfig(n_params=1, dt=1e-3, form="feedback", maximize=True, low=-20.0, high=20.0), init_key=keys.ACTION_RL
    )
    policy = HybridPolicy(bank, es, GroupedActor(nets, spec, group))
    drift = ControlDirectionDrift(1.0, torch.tensor([0.05, 5.0] * 4, dtype=torch.float64), 1e-3)
    return with_transforms(plant, drift, policy.make_primer()), policy


@pytest.mark.parametrize("max_steps, nan_bias", [(None, False), (7, False), (None, True)])
def test_failures_truncation_and_the_generator_are_the_same(max_steps, nan_bias):
    env, policy = small_loop(max_steps=max_steps, nan_bias=nan_bias)
    want = run_closed_loop(env, policy, 500, EVERY_KEY, progress=False)
    rng_after = env.base_env.rng.get_state()
    env, policy = small_loop(max_steps=max_steps, nan_bias=nan_bias)
    got = fused_closed_loop(env, policy, 500, EVERY_KEY, progress=False)
    assert_same(got, want)
    assert torch.equal(env.base_env.rng.get_state(), rng_after)  # the reset drew from the plant's generator alike
    status = got[keys.STATUS][:, -1, 0]
    failed = ScalarStatus.NONFINITE if nan_bias else ScalarStatus.DIVERGED
    assert (status == failed).any() and (status == ScalarStatus.OK).any()
    assert got["truncated"].any() == (max_steps is not None)


def test_a_key_written_as_a_one_tuple_is_that_key():
    record = (("truncated",), (keys.OBSERVATION,), X_KEY)
    want = run_closed_loop(*small_loop(max_steps=7), 10, record, progress=False)
    assert_same(fused_closed_loop(*small_loop(max_steps=7), 10, record, progress=False), want)
    assert want[("truncated",)][:, 6:].all()


def test_the_same_seed_gives_the_same_numbers_and_another_seed_others():
    runs = [fused_closed_loop(*small_loop(seed), 50, (X_KEY,), progress=False)[X_KEY] for seed in (3, 3, 4)]
    assert torch.equal(runs[0], runs[1])
    assert not torch.equal(runs[0], runs[2])


@pytest.mark.parametrize(
    "change, named",
    [
        (lambda env, policy: (env.base_env, policy), "env ScalarTVEnv"),
        (lambda env, policy: (env.append_transform(StepCounter()) or env, policy), "transform StepCounter"),
        (lambda env, policy: (env, lambda td: td), "policy function"),
        (
            lambda env, policy: (
                env,
                HybridPolicy(
                    policy.supervisor,
                    policy.es,
                    policy.actor,
                    [FeasibleScaling(keys.ACTION_RL, keys.ES_START, [0.5], "handoff")],
                ),
            ),
            "modules ['FeasibleScaling']",
        ),
        (
            lambda env, policy: (
                env,
                HybridPolicy(Predictive(lambda td, a: td, [keys.OBJECTIVE], 0.5), policy.es, policy.actor),
            ),
            "supervisor Predictive",
        ),
    ],
)
def test_what_it_does_not_run_is_refused_before_the_reset(change, named):
    env, policy = change(*small_loop())
    generator = env.base_env.rng.get_state() if hasattr(env, "base_env") else env.rng.get_state()
    with pytest.raises(NotFusable, match=f"fused rollout: {re.escape(named)}.* (is|are) not fusable; allowed: "):
        fused_closed_loop(env, policy, 5, (X_KEY,), progress=False)
    plant = env.base_env if hasattr(env, "base_env") else env
    assert torch.equal(plant.rng.get_state(), generator)
    assert isinstance(NotFusable("x"), NotImplementedError)


def test_closed_loop_fuses_what_it_can_and_runs_the_rest_on_tensordicts():
    env, policy = small_loop()
    assert fusable(env, policy).plant is env.base_env
    want = run_closed_loop(*small_loop(), 20, (X_KEY, B_KEY), progress=False)
    assert_same(closed_loop(env, policy, 20, (X_KEY, B_KEY), progress=False), want)
    env, policy = small_loop()
    env.append_transform(TensorDictPrimer({("plant", "extra"): env.full_observation_spec[X_KEY].clone()}))
    fusable(env, policy)
    assert_same(closed_loop(env, policy, 20, (X_KEY, B_KEY), progress=False), want)  # a primer is fused too
    env, policy = small_loop()
    env.append_transform(StepCounter())
    with pytest.raises(NotFusable):
        fusable(env, policy)
    assert_same(closed_loop(env, policy, 20, (X_KEY, B_KEY), progress=False), want)  # refused: the tensordict path
