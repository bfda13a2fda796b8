"""Where the adaptive ES settles at n = 10, and why its tuned point does not settle above cernml adaptive there.

The ES quality benchmark tunes on its 22-parameter problem (seeds 1000–1002) by mean J over its three scenarios.
This script takes the adaptive ES's tuned point (cernml adaptive's tuned values translated: ``from_cernml``) and
its refinement neighbours (``refine_grid``: phase gain k × {2/3, 1, 3/2}, α × {½, 1, 2}), and prints for each of
them the tuning score (and its three scenarios' mean J), and evaluations to the first J ≥ 0.9 and the static
final J (mean of the last 10 %) at n = 22 and at n = 10 (seeds 0…), with the n = 10 final J paired seed by seed
against cernml adaptive's tuned
values on the same instances. A row "α each" keeps the tuned α_i per parameter (the tuned point's α at n = 22)
instead of stating α as the power of all parameters (``alpha_total``), and rows "k·√A" add the gain schedule
(``amp_gain`` ½, the cost measured from the target: ``cost_offset`` = ``amp_target``) at k × ⅔ and × 1.
Mean ± 95 % CI over seeds.

    python scripts/es_n10_frontier.py [--seeds 20] [--evals 800]
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

# scripts/ is on sys.path when a script runs
from bench_es_quality import (
    FROM_CERNML,
    PER_PARAMETER,
    REFINE_GAIN,
    SCENARIOS,
    Problem,
    ci95,
    from_cernml,
    mean_j,
    metrics,
    per_parameter,
    refine_grid,
    study_problem,
    trajectories,
)

from esdrl.stats import paired_mean_ci

TUNE_SEEDS = [1000, 1001, 1002]  # the benchmark's tuning seeds
CERNML_ADAPTIVE = dict(
    gain=8.0,
    osc=0.01,
    sampling=4,  # its tuned values (README), AdaptiveAmplitude's defaults
    adaptive=dict(amplitude_min=0.25, amplitude_max=4.0, midpoint=0.3, sensitivity=7.0),
)


def candidates(n_params: int) -> dict[str, dict]:
    """The tuned point, its 9-point refinement grid (the tuned point is its centre), the tuned point with α
    kept per parameter, and with the gain schedule k·√A at two of the grid's gains, by a label of their factors
    on k and α."""
    tuned = from_cernml(CERNML_ADAPTIVE, n_params)
    out = {}
    for params in refine_grid(FROM_CERNML, tuned):
        gain, power = params["k"] / tuned["k"], params["alpha"] / tuned["alpha"]
        out[f"k × {gain:.2f}, α × {power:.2f}"] = params
    out[PER_PARAMETER] = per_parameter(tuned, n_params)
    for gain in REFINE_GAIN[:2]:  # the gain schedule k·√A, its cost measured from the target (so it does not stall)
        out[f"k·√A, k × {gain:.2f}"] = {
            **tuned,
            "k": tuned["k"] * gain,
            "amp_gain": 0.5,
            "cost_offset": tuned["amp_target"],
        }
    return out


def static_metrics(method: str, params: dict, problem: Problem, seeds: list[int]) -> dict[str, np.ndarray]:
    return metrics(*trajectories(method, params, problem, "static", seeds))


def rows(problem: Problem, seeds: list[int]) -> tuple[dict, dict]:
    """Per candidate: its mean J per scenario on the tuning seeds, and per problem (n = 22 as tuned, n = 10) its
    static metrics per seed; and cernml adaptive's static metrics per seed at n = 10."""
    small = replace(problem, n=10)
    table = {}
    for label, params in candidates(problem.n).items():
        table[label] = {
            "score": [mean_j("es adaptive", params, problem, s, TUNE_SEEDS) for s in SCENARIOS],
            "n22": static_metrics("es adaptive", params, problem, seeds),
            "n10": static_metrics("es adaptive", params, small, seeds),
        }
    return table, static_metrics("cernml adaptive", CERNML_ADAPTIVE, small, seeds)


def main() -> None:
    problem, seeds = study_problem(__doc__.splitlines()[0])
    table, cernml = rows(problem, seeds)
    reach, final = ci95(cernml["evals_to_0.9"]), ci95(cernml["final_J"])
    print(f"{problem}; seeds 0–{seeds[-1]}; score: mean J over the scenarios on seeds {TUNE_SEEDS}")
    print(
        f"cernml adaptive at n = 10: evals to 0.9 {reach[0]:.0f} ± {reach[1]:.0f}, "
        f"static final J {final[0]:.4f} ± {final[1]:.4f}"
    )
    print(
        "candidate | score (static, drift, jump) | n = 22: evals to 0.9, final J | n = 10: evals to 0.9, final J "
        "| n = 10 final J − cernml"
    )
    for label, row in table.items():
        cells = []
        for name in ("n22", "n10"):
            (r, r_ci, _), (f, f_ci, _) = ci95(row[name]["evals_to_0.9"]), ci95(row[name]["final_J"])
            cells.append(f"{r:.0f} ± {r_ci:.0f}, {f:.4f} ± {f_ci:.4f}")
        _, diff, diff_ci = paired_mean_ci(row["n10"]["final_J"], cernml["final_J"])
        scores = ", ".join(f"{j:.3f}" for j in row["score"])
        print(
            f"{label:>20} | {np.mean(row['score']):.4f} ({scores}) | {cells[0]} | {cells[1]} | "
            f"{diff:+.4f} ± {diff_ci:.4f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
