"""The RK4 KV kernel (eq. kvx, kvy): analytic solutions, the converged reference, failure statuses, batching."""

import numpy as np
import pytest
from scipy.stats import spearmanr

from esdrl.plants.lebt import KVResult, KVStatus, integrate_envelopes, load_lattice, solve_kv
from esdrl.plants.lebt.kernel import DEFAULT_WAIST_RESOLUTION
from esdrl.plants.lebt.reference import envelope_error, reference_envelopes, reference_solve
from esdrl.plants.lebt.reward import trajectory_diagnostics

EPS = 1e-5
F32 = 2e-7  # relative resolution of the float32 trajectory, with margin


@pytest.fixture(scope="module")
def lat():
    return load_lattice()


def drift(lat, init, *, K=0.0, r_max=None, **kw):
    """Solve a drift (no elements) on the LEBT grid, emittance EPS in both planes."""
    init = np.atleast_2d(np.asarray(init, dtype=np.float64))
    none = np.zeros((init.shape[0], 0))
    return integrate_envelopes(lat.z, none, none, none, none, EPS, EPS, K, init, r_max or lat.r_max, **kw)


def drift_envelope(z, x0, xp0, eps):
    """Exact envelope of a drift with emittance only: X^2 = X0^2 + 2 X0 X0' z + (X0'^2 + eps^2/X0^2) z^2."""
    return np.sqrt(x0**2 + 2 * x0 * xp0 * z + (xp0**2 + eps**2 / x0**2) * z**2)


# ------------------------------------------------------------------------------------------------- analytic checks
def test_drift_with_emittance_only_matches_the_analytic_envelope(lat):
    init = np.array([[3e-3, 2e-3, 1e-3, -2e-3], [1.5e-3, 4.5e-3, -1e-3, 5e-3]])
    res = drift(lat, init, r_max=1.0)
    assert np.all(res.ok)
    for b in range(2):
        for plane in (0, 1):
            exact = drift_envelope(lat.z, init[b, plane], init[b, plane + 2], EPS)
            np.testing.assert_allclose(res.traj[b, plane], exact, rtol=F32)
            assert res.exit[b, plane] == pytest.approx(exact[-1], rel=1e-10)
        assert res.x_mean[b] == pytest.approx(drift_envelope(lat.z, init[b, 0], init[b, 2], EPS).mean(), rel=1e-10)


def test_round_beam_stays_round_with_space_charge(lat):
    init = [2.5e-3, 2.5e-3, 1e-3, 1e-3]
    res = drift(lat, init, K=lat.K, r_max=1.0)
    assert res.ok[0]
    np.testing.assert_array_equal(res.traj[0, 0], res.traj[0, 1])
    np.testing.assert_array_equal(res.traj[0, 2], res.traj[0, 3])
    # and the space charge is there: the beam ends well above the emittance-only drift
    assert res.exit[0, 0] > 1.5 * drift_envelope(lat.z_max, 2.5e-3, 1e-3, EPS)


def test_matched_radius_of_constant_focusing_is_an_equilibrium(lat):
    kappa, K = 5.0, 3e-5
    # kappa X = eps^2 / X^3 + K / (2 X)  <=>  kappa X^4 - (K/2) X^2 - eps^2 = 0
    x_m = np.sqrt((K / 2 + np.sqrt(K**2 / 4 + 4 * kappa * EPS**2)) / (2 * kappa))
    element = np.array([[-1.0]]), np.array([[lat.z_max + 1.0]]), np.array([[kappa]]), np.array([[kappa]])
    res = integrate_envelopes(lat.z, *element, EPS, EPS, K, np.array([[x_m, x_m, 0.0, 0.0]]), lat.r_max)
    assert res.ok[0] and 2.4e-3 < x_m < 2.6e-3
    np.testing.assert_allclose(res.traj[0, :2], x_m, rtol=F32)
    np.testing.assert_allclose(res.exit[0], [x_m, x_m, 0.0, 0.0], rtol=1e-10, atol=1e-12)
    # a mismatched beam in the same channel is not stationary (the test can fail)
    off = integrate_envelopes(lat.z, *element, EPS, EPS, K, np.array([[1.2 * x_m, x_m, 0.0, 0.0]]), lat.r_max)
    assert np.ptp(off.traj[0, 0]) > 0.3 * x_m


