"""The paper's reward (Reward Structure): hand computation, the hinge, weights, failures."""

import numpy as np
import pytest
import torch

from esdrl.plants.lebt import RewardWeights, load_lattice, penalty, reward, solve_kv, trajectory_diagnostics

R_MAX = 0.0254  # r_band = 12.7 mm, r_tt^2 = 3.2258e-4 m^2

# three grid points; X-bar = 14 mm (1.3 mm above the band), Y-bar = 12 mm (inside it)
TRAJ = np.array(
    [
        [
            [0.010, 0.016, 0.016],  # X
            [0.012, 0.012, 0.012],  # Y
            [0.001, -0.002, 0.003],  # X': mean X'^2 = 14e-6 / 3
            [0.000, 0.003, -0.003],  # Y': mean Y'^2 = 6e-6
        ]
    ]
)
# by hand, per unit weight: <Xbar - r_band>_+ + <Ybar - r_band>_+ = 0.0013; mean X'^2 + mean Y'^2 = 32e-6 / 3;
# |X - Y| = 0.004; |X'| + |Y'| = 0.006; |X^2 + Y^2 - r_tt^2| = |2.56e-4 + 1.44e-4 - 3.2258e-4| = 7.742e-5
UNIT = dict(w_e=0.0013, w_s=32e-6 / 3, w_r=0.004, w_w=0.006, w_t=7.742e-5)


def test_default_weights_against_a_hand_computation():
    p = penalty(*trajectory_diagnostics(TRAJ), R_MAX)
    assert p.env[0] == pytest.approx(1e3 * 0.0013, rel=1e-12)
    assert p.smooth[0] == pytest.approx(2e3 * 32e-6 / 3, rel=1e-12)
    assert p.term[0] == pytest.approx(100 * 0.004 + 10 * 0.006 + 1e3 * 7.742e-5, rel=1e-12)
    assert p.reward[0] == pytest.approx(1.0 / (1.0 + 1.3 + 0.064 / 3 + 0.53742), rel=1e-12)
    assert p.reward[0] == pytest.approx(0.349803, abs=1e-6)


@pytest.mark.parametrize("name", list(UNIT))
def test_each_weight_prices_its_own_term(name):
    w = RewardWeights(**{k: (1.0 if k == name else 0.0) for k in UNIT})
    assert penalty(*trajectory_diagnostics(TRAJ), R_MAX, w).total[0] == pytest.approx(UNIT[name], rel=1e-12)


def test_hinge_and_perfect_beam():
    half = R_MAX / 2
    # mean envelopes inside the band, round parallel exit beam of radius r_tt: P = 0 and R = 1 exactly
    p = penalty([half - 1e-3], [half], [0.0], [0.0], [[half, half, 0.0, 0.0]], R_MAX)
    assert p.total[0] == 0.0 and p.reward[0] == 1.0
    assert penalty([half + 1e-3], [half], [0.0], [0.0], [[half, half, 0.0, 0.0]], R_MAX).env[0] == pytest.approx(1.0)


def test_reward_of_a_solve_nominal_value_and_failures():
    lat = load_lattice()
    res = solve_kv(lat, np.stack([lat.quad_nominal, np.zeros(22)]))
    r = reward(res, lat.r_max)
    assert r[0] == pytest.approx(0.6150, abs=5e-4)  # the calibration in RewardWeights' docstring
    assert np.isnan(r[1])  # the failed solve (beam lost) has no reward here
    from_traj = penalty(*trajectory_diagnostics(res.traj[:1]), lat.r_max).reward
    assert r[0] == pytest.approx(from_traj[0], rel=1e-6)


def test_accepts_torch_and_batches():
    x = torch.tensor([0.010, 0.014])
    p = penalty(x, x, torch.zeros(2), torch.zeros(2), torch.zeros(2, 4) + 0.01, R_MAX)
    np.testing.assert_allclose(p.env, [0.0, 2 * 1e3 * (0.014 - 0.0127)], rtol=1e-6)
    assert p.reward.shape == (2,)
    with pytest.raises(ValueError, match="exit: last axis"):
        penalty(x, x, x, x, torch.zeros(2, 3), R_MAX)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), True, "1"])
def test_weights_are_validated_by_name(bad):
    with pytest.raises(ValueError, match="RewardWeights: w_t=.* is invalid; allowed: a finite number ≥ 0"):
        RewardWeights(w_t=bad)
