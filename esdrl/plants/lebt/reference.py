"""Converged reference solution of the KV equations (eq. kvx, kvy) for checking the RK4 kernel.

Adaptive DOP853 (scipy ``solve_ivp``) at tight tolerances, integrated piecewise between element edges: the
integrator restarts at every edge, so it never steps across a jump of kappa. Far slower than the kernel; for tests
and scripts/kv_accuracy.py only.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from esdrl.plants.lebt.lattice import Lattice, quad_focusing


def reference_envelopes(
    z, q_start, q_end, kx, ky, eps_x, eps_y, K, init, *, method="DOP853", rtol=1e-10, atol=1e-16
) -> np.ndarray:
    """One env: (4, N) array of X, Y, X', Y' at the grid points ``z``; elements as in ``integrate_envelopes``
    but 1-D (M,). NaN from the point where the solution stops being finite and positive. ``method``, ``rtol``,
    ``atol`` go to ``solve_ivp`` (the defaults give a converged solution, ~1e-10 relative)."""
    q_start, q_end, kx, ky = (np.asarray(a, dtype=np.float64) for a in (q_start, q_end, kx, ky))
    z = np.asarray(z, dtype=np.float64)
    ex2, ey2 = eps_x**2, eps_y**2
    cuts = np.unique(np.concatenate(([z[0], z[-1]], q_start, q_end)))
    cuts = cuts[(cuts >= z[0]) & (cuts <= z[-1])]
    out = np.full((4, z.size), np.nan)
    state = np.asarray(init, dtype=np.float64)
    out[:, 0] = state

    for a, b in zip(cuts[:-1], cuts[1:]):
        mid = 0.5 * (a + b)
        inside = (q_start <= mid) & (mid < q_end)
        fx, fy = kx[inside].sum(), ky[inside].sum()

        def rhs(_, s, fx=fx, fy=fy):
            x, y, p, q = s
            sc = K / (x + y)
            return [p, q, -fx * x + ex2 / x**3 + sc, -fy * y + ey2 / y**3 + sc]

        sel = np.flatnonzero((z > a) & (z <= b))
        t_eval = z[sel] if sel.size and z[sel[-1]] == b else np.append(z[sel], b)  # always end on the edge
        sol = solve_ivp(rhs, (a, b), state, method=method, rtol=rtol, atol=atol, t_eval=t_eval)
        if not sol.success:
            break
        out[:, sel] = sol.y[:, : sel.size]
        state = sol.y[:, -1]
        if not (np.all(np.isfinite(state)) and state[0] > 0 and state[1] > 0):
            break
    bad = ~np.all(np.isfinite(out), axis=0) | (out[0] <= 0) | (out[1] <= 0)
    if bad.any():
        out[:, np.argmax(bad) :] = np.nan
    return out


def reference_solve(lattice: Lattice, gradients, init=None, quad_shift=None, **tol) -> np.ndarray:
    """(4, N) reference X, Y, X', Y' on the lattice grid for one setting (arguments as ``solve_kv``)."""
    q_start, q_end, kx, ky = quad_focusing(lattice, gradients, quad_shift)
    if q_start.shape[0] != 1:
        raise ValueError(f"gradients: reference_solve takes one setting, got batch {q_start.shape[0]}")
    init = lattice.init_nominal if init is None else np.asarray(init, dtype=np.float64)
    return reference_envelopes(
        lattice.z, q_start[0], q_end[0], kx[0], ky[0], lattice.eps_x, lattice.eps_y, lattice.K, init, **tol
    )


def envelope_error(traj, ref) -> tuple[float, float]:
    """Max over z of |X - X_ref| / X_ref and of |Y - Y_ref| / Y_ref for one env (``traj``, ``ref``: (4, N))."""
    traj = np.asarray(traj, dtype=np.float64)
    return tuple(float(np.max(np.abs(traj[i] - ref[i]) / ref[i])) for i in (0, 1))
