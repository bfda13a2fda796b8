import numpy as np
import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from esdrl import keys
from esdrl.control.supervisors import Threshold
from esdrl.plants.lebt.env import (
    APPLIED_ACTION_KEY,
    INIT_KEY,
    INITIAL_SETTING_KEY,
    LAST_FEASIBLE_KEY,
    OVERRIDE_KEY,
    SETTING_KEY,
    SHIFT_KEY,
    X_MEAN_KEY,
    Y_MEAN_KEY,
    LEBTEnv,
)
from esdrl.plants.lebt.kernel import KVStatus, solve_kv
from esdrl.plants.lebt.lattice import DEFAULT_LATTICE_PATH, load_lattice
from esdrl.plants.lebt.reward import RewardWeights, penalty
from esdrl.transforms.decimation import ObservationDecimation
from esdrl.transforms.geometric import GeometricDrift
from esdrl.transforms.magnet import MagnetPerturbation


@pytest.fixture(scope="module")
def env():
    return LEBTEnv(batch_size=3, seed=0)


def zero_action(td, n=3):
    return td.set(keys.ACTION, torch.zeros(n, 22))


def test_specs(env):
    check_env_specs(env)
    assert env.observation_spec[keys.OBSERVATION].shape == (3, 4, 4000)
    assert env.action_spec.shape == (3, 22)


def test_reward_matches_hand_computation(env):
    td = env.reset()
    lat = env.lattice
    result = solve_kv(lat, lat.quad_nominal)
    traj = result.traj[0].astype(np.float64)
    x, y, xp, yp = traj
    w = RewardWeights()
    r_band, r_tt2 = lat.r_max / 2, lat.r_max**2 / 2
    p_env = w.w_e * (max(x.mean() - r_band, 0) + max(y.mean() - r_band, 0))
    p_smooth = w.w_s * ((xp**2).mean() + (yp**2).mean())
    p_term = (
        w.w_r * abs(x[-1] - y[-1]) + w.w_w * (abs(xp[-1]) + abs(yp[-1])) + w.w_t * abs(x[-1] ** 2 + y[-1] ** 2 - r_tt2)
    )
    hand = 1 / (1 + p_env + p_smooth + p_term)
    assert td[keys.OBJECTIVE][0].item() == pytest.approx(hand, rel=1e-4)
    out = env.step(zero_action(td))["next"]  # relative action 0 keeps Q(0): the same reward
    assert out[keys.REWARD][0].item() == pytest.approx(hand, rel=1e-4)
    assert torch.allclose(out[keys.OBSERVATION][0], torch.from_numpy(result.traj[0]))
    assert out[X_MEAN_KEY][0].item() == pytest.approx(x.mean(), rel=1e-5)


def test_relative_and_absolute_actions_and_saturation():
    rel = LEBTEnv(batch_size=1, action_mode="relative")
    td = rel.reset()
    td.set(keys.ACTION, torch.full((1, 22), 0.1))
    out = rel.step(td)["next"]
    nominal = torch.tensor(rel.lattice.quad_nominal, dtype=torch.float32)
    assert torch.allclose(out[SETTING_KEY][0], nominal + 0.1)
    assert torch.allclose(out[APPLIED_ACTION_KEY][0], torch.full((22,), 0.1), atol=1e-6)
    ab = LEBTEnv(batch_size=1, action_mode="absolute")
    assert ab.action_spec.space.low.min() == 0.0 and ab.action_spec.space.high.max() == 6.0
    td = ab.reset()
    td.set(keys.ACTION, torch.full((1, 22), 9.0))
    setting = ab.setting_from_action(td[keys.ACTION], td["plant", "initial_setting"], td[OVERRIDE_KEY])
    assert (setting == 6.0).all()  # saturated to the actuator limit


