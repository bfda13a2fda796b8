"""Figures of the paper's studies (PNG, matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np
import torch  # noqa: E402
from matplotlib.figure import Figure

from esdrl import keys  # noqa: E402
from esdrl.plants.lebt.kernel import KVStatus, solve_kv
from esdrl.plants.lebt.lattice import Lattice, gradient_profile, quad_focusing
from esdrl.plants.scalar import B_KEY  # noqa: E402

LABELS = {
    "drl": "DRL",
    "es": "ES",
    "es_warm": "ES (warm-started)",
    "esdrl": "ES-DRL",
    "esdrl_reward": "ES-DRL (predicted-reward option)",
    "esdrl_reactive": "ES-DRL (reactive option)",
    "hold": "no control (Q(0) held)",
}


def mean_with_band(ax, t: torch.Tensor, values: torch.Tensor, label: str) -> None:
    """The mean over rows (seeds) of ``values`` (rows, T) as a line, min..max as a shaded band."""
    (line,) = ax.plot(t, values.mean(0), label=label, lw=1.2)
    ax.fill_between(t, values.min(0).values, values.max(0).values, color=line.get_color(), alpha=0.15)


def mean_ci_band(values: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The mean over rows (seeds, beams, episodes) of ``values`` (rows, T) and its 95 % t-interval half-width at
    each step (zero for a single row)."""
    from esdrl.stats import t_975

    values = values.double()
    n, mean = values.shape[0], values.mean(0)
    half = t_975(n - 1) * values.std(0) / n**0.5 if n > 1 else torch.zeros_like(mean)
    return mean, half


