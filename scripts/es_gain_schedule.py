"""Where the gain schedule stalls: the adaptive ES with ``amp_gain`` on the ES quality benchmark's static problem.

The amplitude values are the ones the README's example passes (cernml adaptive's tuned A ∈ [0.25, 4], midpoint
0.3, sensitivity 7, target 1) with the adaptive ES's translated α, k and ω. For each row: the cost at which the
phase k·y·A(c)^p stops rising toward the target (``phase_turning_point``; "—": it rises all the way), whether
BoundedES warns, evaluations to the first J ≥ 0.9 and the static final J (mean of the last 10 %), mean ± 95 %
CI over seeds 0… — a schedule whose amplitude follows the measured cost (``amp_rate`` near 1) settles at the
turning point instead of the optimum, and ``cost_offset`` = target or a slower ``amp_rate`` removes the stall.

    python scripts/es_gain_schedule.py [--seeds 20] [--evals 800]
"""

from __future__ import annotations

import math
import warnings

from bench_es_quality import (
    Problem,
    ci95,
    metrics,
    study_problem,
    trajectories,
)  # scripts/ is on sys.path when a script runs

from esdrl.control.es import STALL_RATE, ESConfig
from esdrl.control.es_adaptive import phase_turning_point

EXAMPLE = dict(
    alpha=2.73e-3,
    alpha_total=True,
    k=8.0,
    omega=2 * math.pi / 7,
    amplitude="adaptive",
    amp_target=1.0,
    amp_min=0.25,
    amp_max=4.0,
    amp_midpoint=0.3,
    amp_sensitivity=7.0,
)
ROWS = (  # (amp_gain, amp_rate, cost_offset)
    (0.0, 1.0, 0.0),
    (0.5, 1.0, 0.0),
    (0.5, 0.9, 0.0),
    (0.5, 0.7, 0.0),
    (0.5, 0.5, 0.0),
    (0.5, 1.0, 1.0),
)


def row(gain: float, rate: float, offset: float, problem: Problem, seeds: list[int]) -> dict:
    """One configuration's turning point, warning and static-problem metrics over ``seeds``."""
    params = {**EXAMPLE, "amp_gain": gain, "amp_rate": rate, "cost_offset": offset}
    config = ESConfig(n_params=problem.n, **params)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        measured = metrics(*trajectories("es adaptive", params, problem, "static", seeds))
    final = measured["final_J"]
    return {
        "turning_point": phase_turning_point(config),
        "warns": any("stops rising" in str(w.message) for w in caught),
        "evals_to_0.9": ci95(measured["evals_to_0.9"]),
        "final_J": ci95(final),
        "final_min": float(final.min()),
    }


def main() -> None:
    problem, seeds = study_problem(__doc__.splitlines()[0])
    print(f"{problem}; seeds 0–{seeds[-1]}; BoundedES warns above amp_rate {STALL_RATE} where there is a turning point")
    print("amp_gain | amp_rate | cost_offset | turning point | warns | evals to 0.9 [seeds] | static final J (min)")
    for gain, rate, offset in ROWS:
        r = row(gain, rate, offset, problem, seeds)
        turn = "—" if r["turning_point"] is None else f"{r['turning_point']:.3f}"
        (reach, reach_ci, reached), (final, final_ci, _) = r["evals_to_0.9"], r["final_J"]
        reach_text = "never" if reached == 0 else f"{reach:.0f} ± {reach_ci:.0f} [{reached}]"
        print(
            f"{gain:8} | {rate:8} | {offset:11} | {turn:>13} | {'yes' if r['warns'] else 'no':>5} | "
            f"{reach_text:>20} | {final:.3f} ± {final_ci:.3f} ({r['final_min']:.3f})",
            flush=True,
        )


if __name__ == "__main__":
    main()