# ----------------------------------------------------------------------------------------- converged reference
@pytest.mark.parametrize("shift_mm", [0, 75, 150])
def test_nominal_and_q10_shifts_match_the_reference(lat, shift_mm):
    shift = np.zeros(22)
    shift[lat.quad_index("Q10")] = shift_mm * 1e-3
    res = solve_kv(lat, lat.quad_nominal, quad_shift=shift)
    assert res.ok[0]
    assert max(envelope_error(res.traj[0], reference_solve(lat, lat.quad_nominal, quad_shift=shift))) <= 1e-6


def test_edges_on_grid_points_touching_overlapping_and_inside_one_step():
    z = np.linspace(0.0, 1.0, 401)
    # on-grid [z80, z120]; touching it; overlapping that (G adds); both edges inside one step; past the end
    q_start = np.array([[z[80], z[120], 0.47, 0.6011, 0.8]])
    q_end = np.array([[z[120], 0.5, 0.55, 0.6019, 1.7]])
    kx = np.array([[20.0, -25.0, 15.0, 300.0, -8.0]])
    init = np.array([[2e-3, 3e-3, 1e-3, -2e-3]])
    res = integrate_envelopes(z, q_start, q_end, kx, -kx, EPS, 1.2e-5, 3e-5, init, 0.0254)
    ref = reference_envelopes(z, q_start[0], q_end[0], kx[0], -kx[0], EPS, 1.2e-5, 3e-5, init[0])
    assert res.ok[0]
    assert max(envelope_error(res.traj[0], ref)) <= 1e-6
    # the same without the short element differs: the sub-step inside one grid step is integrated
    cut = integrate_envelopes(z, q_start[:, :3], q_end[:, :3], kx[:, :3], -kx[:, :3], EPS, 1.2e-5, 3e-5, init, 0.0254)
    assert max(envelope_error(cut.traj[0], ref)) > 1e-4


@pytest.mark.slow
def test_random_settings_match_the_reference_and_tight_waists_are_flagged(lat):
    rng = np.random.default_rng(0)
    n = 200
    g = lat.quad_nominal * rng.uniform(0.9, 1.1, (n, 22))
    init = rng.uniform(lat.init_low, lat.init_high, (n, 4))
    raw = solve_kv(lat, g, init, waist_resolution=0.0)
    flag = solve_kv(lat, g, init, store=False).status == KVStatus.UNDER_RESOLVED
    err, waist = np.full(n, np.nan), np.full(n, np.nan)
    for i in np.flatnonzero(raw.ok):
        ref = reference_solve(lat, g[i], init[i])
        err[i] = max(envelope_error(raw.traj[i], ref))
        waist[i] = min((ref[0] ** 2).min() / lat.eps_x, (ref[1] ** 2).min() / lat.eps_y) / lat.dz
    ok = np.isfinite(err)
    assert ok.sum() > 180
    assert np.median(err[ok]) <= 1e-6 and err[ok].max() <= 1e-3
    assert spearmanr(waist[ok], err[ok]).statistic < -0.8
    flagged = ok & flag
    assert flagged.sum() >= 1
    assert np.all(err[flagged] > np.percentile(err[ok & ~flag], 95))
    assert np.all(waist[flagged] <= DEFAULT_WAIST_RESOLUTION * 1.05)


