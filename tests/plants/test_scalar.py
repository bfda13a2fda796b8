import math

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from esdrl import keys
from esdrl.plants.scalar import B_KEY, X_KEY, ScalarStatus, ScalarTVEnv


def test_specs_pass_check_env_specs():
    check_env_specs(ScalarTVEnv(batch_size=3, seed=0))


def test_exact_zoh_matches_closed_form_and_rk4_converges():
    a, b, u, x0, dt = 1.3, -0.7, 2.5, 0.4, 0.05
    env = ScalarTVEnv(a=a, dt=dt, method="exact")
    x = torch.tensor([[x0]], dtype=torch.float64)
    closed = x0 * math.exp(a * dt) + b * u / a * (math.exp(a * dt) - 1)
    got = env.propagate(x, torch.tensor([[b]], dtype=torch.float64), torch.tensor([[u]], dtype=torch.float64)).item()
    assert got == pytest.approx(closed, rel=1e-12)
    errors = []
    for substeps in (1, 2, 4):
        rk = ScalarTVEnv(a=a, dt=dt, method="rk4", substeps=substeps)
        errors.append(
            abs(
                rk.propagate(
                    x, torch.tensor([[b]], dtype=torch.float64), torch.tensor([[u]], dtype=torch.float64)
                ).item()
                - closed
            )
        )
    assert errors[0] < 1e-7
    # fourth order: halving the step divides the error by ~16
    assert errors[0] / errors[1] == pytest.approx(16, rel=0.15)


def test_step_uses_exogenous_b_and_rewards_v():
    env = ScalarTVEnv(batch_size=2, dt=0.01, x0_low=0.5, x0_high=0.5, seed=0)
    td = env.reset()
    td.set(B_KEY, torch.tensor([[1.0], [-1.0]]))
    td.set(keys.ACTION, torch.tensor([[1.0], [1.0]]))
    nxt = env.step(td)["next"]
    x = nxt.get(X_KEY)
    assert x[0] > x[1]  # the sign of b flips the effect of u
    assert torch.allclose(nxt.get(keys.REWARD), torch.exp(-(x.double() ** 2)).float())
    assert torch.allclose(nxt.get(keys.OBJECTIVE), nxt.get(keys.REWARD))


def test_action_is_saturated():
    env = ScalarTVEnv(dt=0.01, action_bound=2.0, x0_low=0.0, x0_high=0.0)
    td = env.reset()
    td.set(keys.ACTION, torch.tensor([[100.0]]))
    x_big = env.step(td)["next", "diag", "x"]
    td = env.reset()
    td.set(keys.ACTION, torch.tensor([[2.0]]))
    assert torch.equal(env.step(td)["next", "diag", "x"], x_big)


def test_divergence_terminates_with_status_and_no_nan():
    env = ScalarTVEnv(batch_size=2, a=50.0, dt=0.1, x0_low=1.0, x0_high=1.0, x_max=10.0, max_steps=None)
    td = env.reset()
    td.set(keys.ACTION, torch.zeros(2, 1))
    out = env.step(td)["next"]
    assert out["terminated"].all() and out["done"].all()
    assert (out.get(keys.STATUS) == ScalarStatus.DIVERGED).all()
    assert torch.isfinite(out.get(keys.OBSERVATION)).all()
    assert (out.get(keys.OBSERVATION).abs() == 10.0).all()


def test_truncation_at_max_steps():
    env = ScalarTVEnv(batch_size=2, max_steps=3, seed=0)
    td = env.rollout(10, break_when_any_done=True)
    assert td.shape[-1] == 3
    assert td["next", "truncated"][:, -1].all() and not td["next", "terminated"].any()


def test_partial_reset_keeps_other_envs():
    env = ScalarTVEnv(batch_size=3, seed=1)
    td = env.reset()
    td.set(X_KEY, torch.full((3, 1), 0.77))
    td.set(keys.PLANT_STEP, torch.full((3, 1), 9))
    td.set("_reset", torch.tensor([[False], [True], [False]]))
    out = env.reset(td)
    assert out[X_KEY][0].item() == pytest.approx(0.77) and out[X_KEY][2].item() == pytest.approx(0.77)
    assert out[X_KEY][1].item() != pytest.approx(0.77)
    assert out[keys.PLANT_STEP].squeeze(-1).tolist() == [9, 0, 9]


def test_same_seed_same_initial_states():
    a = ScalarTVEnv(batch_size=4, seed=5).reset()[X_KEY]
    b = ScalarTVEnv(batch_size=4, seed=5).reset()[X_KEY]
    c = ScalarTVEnv(batch_size=4, seed=6).reset()[X_KEY]
    assert torch.equal(a, b) and not torch.equal(a, c)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"method": "euler"}, "method"),
        ({"dt": 0.0}, "dt"),
        ({"action_bound": -1.0}, "action_bound"),
        ({"x0_low": 1.0, "x0_high": 0.0}, "x0_low"),
        ({"x_max": 0.1}, "x_max"),
    ],
)
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ScalarTVEnv(**kwargs)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_nonfinite_action_fails_the_env_with_the_worst_objective(bad):
    """A diverged actor (NaN/inf actions) must never score V = 1: the env fails and stays failed."""
    env = ScalarTVEnv(batch_size=3, x0_low=0.0, x0_high=0.0, max_steps=None)
    td = env.reset()
    td.set(keys.ACTION, torch.tensor([[0.0], [bad], [0.0]]))
    out = env.step(td)["next"]
    assert out.get(keys.STATUS)[:, 0].tolist() == [ScalarStatus.OK, ScalarStatus.NONFINITE, ScalarStatus.OK]
    assert out.get(keys.OBJECTIVE)[:, 0].tolist() == [1.0, 0.0, 1.0] and out.get(keys.REWARD)[1, 0] == 0.0
    assert out["terminated"][:, 0].tolist() == [False, True, False]
    assert torch.isfinite(out.get(keys.OBSERVATION)).all() and out.get(keys.OBSERVATION)[1, 0] == env.x_max
    out.set(keys.ACTION, torch.zeros(3, 1))
    again = env.step(out)["next"]  # without a reset the failure is kept
    assert again.get(keys.STATUS)[1, 0] == ScalarStatus.NONFINITE


def test_a_nonfinite_control_direction_fails_the_env():
    env = ScalarTVEnv(batch_size=2, x0_low=0.0, x0_high=0.0)
    td = env.reset()
    td.set(keys.ACTION, torch.zeros(2, 1))
    td.set(("plant", "b"), torch.tensor([[1.0], [float("nan")]]))
    out = env.step(td)["next"]
    assert out.get(keys.STATUS)[:, 0].tolist() == [ScalarStatus.OK, ScalarStatus.NONFINITE]
    assert out.get(keys.OBJECTIVE)[1, 0] == 0.0
