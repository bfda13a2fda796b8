"""Bounded-ES speed: µs per call and per env-step at batch 1 and 1024 with 22 parameters.

Targets: ≤ 30 µs per call at batch 1 (a single CPU env takes the module's lean numpy path), ≤ 1 µs per env-step
at batch 1024. Baseline in the same run: the bare tensor arithmetic of one update (no TensorDict), so the
module's overhead is visible. Rows: the paper's rule in both forms, and the parameter form with the adaptive
options (adaptive amplitude, running cost normalisation, steps normalised to the bounds). The libraries' speed,
measured in the same run as their quality, is in ``scripts/bench_es_quality.py``.

    python scripts/bench_es.py [--repeats 200] [--threads 1]
"""

from __future__ import annotations

import argparse
import math
import time

import torch
from tensordict import TensorDict

from esdrl import keys
from esdrl.control.es import BoundedES, ESConfig


def state(batch: int, n: int) -> TensorDict:
    return TensorDict(
        {
            keys.OBJECTIVE: torch.rand(batch, 1),
            keys.ES_THETA: torch.randn(batch, n),
            keys.ES_STEP: torch.zeros(batch, 1, dtype=torch.int64),
            keys.ES_ENGAGED: torch.ones(batch, 1, dtype=torch.bool),
            keys.BETA: torch.zeros(batch, 1),
            keys.ACTION_RL: torch.randn(batch, n),
        },
        [batch],
    )


def best_of(fn, repeats: int, rounds: int = 40) -> float:
    """Best mean seconds per call over ``rounds`` short rounds of ``repeats`` calls: a loaded machine's
    preemptions fall into some rounds and drop out of the minimum."""
    for _ in range(min(50, repeats)):
        fn()
    best = math.inf
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - start) / repeats)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--params", type=int, default=22)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    n = args.params
    print(f"bounded ES, {n} parameters, torch threads = {args.threads}")
    print(f"{'rule':>18} {'batch':>6} {'µs/call':>10} {'µs/env-step':>12} {'bare µs/call':>13} {'target':>22}")
    adaptive = dict(amplitude="adaptive", amp_target=1.0, cost_norm="running", normalize=True)
    for name, form, options in (("parameter", "parameter", {}), ("feedback", "feedback", {}),
                                ("parameter adaptive", "parameter", adaptive)):
        cfg = ESConfig(n_params=n, form=form, dt=0.01, low=-5.0, high=5.0, **options)
        es = BoundedES(cfg, init_key=keys.ACTION_RL)
        omegas, amps = es.omegas, es.amplitudes
        for batch, target in ((1, "≤ 30 µs/call"), (1024, "≤ 1 µs/env-step")):
            td = state(batch, n)
            for key, spec in es.primer_specs().items():
                if key not in td.keys(True):
                    td.set(key, spec.zero((batch,)))
            seconds = best_of(lambda: es(td), max(50, args.repeats // (1 if batch == 1 else 10)))
            theta, step, cost = td[keys.ES_THETA], td[keys.ES_STEP], td[keys.OBJECTIVE].double()

            def bare():
                phase = torch.remainder(omegas * (step.double() * 0.01), 2 * math.pi) - 5.0 * cost
                return (theta + 0.01 * amps * torch.cos(phase).float()).clamp(-5.0, 5.0)

            bare_s = best_of(bare, max(50, args.repeats // (1 if batch == 1 else 10)))
            print(f"{name:>18} {batch:>6} {seconds * 1e6:>10.1f} {seconds * 1e6 / batch:>12.3f} {bare_s * 1e6:>13.1f} "
                  f"{target:>22}")


if __name__ == "__main__":
    main()