def test_failure_penalised_terminated_and_reset_to_last_feasible():
    env = LEBTEnv(batch_size=2, action_mode="absolute", failure_reward=-5.0)
    td = env.reset()
    nominal = torch.tensor(env.lattice.quad_nominal, dtype=torch.float32)
    good = nominal * 1.02
    td.set(keys.ACTION, torch.stack([good, good]))
    td = env.step(td)["next"].clone()
    assert (td[keys.STATUS] == KVStatus.OK).all()
    lost = torch.zeros(22)  # no focusing at all: the beam grows beyond the aperture
    td.set(keys.ACTION, torch.stack([good, lost]))
    out = env.step(td)["next"]
    assert out[keys.STATUS].squeeze(-1).tolist() == [KVStatus.OK, KVStatus.BEAM_LOST]
    assert out["terminated"].squeeze(-1).tolist() == [False, True]
    assert out[keys.REWARD][1].item() == -5.0
    assert torch.isfinite(out[keys.OBSERVATION]).all()
    assert torch.equal(out[keys.OBSERVATION][1], td[keys.OBSERVATION][1])  # the last feasible observation
    assert torch.allclose(out[LAST_FEASIBLE_KEY][1], good)
    out = out.clone()
    out.set("_reset", torch.tensor([[False], [True]]))
    reset = env.reset(out)
    assert torch.allclose(reset[SETTING_KEY][1], good)  # restarts at the last feasible setting, not the nominal
    assert torch.equal(reset[INITIAL_SETTING_KEY][1], nominal)  # the reference Q(0) does not move
    assert reset[keys.STATUS][1].item() == KVStatus.OK and reset[keys.PLANT_STEP][1].item() == 0
    assert reset[keys.PLANT_STEP][0].item() == 2  # the other env kept going


def test_a_collector_step_resets_a_failed_env_to_its_last_feasible_setting():
    """TorchRL's step_and_maybe_reset (what the collectors call) resets a done env with only its "_reset" flag: the
    plant itself remembers where each env last solved, and a failed env restarts there."""
    env = LEBTEnv(batch_size=2, action_mode="absolute")
    nominal = torch.tensor(env.lattice.quad_nominal, dtype=torch.float32)
    good = nominal * 1.02
    td = env.reset().set(keys.ACTION, torch.stack([good, good]))
    _, td = env.step_and_maybe_reset(td)
    assert torch.allclose(td[LAST_FEASIBLE_KEY], good.expand(2, -1))
    td.set(keys.ACTION, torch.stack([good, torch.zeros(22)]))  # env 1 loses the beam and is reset
    _, td = env.step_and_maybe_reset(td)
    assert td[keys.PLANT_STEP].squeeze(-1).tolist() == [2, 0]
    assert torch.allclose(td[SETTING_KEY][1], good)  # not the nominal of the first reset
    assert torch.equal(td[INITIAL_SETTING_KEY][1], nominal)
    state = env.plant_state()
    again = LEBTEnv(batch_size=2, action_mode="absolute")
    again.load_plant_state(state)
    assert torch.equal(again.last_feasible, env.last_feasible) and torch.equal(again.failed, env.failed)


def test_relative_actions_keep_their_origin_across_failure_restarts():
    """Relative mode: a failed env restarts with its last feasible setting in force, but û = 0 still means the
    nominal Q(0), and a restart whose last feasible setting fails for the new beam starts at the nominal."""
    env = LEBTEnv(batch_size=2, action_mode="relative", relative_range=6.0, max_steps=None)
    nominal = torch.tensor(env.lattice.quad_nominal, dtype=torch.float32)
    td = env.reset().set(keys.ACTION, torch.full((2, 22), 0.05))
    _, td = env.step_and_maybe_reset(td)
    td.set(keys.ACTION, torch.stack([torch.full((22,), 0.05), -nominal]))  # env 1: no focusing, beam lost
    _, td = env.step_and_maybe_reset(td)
    assert td[keys.PLANT_STEP].squeeze(-1).tolist() == [2, 0]
    assert torch.allclose(td[SETTING_KEY][1], (nominal + 0.05).clamp(*env.lattice.gradient_limits))
    assert torch.allclose(td[APPLIED_ACTION_KEY][1], td[SETTING_KEY][1] - nominal)
    assert torch.equal(td[INITIAL_SETTING_KEY], nominal.expand(2, -1))
    td.set(keys.ACTION, torch.zeros(2, 22))  # û = 0 asks for the nominal setting in both envs
    nxt = env.step(td)["next"]
    assert torch.allclose(nxt[SETTING_KEY], nominal.expand(2, -1))
    env.failed[:] = True  # a last feasible setting that fails for the new beam: the restart takes the nominal
    env.last_feasible[:] = 0.0
    again = env.reset()
    assert torch.allclose(again[SETTING_KEY], nominal.expand(2, -1))
    assert (again[keys.STATUS] == KVStatus.OK).all()


