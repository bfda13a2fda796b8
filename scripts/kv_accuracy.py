"""Accuracy of the RK4 KV kernel against a converged adaptive reference (DOP853, rtol 1e-10, restarted at edges).

Prints the max relative envelope error (max over z of |X - X_ref|/X_ref, same for Y) for the nominal setting,
for nominal with Q10 shifted by 0..150 mm, and for random settings within +-10 % of nominal with initial
conditions from the paper's box; and how the kernel's UNDER_RESOLVED flag matches the worst of them.
Targets: <= 1e-6 on nominal and every shift; random median <= 1e-6, max <= 1e-3.

    python scripts/kv_accuracy.py [--n-random 200] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.stats import spearmanr

from esdrl.plants.lebt import KVStatus, load_lattice, solve_kv
from esdrl.plants.lebt.kernel import DEFAULT_WAIST_RESOLUTION
from esdrl.plants.lebt.reference import envelope_error, reference_solve

SHIFTS_MM = (0, 25, 50, 75, 100, 125, 150)


def kernel_errors(lattice, gradients, init, shift):
    """Max relative X and Y error of each env (NaN where the kernel failed) and the kernel's statuses, with the
    under-resolution check off (so every env that stays in the aperture is compared) and on (the flag)."""
    raw = solve_kv(lattice, gradients, init, shift, waist_resolution=0.0)
    flagged = solve_kv(lattice, gradients, init, shift, store=False)
    errors = np.full((len(gradients), 2), np.nan)
    waist = np.full(len(gradients), np.nan)  # min over z of X^2 / (eps h), the waist's length in steps
    for i in np.flatnonzero(raw.ok):
        ref = reference_solve(lattice, gradients[i], init[i], shift[i])
        errors[i] = envelope_error(raw.traj[i], ref)
        waist[i] = min((ref[0] ** 2).min() / lattice.eps_x, (ref[1] ** 2).min() / lattice.eps_y) / lattice.dz
    return errors, waist, raw.status, flagged.status


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-random", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    lat = load_lattice()
    q10 = lat.quad_index("Q10")

    print(f"grid: {lat.n_points} points, h = {lat.dz * 1e3:.4f} mm; trajectories are float32 (resolution ~6e-8)")
    print("\nsetting                  err X      err Y      status")
    shifts = np.zeros((len(SHIFTS_MM), lat.n_quads))
    shifts[:, q10] = np.array(SHIFTS_MM) * 1e-3
    n_s = len(SHIFTS_MM)
    errs, _, _, status = kernel_errors(
        lat, np.tile(lat.quad_nominal, (n_s, 1)), np.tile(lat.init_nominal, (n_s, 1)), shifts
    )
    for mm, e, s in zip(SHIFTS_MM, errs, status):
        print(f"nominal, Q10 +{mm:3d} mm   {e[0]:.2e}   {e[1]:.2e}   {KVStatus(s).name}")
    worst_det = np.nanmax(errs)
    print(f"max over nominal and shifts: {worst_det:.2e} (target <= 1e-6: {'PASS' if worst_det <= 1e-6 else 'FAIL'})")

    rng = np.random.default_rng(args.seed)
    n = args.n_random
    g = lat.quad_nominal * rng.uniform(0.9, 1.1, (n, lat.n_quads))
    init = rng.uniform(lat.init_low, lat.init_high, (n, 4))
    errs, waist, raw_status, status = kernel_errors(lat, g, init, np.zeros((n, lat.n_quads)))
    err = errs.max(axis=1)  # NaN where not compared
    compared = np.isfinite(err)
    flag = status == KVStatus.UNDER_RESOLVED
    print(f"\n{n} random settings (gradients nominal x U[0.9, 1.1], initial condition from the paper's box):")
    print("  kernel status with the check on:  " + ", ".join(f"{s.name} {np.sum(status == s)}" for s in KVStatus))
    print(f"  compared with the reference (check off, beam stays in the aperture): {compared.sum()}")
    e_all, e_ok = err[compared], err[compared & ~flag]
    print(f"  error, all compared:     median {np.median(e_all):.2e}  max {e_all.max():.2e}")
    print(f"  error, not flagged:      median {np.median(e_ok):.2e}  max {e_ok.max():.2e}")
    ok = np.median(e_all) <= 1e-6 and e_all.max() <= 1e-3
    print(f"  targets median <= 1e-6, max <= 1e-3 (all compared): {'PASS' if ok else 'FAIL'}")

    n_flag = int(np.sum(flag & compared))
    order = np.argsort(-np.where(compared, err, -np.inf))
    top = order[: max(n_flag, 10)]
    print(
        f"\n  UNDER_RESOLVED (waist_resolution c = {DEFAULT_WAIST_RESOLUTION}: X^2 <= c eps h, "
        f"X <= {np.sqrt(DEFAULT_WAIST_RESOLUTION * lat.eps_x * lat.dz) * 1e3:.3f} mm, "
        f"Y <= {np.sqrt(DEFAULT_WAIST_RESOLUTION * lat.eps_y * lat.dz) * 1e3:.3f} mm): {n_flag} of the compared "
        f"envs; {int(np.sum(flag[order[:n_flag]]))} of them are among the {n_flag} largest errors"
    )
    rho = spearmanr(waist[compared], err[compared]).statistic
    print(f"  Spearman rank correlation of error with waist length min(X^2/(eps h)): {rho:.3f}")
    print("  worst envs:   error     waist [steps]   status")
    for i in top:
        print(f"    {i:4d}     {err[i]:.2e}   {waist[i]:8.2f}       {KVStatus(status[i]).name}")


if __name__ == "__main__":
    main()
