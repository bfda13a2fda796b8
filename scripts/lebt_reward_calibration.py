"""Calibration of the default LEBT reward weights: nominal R against what a quick optimiser reaches.

With ``RewardWeights()`` (or weights given on the command line) it prints the penalty terms and R of the nominal
setting, of the best of --n-random random +-10 % perturbations of it, and of a batched (1+lambda) evolution
strategy started from nominal (multiplicative Gaussian steps, step size x1.5 on success / x0.7 on failure,
gradients clipped to the lattice's limits; failed solves score R = 0). Nominal initial condition throughout.

    python scripts/lebt_reward_calibration.py [--generations 800] [--lam 256] [--weights W_E W_S W_R W_W W_T]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from esdrl.plants.lebt import RewardWeights, load_lattice, penalty, solve_kv


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=800)
    ap.add_argument("--lam", type=int, default=256, help="candidates per generation")
    ap.add_argument("--n-random", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--weights", type=float, nargs=5, metavar=("W_E", "W_S", "W_R", "W_W", "W_T"))
    args = ap.parse_args()
    lat = load_lattice()
    weights = RewardWeights(*args.weights) if args.weights else RewardWeights()
    lo, hi = lat.gradient_limits
    rng = np.random.default_rng(args.seed)

    def evaluate(g):
        res = solve_kv(lat, g, store=False)
        p = penalty(res.x_mean, res.y_mean, res.xp2_mean, res.yp2_mean, res.exit, lat.r_max, weights)
        return np.nan_to_num(p.reward, nan=0.0), p, res

    def report(name, g):
        r, p, res = evaluate(g)
        x, y, xp, yp = res.exit[0]
        print(
            f"{name:<28} R = {r[0]:.4f}   P_env {p.env[0]:.3f}  P_smooth {p.smooth[0]:.3f}  P_term {p.term[0]:.3f}"
            f"   exit X {x * 1e3:.2f} mm, Y {y * 1e3:.2f} mm, X' {xp * 1e3:.2f}, Y' {yp * 1e3:.2f} mrad"
        )

    print(f"weights: {weights}")
    report("nominal", lat.quad_nominal)

    cand = lat.quad_nominal * rng.uniform(0.9, 1.1, (args.n_random, lat.n_quads))
    r, _, _ = evaluate(cand)
    report(f"best of {args.n_random} random +-10 %", cand[np.argmax(r)])

    t0 = time.perf_counter()
    best = lat.quad_nominal.copy()
    best_r = evaluate(best)[0][0]
    sigma = 0.05
    for _ in range(args.generations):
        cand = np.clip(best * (1.0 + sigma * rng.standard_normal((args.lam, lat.n_quads))), lo, hi)
        r, _, _ = evaluate(cand)
        k = int(np.argmax(r))
        if r[k] > best_r:
            best, best_r, sigma = cand[k], r[k], min(1.5 * sigma, 0.3)
        else:
            sigma = max(0.7 * sigma, 1e-3)
    elapsed = time.perf_counter() - t0
    report(f"(1+{args.lam}) ES, {args.generations} gen.", best)
    print(f"ES: {args.generations * args.lam:,} solves in {elapsed:.1f} s; gradients / nominal:")
    print("  " + " ".join(f"{v:.2f}" for v in best / lat.quad_nominal))


if __name__ == "__main__":
    main()