def test_random_initial_conditions_from_the_paper_box():
    env = LEBTEnv(batch_size=64, initial_condition="random", seed=3)
    init = env.reset()[INIT_KEY]
    assert (init[:, :2] >= 1.5e-3).all() and (init[:, :2] <= 4.5e-3).all()
    assert (init[:, 2:].abs() <= 1e-2).all() and init[:, 0].std() > 5e-4
    again = LEBTEnv(batch_size=64, initial_condition="random", seed=3).reset()[INIT_KEY]
    assert torch.equal(init, again)


def test_perturbation_overrides_q1_q10_and_drift_moves_q10():
    env = TransformedEnv(LEBTEnv(batch_size=1, max_steps=None), MagnetPerturbation())
    env.append_transform(GeometricDrift())
    td = env.reset()
    td.set(keys.PLANT_STEP, torch.tensor([[124]]))  # the step making setting t = 125 (sin = 1, A = 0.28125)
    td.set(keys.ACTION, torch.full((1, 22), 0.5))  # asks for +0.5 T/m everywhere
    out = env.step(td)["next"]
    setting = out[SETTING_KEY][0]
    assert setting[0].item() == pytest.approx(1.21 + 0.28125, abs=1e-5)
    assert setting[9].item() == pytest.approx(3.5 + 0.28125, abs=1e-5)
    assert setting[1].item() == pytest.approx(env.base_env.lattice.quad_nominal[1] + 0.5, abs=1e-5)
    assert out[SHIFT_KEY][0, 9].item() == pytest.approx(0.15 * 25 / 100, abs=1e-6)
    expected = solve_kv(env.base_env.lattice, setting.double().numpy(), quad_shift=out[SHIFT_KEY].double().numpy())
    assert out[keys.REWARD].item() == pytest.approx(
        float(
            penalty(
                expected.x_mean,
                expected.y_mean,
                expected.xp2_mean,
                expected.yp2_mean,
                expected.exit,
                env.base_env.lattice.r_max,
            ).reward[0]
        ),
        rel=1e-5,
    )


def test_supervisor_watches_either_mean_envelope(env):
    td = env.reset()  # nominal: X̄ = 5.17 mm, Ȳ = 5.50 mm
    between = Threshold([X_MEAN_KEY, Y_MEAN_KEY], threshold=5.3e-3)
    above_both = Threshold([X_MEAN_KEY, Y_MEAN_KEY], threshold=6.0e-3)
    assert (between(td.clone())[keys.BETA] == 0).all()  # Ȳ alone crossing hands control to ES
    assert (above_both(td.clone())[keys.BETA] == 1).all()


