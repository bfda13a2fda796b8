"""The adaptive ES's refinement neighbours at n = 22 and n = 10 (scripts/es_n10_frontier.py)."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))  # the script imports bench_es_quality
import es_n10_frontier as script  # noqa: E402
from bench_es_quality import PER_PARAMETER, Problem, from_cernml, mean_j  # noqa: E402

CENTRE, LOWER_GAIN = "k × 1.00, α × 1.00", "k × 0.67, α × 1.00"


def test_the_candidates_are_the_tuned_point_its_nine_neighbours_alpha_each_and_the_gain_schedule():
    found = script.candidates(22)
    tuned = from_cernml(script.CERNML_ADAPTIVE, 22)
    assert len(found) == 12 and found[CENTRE] == tuned
    assert found[LOWER_GAIN]["k"] == pytest.approx(tuned["k"] * 2 / 3)
    assert found[PER_PARAMETER]["alpha_total"] is False
    assert found[PER_PARAMETER]["alpha"] == pytest.approx(tuned["alpha"] / 22)  # the tuned α_i, kept per parameter
    schedule = found["k·√A, k × 1.00"]
    assert schedule["amp_gain"] == 0.5 and schedule["cost_offset"] == tuned["amp_target"]  # measured from the target


def test_a_lower_gain_follows_the_drift_worse_on_the_tuning_seeds():
    found, problem = script.candidates(22), Problem(evals=800)
    centre = mean_j("es adaptive", found[CENTRE], problem, "drift", script.TUNE_SEEDS)
    lower = mean_j("es adaptive", found[LOWER_GAIN], problem, "drift", script.TUNE_SEEDS)
    assert centre == pytest.approx(0.681, abs=0.005) and lower < centre - 0.05


def test_alpha_each_is_the_tuned_point_at_n22_and_slower_to_0_9_at_n10():
    found, problem, seeds = script.candidates(22), Problem(evals=800), [0, 1, 2]
    pair = (CENTRE, PER_PARAMETER)
    at_22 = [script.static_metrics("es adaptive", found[k], problem, seeds)["final_J"] for k in pair]
    np.testing.assert_allclose(at_22[0], at_22[1], rtol=1e-6)
    small = Problem(n=10, evals=800)
    reach = [script.static_metrics("es adaptive", found[k], small, seeds)["evals_to_0.9"] for k in pair]
    assert reach[1].mean() > reach[0].mean() + 10


@pytest.mark.parametrize("argv, field", [(["--seeds", "1"], "--seeds"), (["--evals", "5"], "--evals")])
def test_the_command_line_names_a_bad_field(argv, field, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["es_n10_frontier.py", *argv])
    with pytest.raises(SystemExit):
        script.main()
    assert f"{field} must be at least" in capsys.readouterr().err
