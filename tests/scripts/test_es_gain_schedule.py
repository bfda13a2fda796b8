"""The gain schedule's stall on the ES quality benchmark's static problem (scripts/es_gain_schedule.py)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))  # the script imports bench_es_quality
import es_gain_schedule as script  # noqa: E402
from bench_es_quality import Problem  # noqa: E402

SEEDS = [0, 1, 2]


def test_a_schedule_that_follows_the_measured_cost_settles_at_the_turning_point():
    stalled = script.row(0.5, 1.0, 0.0, Problem(evals=800), SEEDS)
    assert stalled["warns"] and stalled["turning_point"] == pytest.approx(0.683, abs=1e-3)
    assert stalled["final_J"][0] == pytest.approx(0.72, abs=0.03)  # there, not at the optimum
    assert stalled["evals_to_0.9"][2] == 0  # no seed ever reaches 0.9


@pytest.mark.parametrize("gain, rate, offset", [(0.5, 1.0, 1.0), (0.0, 1.0, 0.0)])
def test_the_target_as_offset_or_no_schedule_climbs_to_the_optimum(gain, rate, offset):
    climbed = script.row(gain, rate, offset, Problem(evals=800), SEEDS)
    assert not climbed["warns"] and climbed["turning_point"] is None
    assert climbed["final_J"][0] > 0.98 and climbed["evals_to_0.9"][2] == len(SEEDS)
