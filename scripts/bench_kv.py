"""Throughput of the LEBT KV kernel: solves/s with the full 4 x 4000 float32 trajectory plus the reward, with
diagnostics only (store=False), and with the trajectory on one thread (parallel=False), for several batch sizes;
against scipy solve_ivp RK45 on one solve (piecewise between quad edges, i.e. with breakpoints, rtol 1e-6,
atol 1e-12). Output buffers are reused (``out=``). Best of --repeats timings; the JIT is warmed up first.

    python scripts/bench_kv.py [--repeats 5] [--threads N] [--batches 1 64 1024 4096]
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np

from esdrl.plants.lebt import KVResult, load_lattice, reward, solve_kv
from esdrl.plants.lebt.reference import envelope_error, reference_solve


def best_time(fn, repeats: int, min_seconds: float = 0.2) -> tuple[float, float]:
    """Best per-call wall time and its CPU time (all threads) over ``repeats`` timings of ~min_seconds each."""
    fn()
    t0 = time.perf_counter()
    fn()
    calls = max(1, int(min_seconds / max(time.perf_counter() - t0, 1e-9)))
    best = (np.inf, np.inf)
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, ((time.perf_counter() - t0) / calls, (time.process_time() - c0) / calls))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: numba's, i.e. all cores)")
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024, 4096])
    args = ap.parse_args()
    if args.threads:
        numba.set_num_threads(args.threads)
    lat = load_lattice()
    rng = np.random.default_rng(0)

    print(
        f"numba threads {numba.get_num_threads()}, load average {os.getloadavg()[0]:.2f} "
        f"(other processes on these cores lower the numbers)"
    )
    print(
        f"{'B':>6} {'trajectory+reward':>18} {'diagnostics+reward':>19} {'trajectory, 1 thread':>21} "
        f"{'trajectory per CPU-s':>21}   [solves/s]"
    )
    rate = {}
    for b in args.batches:
        g = lat.quad_nominal * rng.uniform(0.97, 1.03, (b, lat.n_quads))
        init = np.tile(lat.init_nominal, (b, 1))
        row = []
        for store, parallel in ((True, None), (False, None), (True, False)):
            out = KVResult.empty(b, lat.n_points, store)

            def step(g=g, init=init, out=out, store=store, parallel=parallel):
                reward(solve_kv(lat, g, init, out=out, store=store, parallel=parallel), lat.r_max)

            wall, cpu = best_time(step, args.repeats)
            row.append(b / wall)
            if store and parallel is None:
                per_cpu = b / cpu
        rate[b] = row
        print(f"{b:>6} {row[0]:>18,.0f} {row[1]:>19,.0f} {row[2]:>21,.0f} {per_cpu:>21,.0f}")

    ref = reference_solve(lat, lat.quad_nominal)
    t_rk45, _ = best_time(
        lambda: reference_solve(lat, lat.quad_nominal, method="RK45", rtol=1e-6, atol=1e-12),
        max(1, args.repeats // 2),
        min_seconds=0.5,
    )
    rk45 = reference_solve(lat, lat.quad_nominal, method="RK45", rtol=1e-6, atol=1e-12)
    kv = solve_kv(lat, lat.quad_nominal)
    print(
        f"\nscipy solve_ivp RK45 (with breakpoints at the 44 edges, rtol 1e-6, atol 1e-12), one solve: "
        f"{1 / t_rk45:,.0f} solves/s, max rel. envelope error {max(envelope_error(rk45, ref)):.1e}"
    )
    print(f"kernel, B = 1: max rel. envelope error {max(envelope_error(kv.traj[0], ref)):.1e} (vs DOP853 rtol 1e-10)")
    for b, row in rate.items():
        print(
            f"  speed-up over RK45 at B = {b:>5}: {row[0] * t_rk45:8,.0f}x (trajectory), {row[1] * t_rk45:8,.0f}x "
            f"(diagnostics)"
        )


if __name__ == "__main__":
    main()
