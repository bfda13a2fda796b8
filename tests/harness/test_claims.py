"""Claims judged on known numbers: the interval, the side of the bound, pairing, and what is not comparable."""

import math

import pytest
from scipy import stats

from esdrl.harness.claims import (
    CLAIMS,
    FAILS,
    HOLDS,
    NOT_COMPARABLE,
    Claim,
    Finding,
    all_hold,
    bound_finding,
    judge_all,
    lebt_window,
    paired_finding,
)


def test_a_bound_holds_only_when_the_whole_interval_clears_it():
    values = [0.95, 0.96, 0.97]
    half = stats.t.ppf(0.975, 2) * 0.01 / math.sqrt(3)
    found = bound_finding(values, 0.9, True, "V")
    assert found.verdict == HOLDS
    assert found.value == "0.960 ± 0.025 (n=3)" and round(half, 3) == 0.025  # digits the interval supports
    assert bound_finding(values, 0.955, True, "V").verdict == FAILS  # the interval reaches below 0.955
    assert bound_finding(values, 1.0, False, "V").verdict == HOLDS
    assert bound_finding([0.99], 0.9, True, "V").verdict == NOT_COMPARABLE  # one value: no interval
    assert bound_finding([0.99, math.nan, 0.98], 0.9, True, "V").value.endswith("(n=2)")  # NaNs are left out


def test_a_paired_difference_uses_the_same_seeds_and_drops_incomplete_pairs():
    a, b = [1.0, 2.0, 3.0, math.nan], [0.0, 1.1, 1.9, 5.0]
    found = paired_finding(a, b, "A", "B", "reward", higher_is_claimed=True)
    assert found.verdict == HOLDS and "(n=3)" in found.value and found.value.startswith("A − B reward: ")
    lower = paired_finding(a, b, "A", "B", "reward", higher_is_claimed=False)
    assert lower.verdict == FAILS and "is > 0" in lower.why
    noisy = paired_finding([1.0, 0.0, 1.0], [0.0, 1.0, 0.5], "A", "B", "reward", True)
    assert noisy.verdict == FAILS and "includes 0" in noisy.why


def test_a_compound_claim_needs_every_part():
    ok, bad, na = Finding("1", HOLDS, "a"), Finding("2", FAILS, "b"), Finding("3", NOT_COMPARABLE, "c")
    assert all_hold([ok, ok]).verdict == HOLDS
    assert all_hold([ok, bad]) == Finding("1; 2", FAILS, "b")
    assert all_hold([bad, na]).verdict == NOT_COMPARABLE


def test_lebt_windows_are_combined_by_length_and_must_tile_the_range():
    result = {
        "metrics": {
            "drl": {
                "mean_reward_steps_0_100": {"per_seed": [1.0, 0.0]},
                "mean_reward_steps_100_160": {"per_seed": [0.0, 1.0]},
                "min_reward_steps_0_100": {"per_seed": [0.5, 0.2]},
                "min_reward_steps_100_160": {"per_seed": [0.1, 0.4]},
            }
        }
    }
    assert lebt_window(result, "drl", "mean", 0, 160) == pytest.approx([100 / 160, 60 / 160])
    assert lebt_window(result, "drl", "min", 0, 160) == [0.1, 0.2]
    row = Claim(
        "x", "lebt_robustness", "s", "q", "p", lambda r: Finding(str(lebt_window(r, "drl", "mean", 0, 200)), HOLDS, "")
    )
    assert row.finding({"lebt_robustness": result})["verdict"] == NOT_COMPARABLE  # [160, 200) is missing


def test_every_claim_has_a_row_and_a_study_that_did_not_run_is_not_comparable():
    rows = judge_all({})
    assert [r["id"] for r in rows] == [c.id for c in CLAIMS]
    assert len({c.id for c in CLAIMS}) == len(CLAIMS)
    assert {r["verdict"] for r in rows} == {NOT_COMPARABLE}
    assert {c.study for c in CLAIMS} == {"scalar_tv", "lebt_kv", "lebt_robustness", "fetch_moving_goal"}


def test_the_fig1_claims_on_known_results():
    def per_seed(*values):
        return {"per_seed": list(values)}

    result = {
        "f_values": [0.05, 5.0],
        "v_threshold": 0.9,
        "metrics": {
            "es": {
                "f=0.05": {"mean_v_last_half": per_seed(0.99, 0.98, 0.99)},
                "f=5": {"mean_v_last_half": per_seed(0.97, 0.96, 0.97)},
            },
            "drl": {
                "f=0.05": {"mean_v_last_half": per_seed(0.2, 0.1, 0.3), "time_to_v_above": per_seed(0.1, None, 0.2)},
                "f=5": {"mean_v_last_half": per_seed(0.5, 0.4, 0.6)},
            },
        },
    }
    rows = {r["id"]: r for r in judge_all({"scalar_tv": result})}
    assert rows["fig1-es-low"]["verdict"] == HOLDS and rows["fig1-es-high"]["verdict"] == HOLDS
    assert rows["fig1-rl-high"]["verdict"] == HOLDS
    # DRL fell behind ES, but one seed never reached V > 0.9: "reaches the maximizer" does not hold
    assert rows["fig1-rl-low"]["verdict"] == FAILS and "2 of 3 seeds" in rows["fig1-rl-low"]["why"]