def save(fig, path: Path, caption: str = "") -> Path:
    """``fig`` as a PNG at ``path``, with ``caption`` (n, what a band is) under it."""
    if caption:
        fig.text(0.01, 0.005, caption, fontsize=8, va="bottom", wrap=True)
    fig.tight_layout(rect=(0, 0.045 if caption else 0, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_es_share(beta: dict[str, torch.Tensor], path: Path, caption: str = "", dt: float | None = None) -> Path:
    """The supervisor's switch over time (paper eq. ESRL's β): per hybrid, the fraction of runs in ES mode (β = 0)
    at each step, from ``beta``: name → β of shape (runs, steps); the time axis in seconds with ``dt``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7.0, 3.0))
    for name, values in beta.items():
        share = (values.double() < 0.5).double().mean(0)
        steps = torch.arange(1, share.numel() + 1, dtype=torch.float64)
        ax.plot(steps * dt if dt else steps, share, lw=1.0, label=name)
    ax.set_xlabel("t [s]" if dt else "step")
    ax.set_ylabel("share of runs in ES mode (β = 0)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=7, loc="best")
    return save(fig, path, caption)


def plot_scalar_tv(traces: dict, dt: float, f_values: list[float], path: Path) -> Path:
    """Fig. 1: V(t) per controller (mean over seeds, band = min..max) above b(t), one column per f."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(
        2,
        len(f_values),
        figsize=(5.5 * len(f_values), 5),
        sharex=True,
        gridspec_kw={"height_ratios": [3, 1]},
        squeeze=False,
    )
    for j, f in enumerate(f_values):
        top, bottom = axes[0, j], axes[1, j]
        for name, trace in traces.items():
            v = trace[keys.OBJECTIVE][:, j]  # (seeds, T)
            t = torch.arange(v.shape[-1]) * dt + dt
            stride = max(1, v.shape[-1] // 4000)
            mean_with_band(top, t[::stride], v[:, ::stride], LABELS.get(name, name))
        b = next(iter(traces.values()))[B_KEY][0, j]
        bottom.plot(t[::stride], b[::stride], color="k", lw=1)
        top.set_title(f"{'Low' if j == 0 else 'High'} f = {f:g} Hz")
        top.set_ylabel("V(x) = exp(−x²)")
        top.set_ylim(-0.02, 1.05)
        bottom.set_ylabel("b(t)")
        bottom.set_xlabel("t [s]")
        top.legend(loc="lower left", fontsize=8)
    return save(fig, path)


def plot_lebt_robustness(traces: dict, path: Path, caption: str = "", good: float = 0.6) -> Path:
    """The paper's Fig. combined, one panel per controller: the perturbations (Q1, Q10 and ΔL_9-10 over the steps)
    on top, then per controller its reward over beams (mean, band = 95 % t-interval of the mean, dotted = the
    worst beam at each step), the no-control baseline (``"hold"``) in grey beside it and the level ``good``; where
    a controller switches between RL and ES during the run (a hybrid), the fraction of beams in ES mode is
    shaded. ``caption`` goes under the figure (n and what the band is)."""
    from esdrl.plants.lebt.env import SETTING_KEY, SHIFT_KEY

    path.parent.mkdir(parents=True, exist_ok=True)
    names = [n for n in traces if n != "hold"]
    cols = 2 if len(names) > 1 else 1
    rows = (len(names) + cols - 1) // cols
    fig = plt.figure(figsize=(6 * cols, 2.0 + 2.4 * rows + 0.5))
    grid = fig.add_gridspec(rows + 1, cols, height_ratios=[1.0] + [1.2] * rows)
    top = fig.add_subplot(grid[0, :])
    first = next(iter(traces.values()))
    steps = torch.arange(first[keys.OBJECTIVE].shape[1]) + 1
    setting = first[SETTING_KEY][0]
    top.plot(steps, setting[:, 0], label="Q1 [T/m]")
    top.plot(steps, setting[:, 9], label="Q10 [T/m]")
    twin = top.twinx()
    twin.plot(steps, first[SHIFT_KEY][0][:, 9] * 1e3, color="k", ls="--", label="ΔL 9–10 [mm]")
    twin.set_ylabel("ΔL 9–10 [mm]")
    top.set_ylabel("gradient [T/m]")
    top.set_title("perturbations: Q1, Q10 driven, Q10 moved")
    top.legend(loc="upper left", fontsize=8)
    twin.legend(loc="upper right", fontsize=8)
    hold = traces.get("hold")
    for i, name in enumerate(names):
        ax = fig.add_subplot(grid[1 + i // cols, i % cols], sharex=top)
        r = traces[name][keys.OBJECTIVE][..., 0].double()
        mean, half = mean_ci_band(r)
        if hold is not None:
            ax.plot(steps, hold[keys.OBJECTIVE][..., 0].double().mean(0), color="grey", lw=0.8, label="no control")
        (line,) = ax.plot(steps, mean, lw=1.3, label=f"{LABELS.get(name, name)} (mean)")
        ax.fill_between(steps, mean - half, mean + half, color=line.get_color(), alpha=0.25, lw=0)
        ax.plot(steps, r.min(0).values, color=line.get_color(), lw=0.6, ls=":", label="worst beam")
        ax.axhline(good, color="k", lw=0.6, ls="--")
        es = traces[name][keys.BETA][..., 0] < 0.5
        share = es.double().mean(0)
        if bool(share.gt(0).any()) and not bool(share.eq(share[0]).all()):
            ax.fill_between(
                steps,
                0,
                share,
                step="mid",
                color="grey",
                alpha=0.25,
                lw=0,
                transform=ax.get_xaxis_transform(),
                label="ES mode (share of beams)",
            )
        ax.set_title(LABELS.get(name, name), fontsize=10)
        ax.set_ylim(-1.05, 1.0)
        ax.set_ylabel("R = 1/(1+P)")
        if i // cols == rows - 1:
            ax.set_xlabel("step")
        ax.legend(loc="lower left", fontsize=7)
    return save(fig, path, caption)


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


HELD_OUT_SCORES = ("success_rate", "reward")
"""The held-out metric drawn for a curve, the first of these it has (FetchPush's monitor scores success)."""


def plot_training_curves(curves: dict[str, dict], path: Path, caption: str = "") -> Path:
    """How each shipped actor was trained: per study (``curves``: study → :func:`esdrl.training.curves.shipped_curves`
    of its actor folder) one column, the mean reward of each collected batch (one line per actor of the folder) with
    the held-out score dashed on the right axis where one was measured (top), and the critic's loss (bottom, log
    scale), against env steps."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, len(curves), figsize=(3.6 * len(curves), 5.0), squeeze=False, sharex="col")
    for column, (study, actors) in enumerate(curves.items()):
        reward_ax, loss_ax = axes[0, column], axes[1, column]
        held_ax = None
        for label, series in actors.items():
            name = label or "actor"
            for ax, metric in ((reward_ax, "reward"), (loss_ax, "loss_value")):
                points = series.get(("train", metric), [])
                if points:
                    ax.plot([f / 1000 for f, _ in points], [v for _, v in points], lw=1.0, label=name)
            score = next((m for m in HELD_OUT_SCORES if ("heldout", m) in series), None)
            if score is not None:
                held_ax = held_ax or reward_ax.twinx()
                points = series[("heldout", score)]
                held_ax.plot([f / 1000 for f, _ in points], [v for _, v in points], "k--", marker=".", lw=1.0)
                held_ax.set_ylabel(f"held-out {score} (dashed)")
        reward_ax.set_title(study, fontsize=9)
        reward_ax.set_ylabel("batch mean reward")
        loss_ax.set_ylabel("critic loss")
        loss_ax.set_yscale("log")
        loss_ax.set_xlabel("env steps (thousands)")
        for ax in (reward_ax, loss_ax):
            ax.grid(alpha=0.3)
        if len(actors) > 1:
            reward_ax.legend(fontsize=6, loc="best")
    return save(fig, path, caption)