def test_decimated_observation():
    env = TransformedEnv(LEBTEnv(batch_size=2), ObservationDecimation(10))
    check_env_specs(env)
    assert env.reset()[keys.OBSERVATION].shape == (2, 4, 400)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"action_mode": "delta"}, "action_mode"),
        ({"initial_condition": "x"}, "initial_condition"),
        ({"relative_range": 0}, "relative_range"),
        ({"weights": {"w_e": -1}}, "w_e"),
    ],
)
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        LEBTEnv(**kwargs)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_nonfinite_action_fails_only_its_env_with_the_failure_reward(bad):
    """The rule: a non-finite action fails its env (status NONFINITE_ACTION, failure_reward, setting kept); finite
    actions outside the spec are clipped to it and counted."""
    env = LEBTEnv(batch_size=3, failure_reward=-7.0)
    td = env.reset()
    action = torch.zeros(3, 22)
    action[1, 4] = bad
    action[2, :3] = torch.tensor([5.0, -5.0, 0.5])  # two components beyond relative_range = 1
    td.set(keys.ACTION, action)
    out = env.step(td)["next"]
    assert out[keys.STATUS][:, 0].tolist() == [KVStatus.OK, KVStatus.NONFINITE_ACTION, KVStatus.OK]
    assert (
        out[keys.REWARD][1, 0] == -7.0
        and out[keys.REWARD][0, 0] > 0
        and out["terminated"][:, 0].tolist() == [False, True, False]
    )
    assert torch.equal(out[SETTING_KEY][1], td[SETTING_KEY][1])  # the setting in force is kept
    assert out["diag", "action_clipped"][:, 0].tolist() == [0, 0, 2]
    nominal = torch.tensor(env.lattice.quad_nominal, dtype=torch.float32)
    assert torch.allclose(out[SETTING_KEY][2, :3], nominal[:3] + torch.tensor([1.0, -1.0, 0.5]))
    for key in (keys.OBSERVATION, X_MEAN_KEY, ("diag", "fail_z"), ("diag", "exit")):
        assert torch.isfinite(out[key]).all(), key


def test_fail_z_is_finite_for_a_successful_solve(env):
    td = env.reset()
    out = env.step(zero_action(td))["next"]
    assert (out[keys.STATUS] == KVStatus.OK).all() and (out["diag", "fail_z"] == -1.0).all()
    assert (td["diag", "fail_z"] == -1.0).all()


def perturbed_state(n=6):
    """A random-beam plant after reset, with Q1 and Q10 overridden and Q10 shifted in the tensordict, as the
    perturbation transforms leave it."""
    plant = LEBTEnv(batch_size=n, seed=3, initial_condition="random", max_steps=None)
    td = plant.reset()
    override = torch.full((n, 22), float("nan"))
    override[:, 0], override[:, 9] = 1.5, 3.9
    shift = torch.zeros(n, 22)
    shift[:, 9] = 0.12
    td[OVERRIDE_KEY], td[SHIFT_KEY] = override, shift
    return plant, td


def test_predict_equals_a_real_step_and_leaves_the_plant_and_the_tensordict_unchanged():
    plant, td = perturbed_state()
    gen = torch.Generator().manual_seed(0)
    actions = 0.6 * torch.randn(3, 6, 22, generator=gen)  # three candidates per env; some fail
    memory = (plant.last_feasible.clone(), plant.failed.clone(), plant.rng.get_state())
    before = td.clone()
    predicted = plant.predict(td, actions)
    assert predicted.batch_size == (3, 6)
    assert torch.equal(plant.last_feasible, memory[0]) and torch.equal(plant.failed, memory[1])
    assert torch.equal(plant.rng.get_state(), memory[2])
    for key in before.keys(True, True):  # NaN marks a quad not overridden: compare it as a value
        assert torch.equal(td[key].nan_to_num(7.0), before[key].nan_to_num(7.0)), key
    statuses = set()
    for i in range(3):
        stepped = plant.step(td.clone().set(keys.ACTION, actions[i]))["next"]
        plant.load_plant_state({"rng": memory[2], "last_feasible": memory[0], "failed": memory[1]})
        assert torch.equal(predicted[i][keys.STATUS], stepped[keys.STATUS])
        assert torch.equal(predicted[i][keys.OBJECTIVE], stepped[keys.OBJECTIVE])
        ok = stepped[keys.STATUS][:, 0] == 0
        for key in (X_MEAN_KEY, Y_MEAN_KEY, SETTING_KEY):
            assert torch.equal(predicted[i][key][ok], stepped[key][ok])
        assert predicted[i][X_MEAN_KEY][~ok].isnan().all()
        statuses |= set(stepped[keys.STATUS][:, 0].tolist())
    assert 0 in statuses and len(statuses) > 1  # both solved and failed candidates were compared
    # a sub-batch of envs answers for those envs
    sub = plant.predict(td[torch.tensor([1, 4])], actions[0, [1, 4]])
    assert torch.equal(sub[keys.OBJECTIVE], predicted[0][keys.OBJECTIVE][[1, 4]])