# ---------------------------------------------------------------------------------------------- failure statuses
def test_tight_waist_is_flagged_under_resolved_before_it(lat):
    x0, xp0 = 3e-3, -30e-3  # waist of 0.33 mm at z = 0.099 m
    res = drift(lat, [x0, 3e-3, xp0, 0.0])
    thr = np.sqrt(DEFAULT_WAIST_RESOLUTION * EPS * lat.dz)
    k = np.argmax(drift_envelope(lat.z, x0, xp0, EPS) <= thr)
    assert res.status[0] == KVStatus.UNDER_RESOLVED
    assert res.fail_z[0] == lat.z[k] and 0.05 < lat.z[k] < 0.099
    assert np.all(np.isfinite(res.traj[0, :, :k])) and np.all(np.isnan(res.traj[0, :, k:]))
    assert np.isnan(res.x_mean[0]) and np.all(np.isnan(res.exit[0]))


def test_waist_squeezed_to_zero_is_numerical_without_the_check(lat):
    res = drift(lat, [3e-3, 3e-3, -0.2, 0.0], waist_resolution=0.0)  # waist 0.05 mm at z = 15 mm
    assert res.status[0] == KVStatus.NUMERICAL
    assert 0.015 < res.fail_z[0] < 0.03


def test_zero_gradients_lose_the_beam_where_the_reference_leaves_the_aperture(lat):
    res = solve_kv(lat, np.zeros(22))
    ref = reference_solve(lat, np.zeros(22))
    k = np.argmax(np.max(ref[:2], axis=0) > lat.r_max)
    assert res.status[0] == KVStatus.BEAM_LOST
    assert 3.0 < lat.z[k] < 11.0 and res.fail_z[0] == lat.z[k]
    assert np.nanmax(res.traj[0, :2]) <= lat.r_max


def test_strong_defocusing_loses_the_beam_quickly(lat):
    z = lat.z
    defocus = np.array([[0.5]]), np.array([[0.9]]), np.array([[-400.0]]), np.array([[-400.0]])
    res = integrate_envelopes(z, *defocus, EPS, EPS, lat.K, np.array([[3e-3, 3e-3, 0.0, 0.0]]), lat.r_max)
    assert res.status[0] == KVStatus.BEAM_LOST and 0.5 < res.fail_z[0] < 1.0


@pytest.mark.parametrize(
    "init, status",
    [
        ([np.nan, 3e-3, 0.0, 0.0], KVStatus.NUMERICAL),
        ([3e-3, 3e-3, np.inf, 0.0], KVStatus.NUMERICAL),
        ([0.0, 3e-3, 0.0, 0.0], KVStatus.NUMERICAL),
        ([-1e-3, 30e-3, 0.0, 0.0], KVStatus.NUMERICAL),  # precedence over BEAM_LOST
        ([0.1e-3, 30e-3, 0.0, 0.0], KVStatus.UNDER_RESOLVED),  # precedence over BEAM_LOST
        ([3e-3, 30e-3, 0.0, 0.0], KVStatus.BEAM_LOST),
    ],
)
def test_invalid_initial_conditions_fail_at_the_entrance(lat, init, status):
    res = solve_kv(lat, lat.quad_nominal, init)
    assert res.status[0] == status and res.fail_z[0] == 0.0
    assert np.all(np.isnan(res.traj[0]))


def test_a_failed_env_does_not_affect_the_others(lat):
    shift = np.zeros((4, 22))
    shift[2, 9] = 0.1
    g = np.stack([lat.quad_nominal, np.zeros(22), lat.quad_nominal, lat.quad_nominal])
    init = np.tile(lat.init_nominal, (4, 1))
    init[3] = [3e-3, 3e-3, -0.2, 0.0]
    res = solve_kv(lat, g, init, shift)
    assert res.status.tolist() == [KVStatus.OK, KVStatus.BEAM_LOST, KVStatus.OK, KVStatus.UNDER_RESOLVED]
    for b in (0, 2):
        solo = solve_kv(lat, g[b], init[b], shift[b])
        np.testing.assert_array_equal(res.traj[b], solo.traj[0])
        assert res.x_mean[b] == solo.x_mean[0] and np.array_equal(res.exit[b], solo.exit[0])
    assert np.isnan(res.fail_z[[0, 2]]).all()


