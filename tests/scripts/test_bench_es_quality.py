"""The ES quality benchmark's problem, metrics and method translations (scripts/bench_es_quality.py)."""

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))  # the script imports its sibling bench_es
import bench_es_quality as bench  # noqa: E402

from esdrl.control.es import BoundedES, ESConfig, dither_ratios  # noqa: E402

PLAIN = dict(alpha=8e-4, k=12.0, omega=1.0)  # the tuned plain rule


@pytest.mark.parametrize("scenario", bench.SCENARIOS)
def test_instance_starts_at_J_0_2_inside_the_bounds(scenario):
    inst = bench.Problem().instance(scenario, seed=3)
    assert inst.value(inst.x0, 0) == pytest.approx(0.2, rel=1e-9)
    assert np.all((inst.x0 > inst.low) & (inst.x0 < inst.high))
    assert inst.half.min() == pytest.approx(0.1) and inst.half.max() == pytest.approx(10.0)


def test_drift_moves_the_optimum_linearly_by_drift_widths_per_parameter():
    problem = bench.Problem(drift=2.0)
    inst = problem.instance("drift", seed=1)
    lo, hi = inst.drift_window
    assert np.array_equal(inst.optimum(0), inst.opt0) and np.array_equal(inst.optimum(lo), inst.opt0)
    assert np.allclose(inst.optimum((lo + hi) // 2), inst.opt0 + inst.move * ((hi - lo) // 2) / (hi - lo))
    assert np.allclose(inst.optimum(problem.evals - 1), inst.opt0 + inst.move)
    assert inst.distance(inst.opt0, hi) == pytest.approx(2.0)  # RMS over parameters, in widths


def test_jump_drops_J_to_0_3_at_mid_run():
    inst = bench.Problem().instance("jump", seed=2)
    assert inst.value(inst.opt0, inst.jump_at - 1) == pytest.approx(1.0)
    assert inst.value(inst.opt0, inst.jump_at) == pytest.approx(0.3, rel=1e-9)


def test_first_reach_counts_from_start_and_is_nan_when_never():
    value = np.array([[0.1, 0.95, 0.5, 0.92], [0.1, 0.2, 0.3, 0.4]])
    assert bench.first_reach(value)[0] == 1 and math.isnan(bench.first_reach(value)[1])
    assert bench.first_reach(value, start=2)[0] == 1  # evaluation 3, counted from 2


def test_metrics_final_is_the_mean_of_the_last_tenth_and_lost_below_half():
    inst = bench.Problem(evals=100).instance("static", seed=0)
    value = np.concatenate([np.full((2, 90), 0.95), np.array([[0.9] * 10, [0.4] * 10])], axis=1)
    found = bench.metrics(inst, value, np.zeros_like(value))
    assert found["final_J"] == pytest.approx([0.9, 0.4])
    assert found["lost"].tolist() == [0.0, 1.0]
    assert found["evals_to_0.9"].tolist() == [0.0, 0.0]


def test_bounded_es_climbs_where_holding_stays_at_the_start():
    problem = bench.Problem(evals=400)
    _, es_value, _ = bench.trajectories("es plain", PLAIN, problem, "static", [0, 1])
    _, hold_value, _ = bench.trajectories(bench.HOLD, {}, problem, "static", [0, 1])
    assert np.allclose(hold_value, 0.2)
    assert es_value[:, -40:].mean() > 0.85


def test_from_cernml_gives_cernml_mean_step_and_states_alpha_over_all_parameters():
    cernml = dict(
        gain=8.0,
        osc=0.01,
        sampling=4,
        adaptive=dict(amplitude_min=0.25, amplitude_max=4.0, midpoint=0.3, sensitivity=7.0),
    )
    n = 22
    params = bench.from_cernml(cernml, n)
    omegas = params["omega"] * dither_ratios(n).numpy()
    assert omegas.max() == pytest.approx(2 * math.pi / 4)  # cernml's 4 samples per period at ω_max
    paper_step = np.sqrt(params["alpha"] / n * omegas)  # √(α_i ω_i), α_i = alpha_total / n
    assert paper_step.mean() == pytest.approx((omegas * cernml["osc"]).mean())  # cernml's ω_i Δt · size
    assert params["alpha_total"] and params["k"] == 8.0 and params["amp_max"] == 4.0
    es = BoundedES(
        ESConfig(n_params=n, form="parameter", dt=1.0, maximize=True, normalize=True, low=-1.0, high=1.0, **params)
    )
    assert es.amplitudes.double().numpy() == pytest.approx(paper_step, rel=1e-6)  # half-range 1


def test_per_parameter_and_pinned_keep_the_tuned_step_on_the_tuned_problem():
    tuned = dict(PLAIN, alpha=2.2e-3, alpha_total=True, amplitude="adaptive", amp_target=1.0, amp_min=0.25, amp_max=4.0)
    each = bench.per_parameter(tuned, 22)
    assert each["alpha"] == pytest.approx(1e-4) and not each["alpha_total"]
    pinned = bench.pinned(tuned)
    assert pinned["amp_min"] == pinned["amp_max"] == 4.0
    cfg = dict(n_params=22, form="parameter", dt=1.0, normalize=True, low=-1.0, high=1.0)
    assert np.array_equal(BoundedES(ESConfig(**cfg, **tuned)).amplitudes, BoundedES(ESConfig(**cfg, **each)).amplitudes)
    assert BoundedES(ESConfig(**cfg, **pinned)).max_step.max() == pytest.approx(
        BoundedES(ESConfig(**cfg, **tuned)).max_step.max()
    )


@pytest.mark.parametrize("method", ["es adaptive", "cernml adaptive"])
def test_refine_grid_is_nine_points_around_its_centre(method):
    best = dict(alpha=1e-3, k=8.0) if method.startswith("es") else dict(gain=8.0, osc=0.01)
    grid = bench.refine_grid(method, best)
    assert len(grid) == 9 and grid[len(grid) // 2] == best
    gains = sorted({p["k" if method.startswith("es") else "gain"] for p in grid})
    assert gains == pytest.approx([8.0 * 2 / 3, 8.0, 12.0])


def test_variants_each_change_one_field_of_the_tuned_problem():
    problem = bench.Problem()
    found = bench.variants(problem)
    assert tuple(found) == bench.VARIANTS
    for name, variant in found.items():
        changed = [f for f in ("n", "noise", "drift", "evals") if getattr(variant, f) != getattr(problem, f)]
        assert len(changed) == 1, name
    assert bench.variants(replace(problem, evals=3000))["n10"].evals == 3000