def test_predict_refuses_an_action_that_does_not_fit_the_batch():
    plant, td = perturbed_state()
    with pytest.raises(ValueError, match="predict: action of shape \\(5, 22\\)"):
        plant.predict(td, torch.zeros(5, 22))


def test_advance_on_plain_tensors_is_the_step():
    """``advance`` (what the fused rollout calls) returns the step's output but the episode's inputs, bit for bit,
    and keeps the same memory — through clipped, non-finite and failing actions (the fallback observation)."""
    (plant, td), (twin, _) = perturbed_state(), perturbed_state()
    action = 0.8 * torch.randn(6, 22, generator=torch.Generator().manual_seed(1))
    action[0, 3], action[1, :2] = float("nan"), torch.tensor([4.0, -4.0])
    stepped = plant.step(td.clone().set(keys.ACTION, action))["next"]
    inputs = [td[k] for k in (INITIAL_SETTING_KEY, OVERRIDE_KEY, SHIFT_KEY, INIT_KEY)]
    out = twin.advance(action, td[keys.PLANT_STEP], *inputs)
    assert sorted(map(str, out)) == sorted(
        str(k) for k in stepped.keys(True, True) if k not in (INITIAL_SETTING_KEY, OVERRIDE_KEY, SHIFT_KEY, INIT_KEY)
    )
    for key, value in out.items():
        assert value.dtype == stepped[key].dtype and torch.equal(value.nan_to_num(7.0), stepped[key].nan_to_num(7.0))
    status = out[keys.STATUS][:, 0].tolist()
    assert status[0] == KVStatus.NONFINITE_ACTION
    assert out["diag", "action_clipped"][1:, 0].tolist() == (action[1:].abs() > 1.0).sum(-1).tolist()  # range 1
    assert any(s not in (KVStatus.OK, KVStatus.NONFINITE_ACTION) for s in status)  # a failed solve, observed anew
    for key, value in plant.plant_state().items():
        assert torch.equal(value, twin.plant_state()[key]), key


def test_the_action_bounds_are_the_action_specs():
    for mode, bound in (("relative", 0.4), ("absolute", None)):
        plant = LEBTEnv(action_mode=mode, relative_range=0.4)
        low, high = plant._action_bounds
        assert torch.equal(low, plant.action_spec.space.low[0]) and torch.equal(high, plant.action_spec.space.high[0])
        if bound is not None:
            assert (high == bound).all() and (low == -bound).all()


def test_plants_share_a_lattice_file_parsed_once_per_version(tmp_path):
    assert LEBTEnv().lattice is LEBTEnv(batch_size=2).lattice  # the default file, parsed once
    path = tmp_path / "lattice.yaml"
    text = DEFAULT_LATTICE_PATH.read_text()
    path.write_text(text)
    first = LEBTEnv(lattice=path).lattice
    assert LEBTEnv(lattice=str(path)).lattice is first and first.r_max == load_lattice(path).r_max
    path.write_text(text.replace("aperture_r_max_m:", "aperture_r_max_m: 0.03 #", 1))  # a new version: parsed anew
    assert LEBTEnv(lattice=path).lattice.r_max == 0.03 != first.r_max
    with pytest.raises(FileNotFoundError):
        LEBTEnv(lattice=tmp_path / "missing.yaml")
