"""Figure like the paper's "Solutions of the KV equations": envelopes X(z), Y(z) above the signed G(z) profile."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from esdrl.plants.lebt.kernel import KVStatus, solve_kv
from esdrl.plants.lebt.lattice import Lattice, gradient_profile, quad_focusing


def plot_kv_solution(
    lattice: Lattice, gradients, init, path, quad_shift=None, *, aperture_lines: bool = True, mirror_y: bool = True
) -> Path:
    """Solve one setting (eq. kvx, kvy) and save a PNG: X and Y in mm on top (Y drawn as -Y below the axis when
    ``mirror_y``; +-r_max and +-0.7 r_max lines when ``aperture_lines``), G(z) in T/m (eq. G-map) beneath, shared
    z axis. ``init`` None means the nominal initial condition. A failed solve is drawn up to its failure point and
    named in the title. Returns the path."""
    res = solve_kv(lattice, gradients, init, quad_shift)
    z = lattice.z
    # the profile at the grid and either side of every edge, so the quads are drawn as rectangles
    q_start, q_end, _, _ = quad_focusing(lattice, gradients, quad_shift)
    edges = np.concatenate((q_start[0], q_end[0]))
    zg = np.unique(np.concatenate((z, edges - 1e-9, edges + 1e-9)))
    g = gradient_profile(lattice, gradients, zg, quad_shift)

    fig = Figure(figsize=(10, 5.5))  # no pyplot: no global backend or figure state (renders with Agg)
    ax_env, ax_g = fig.subplots(2, 1, sharex=True, gridspec_kw=dict(height_ratios=[2, 1]))
    ax_env.plot(z, 1e3 * res.traj[0, 0], label="X", color="tab:blue")
    sign = -1.0 if mirror_y else 1.0
    ax_env.plot(z, sign * 1e3 * res.traj[0, 1], label="-Y" if mirror_y else "Y", color="tab:red")
    ax_env.axhline(0.0, color="grey", lw=0.5)
    if aperture_lines:
        r = 1e3 * lattice.r_max
        for level, style in ((r, "-"), (0.7 * r, "--")):
            ax_env.axhline(level, color="grey", ls=style, lw=0.8)
            ax_env.axhline(-level, color="grey", ls=style, lw=0.8)
        ax_env.plot([], [], color="grey", lw=0.8, label=r"$\pm r_{max}$, $\pm 0.7 r_{max}$")
    ax_env.set_ylabel("envelope [mm]")
    ax_env.legend(loc="upper left", ncol=3, fontsize=8)
    status = KVStatus(int(res.status[0]))
    title = "KV envelope solution"
    if status != KVStatus.OK:
        title += f" ({status.name} at z = {res.fail_z[0]:.3f} m)"
    ax_env.set_title(title)
    ax_g.plot(zg, g, color="k", lw=1.0)
    ax_g.axhline(0.0, color="grey", lw=0.5)
    ax_g.set_ylabel("G [T/m]")
    ax_g.set_xlabel("z [m]")
    ax_g.set_xlim(z[0], z[-1])
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path