# ------------------------------------------------------------------------------------------ batching and options
def test_batched_equals_unbatched_and_parallel_equals_serial(lat):
    rng = np.random.default_rng(3)
    n = 300  # three chunks
    g = lat.quad_nominal * rng.uniform(0.95, 1.05, (n, 22))
    init = rng.uniform(lat.init_low, lat.init_high, (n, 4))
    shift = np.zeros((n, 22))
    shift[:, 9] = rng.uniform(0.0, 0.15, n) * (rng.random(n) < 0.3)
    par = solve_kv(lat, g, init, shift, parallel=True)
    ser = solve_kv(lat, g, init, shift, parallel=False)
    for name in ("traj", "x_mean", "y_mean", "xp2_mean", "yp2_mean", "exit", "status", "fail_z"):
        np.testing.assert_array_equal(getattr(par, name), getattr(ser, name), err_msg=name)
    assert par.ok.sum() > 250
    for b in (0, 137, 299):
        solo = solve_kv(lat, g[b], init[b], shift[b])
        np.testing.assert_array_equal(solo.traj[0], par.traj[b])
        assert solo.status[0] == par.status[b]


def test_per_env_quad_shift_moves_only_that_quad(lat):
    shift = np.zeros((2, 22))
    shift[1, lat.quad_index("Q10")] = 0.1
    res = solve_kv(lat, np.tile(lat.quad_nominal, (2, 1)), None, shift)
    before = lat.z < lat.quad_start[lat.quad_index("Q10")]
    np.testing.assert_array_equal(res.traj[0][:, before], res.traj[1][:, before])
    assert np.max(np.abs(res.traj[0, 0, ~before] - res.traj[1, 0, ~before])) > 1e-4


def test_diagnostics_match_the_trajectory_and_store_false(lat):
    g = lat.quad_nominal * np.array([[1.0], [1.05], [0.95]])
    res = solve_kv(lat, g)
    for mine, from_traj in zip(
        (res.x_mean, res.y_mean, res.xp2_mean, res.yp2_mean, res.exit), trajectory_diagnostics(res.traj)
    ):
        np.testing.assert_allclose(mine, from_traj, rtol=F32)
    out = KVResult.empty(3, lat.n_points, store=False)
    fast = solve_kv(lat, g, out=out, store=False)
    assert fast is out and fast.traj is None
    for name in ("x_mean", "y_mean", "xp2_mean", "yp2_mean", "exit", "status"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(res, name))
    again = solve_kv(lat, g, out=KVResult.empty(3, lat.n_points))
    np.testing.assert_array_equal(again.traj, res.traj)


def test_input_errors_name_the_argument(lat):
    none = np.zeros((1, 0))
    init = np.array([[3e-3, 3e-3, 0.0, 0.0]])
    with pytest.raises(ValueError, match="z: must be uniform"):
        integrate_envelopes(np.array([0.0, 1.0, 3.0]), none, none, none, none, EPS, EPS, 0.0, init, 1.0)
    with pytest.raises(ValueError, match=r"init: must have shape \(1, 4\)"):
        solve_kv(lat, lat.quad_nominal, [1e-3, 1e-3, 0.0])
    with pytest.raises(ValueError, match="waist_resolution"):
        solve_kv(lat, lat.quad_nominal, waist_resolution=-1.0)
    with pytest.raises(ValueError, match="out: buffers must match batch 1"):
        solve_kv(lat, lat.quad_nominal, out=KVResult.empty(2, lat.n_points))
    with pytest.raises(ValueError, match="out: buffers must match"):
        solve_kv(lat, lat.quad_nominal, out=KVResult.empty(1, lat.n_points), store=False)
