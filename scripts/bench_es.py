"""Bounded-ES speed: µs per call at batch 1 and per env-step at batch 1024 (22 parameters), beside
cernml-extremum-seeking's ``ExtremumSeeker.calc_next_step`` measured in the same run.

Targets: ≤ 30 µs per call at batch 1 (a single CPU env takes the module's lean numpy path) and ≤ 1 µs per
env-step at batch 1024, for the paper's rule and with the adaptive options. The machine may be shared: every
figure is the median over ``--repeats`` repeats of the best of several short timing rounds (preemptions fall
into some rounds and drop out), in CPU time of this thread, and each row also gives its ratio to cernml's call
timed right before it in the same repeat. Without the ``bench`` extra the cernml column is left out.

    python scripts/bench_es.py [--repeats 5] [--calls 300] [--threads 1]
"""

from __future__ import annotations

import argparse
import functools
import math
import statistics
import time

import numpy as np
import torch
from tensordict import TensorDict

from esdrl import keys
from esdrl.control.es import BoundedES, ESConfig

# the adaptive rule as bench_es_quality.py tunes it, then with the gain schedule (its cost measured from the target,
# so that its phase rises all the way: es_adaptive.phase_turning_point) and the running cost normalisation added
# (every option at once: the costliest call)
TUNED = dict(
    amplitude="adaptive", amp_target=1.0, amp_min=0.25, amp_max=4.0, amp_rate=1.0, normalize=True, alpha_total=True
)
RULES = (
    ("parameter", "parameter", {}),
    ("feedback", "feedback", {}),
    ("parameter adaptive", "parameter", TUNED),
    ("+ gain schedule", "parameter", dict(TUNED, amp_gain=0.5, cost_offset=1.0)),
    ("+ running cost", "parameter", dict(TUNED, amp_gain=0.5, cost_norm="running")),
    ("parameter decay", "parameter", dict(amplitude="decay", amp_max=2.0, normalize=True)),
)


def state(batch: int, n: int, es: BoundedES | None = None) -> TensorDict:
    td = TensorDict(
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
    for key, spec in ({} if es is None else es.primer_specs()).items():
        if key not in td.keys(True):
            td.set(key, spec.zero((batch,)))
    return td


def best_of(fn, repeats: int, rounds: int = 40, clock=time.perf_counter) -> float:
    """Best mean seconds per call over ``rounds`` short rounds of ``repeats`` calls: a loaded machine's
    preemptions fall into some rounds and drop out of the minimum."""
    for _ in range(min(50, repeats)):
        fn()
    best = math.inf
    for _ in range(rounds):
        start = clock()
        for _ in range(repeats):
            fn()
        best = min(best, (clock() - start) / repeats)
    return best


def cpu_best_of(fn, calls: int) -> float:
    """µs per call: the best of 15 rounds, in this thread's CPU time."""
    return best_of(fn, calls, rounds=15, clock=time.thread_time) * 1e6


def cernml_call(n: int):
    """One ``calc_next_step`` of cernml's plain ES on ``n`` parameters, or ``None`` without the library."""
    try:
        import cernml.extremum_seeking as ces
    except ImportError:
        return None
    seeker = ces.ExtremumSeeker(gain=-12.0, oscillation_size=0.02, oscillation_sampling=4)
    step = ces.Step(np.zeros(n), bounds=(-np.ones(n), np.ones(n)))
    return lambda: seeker.calc_next_step(step, cost=0.5)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="repeats; the median is printed")
    parser.add_argument("--calls", type=int, default=300, help="calls per timing round at batch 1")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--params", type=int, default=22)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    n, cernml = args.params, cernml_call(args.params)
    rows = {}
    for name, form, options in RULES:
        cfg = ESConfig(n_params=n, form=form, dt=0.01, low=-5.0, high=5.0, **options)
        es = BoundedES(cfg, init_key=keys.ACTION_RL)
        rows[name] = (es, state(1, n, es), state(1024, n, es))
    samples = {name: [] for name in rows}
    for _ in range(args.repeats):
        for name, (es, one, many) in rows.items():
            # cernml timed right before each row: the machine's speed can change within a repeat
            base = cpu_best_of(cernml, args.calls) if cernml is not None else math.nan
            b1 = cpu_best_of(functools.partial(es, one), args.calls)
            b1024 = cpu_best_of(functools.partial(es, many), max(3, args.calls // 100)) / 1024
            samples[name].append((b1, b1024, base, b1 / base))
    print(
        f"bounded ES, {n} parameters, torch threads {args.threads}; median of {args.repeats} repeats "
        "(CPU time of this thread)"
    )
    print(
        f"{'rule':>18} | {'µs/call b=1':>11} | {'µs/env-step b=1024':>18} | {'cernml µs/call':>14} | "
        f"{'ES / cernml':>11}"
    )
    for name, values in samples.items():
        b1, b1024, base, ratio = (statistics.median(column) for column in zip(*values))
        print(f"{name:>18} | {b1:>11.1f} | {b1024:>18.3f} | {base:>14.1f} | {ratio:>11.2f}")
    print("targets: ≤ 30 µs/call at batch 1, ≤ 1 µs/env-step at batch 1024")


if __name__ == "__main__":
    main()
