"""Figures of the paper's studies (PNG, matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from esdrl import keys  # noqa: E402
from esdrl.plants.scalar import B_KEY  # noqa: E402

LABELS = {"drl": "DRL", "es": "ES", "es_warm": "ES (warm-started)", "esdrl": "ES-DRL", "esdrl_reward": "ES-DRL (reward supervisor)", "hold": "no control (Q(0) held)"}


def mean_with_band(ax, t: torch.Tensor, values: torch.Tensor, label: str) -> None:
    """The mean over rows (seeds) of ``values`` (rows, T) as a line, min..max as a shaded band."""
    line, = ax.plot(t, values.mean(0), label=label, lw=1.2)
    ax.fill_between(t, values.min(0).values, values.max(0).values, color=line.get_color(), alpha=0.15)


def save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_scalar_tv(traces: dict, dt: float, f_values: list[float], path: Path) -> Path:
    """Fig. 1: V(t) per controller (mean over seeds, band = min..max) above b(t), one column per f."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, len(f_values), figsize=(5.5 * len(f_values), 5), sharex=True,
                             gridspec_kw={"height_ratios": [3, 1]}, squeeze=False)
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


def plot_lebt_robustness(traces: dict, path: Path, es_mode: torch.Tensor | None = None, es_label: str | None = None) -> Path:
    """Perturbations (Q1, Q10 and ΔL_9-10 over the steps) above reward(t) per controller (mean, band min..max);
    ``es_mode`` (envs × steps, bool): the fraction of envs in ES mode, shaded from the bottom of the reward axes."""
    from esdrl.plants.lebt.env import SETTING_KEY, SHIFT_KEY

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [1, 1.4]})
    first = next(iter(traces.values()))
    steps = torch.arange(first[keys.OBJECTIVE].shape[1]) + 1
    setting = first[SETTING_KEY][0]
    top.plot(steps, setting[:, 0], label="Q1 [T/m]")
    top.plot(steps, setting[:, 9], label="Q10 [T/m]")
    twin = top.twinx()
    twin.plot(steps, first[SHIFT_KEY][0][:, 9] * 1e3, color="k", ls="--", label="ΔL 9–10 [mm]")
    twin.set_ylabel("ΔL 9–10 [mm]")
    top.set_ylabel("gradient [T/m]")
    top.legend(loc="upper left", fontsize=8)
    twin.legend(loc="upper right", fontsize=8)
    for name, trace in traces.items():
        mean_with_band(bottom, steps, trace[keys.OBJECTIVE][..., 0], LABELS.get(name, name))
    if es_mode is not None:
        bottom.fill_between(steps, 0, es_mode.double().mean(0), step="mid", color="grey", alpha=0.25, lw=0,
                            transform=bottom.get_xaxis_transform(), label=f"{LABELS.get(es_label, es_label)}: ES mode (fraction of runs)")
    bottom.set_ylabel("reward R = 1/(1+P)")
    bottom.set_xlabel("step")
    bottom.legend(loc="lower left", fontsize=8)
    return save(fig, path)
