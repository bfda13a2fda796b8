"""Figures of the paper's studies (PNG, matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from esdrl import keys  # noqa: E402
from esdrl.plants.scalar import B_KEY  # noqa: E402

LABELS = {"drl": "DRL", "es": "ES", "es_warm": "ES (warm-started)", "esdrl": "ES-DRL"}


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
            line, = top.plot(t[::stride], v.mean(0)[::stride], label=LABELS.get(name, name), lw=1.2)
            top.fill_between(t[::stride], v.min(0).values[::stride], v.max(0).values[::stride], color=line.get_color(), alpha=0.15)
        b = next(iter(traces.values()))[B_KEY][0, j]
        bottom.plot(t[::stride], b[::stride], color="k", lw=1)
        top.set_title(f"{'Low' if j == 0 else 'High'} f = {f:g} Hz")
        top.set_ylabel("V(x) = exp(−x²)")
        top.set_ylim(-0.02, 1.05)
        bottom.set_ylabel("b(t)")
        bottom.set_xlabel("t [s]")
        top.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
