"""Figures of the FetchPush moving-goal study (paper Fig. "Time-varying goal trajectory and block position"):
d2(t) per controller over episodes, and one representative episode per controller in the table plane."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from esdrl.harness.figures import mean_ci_band, save
from esdrl.plants.fetch.env import BLOCK_KEY, CONTACT_KEY, D2_KEY, GOAL_KEY, GRIP_KEY, table_top_bounds  # noqa: E402
from esdrl.plants.fetch.reward import SUCCESS_DISTANCE  # noqa: E402

LABELS = {
    "rl": "RL (DDPG)",
    "es": "ES",
    "esdrl": "ES-DRL (contact switch)",
    "esdrl_latch": "ES-DRL, latched at first contact",
    "esdrl_residual": "ES-DRL, residual",
    "esdrl_residual_dither": "ES-DRL, residual, dither only",
    "esdrl_progress": "ES-DRL, progress supervisor",
    "esdrl_fallback": "ES-DRL, fallback residual",
    "zero_action": "zero action (floor)",
    "pusher": "hand-made pusher",
}
REFERENCE_STYLE = {"zero_action": dict(color="grey", lw=0.8), "pusher": dict(color="k", lw=0.8, ls=":")}
CONTROLLER_COLORS = [f"tab:{c}" for c in ("blue", "orange", "green", "red", "purple", "brown", "pink", "olive", "cyan")]
"""One colour per controller of a map panel, none of them the references' grey or black."""


def _grid(n: int, width: float, height: float):
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows + 0.5), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, axes.flat


def plot_distance(traces: dict, path: Path, caption: str = "") -> Path:
    """One panel per controller: the block-to-goal distance d2(t), mean over episodes with its 95 % t-interval
    band, the 5 cm success line, and the zero-action floor and the hand-made pusher (if run) for reference."""
    path.parent.mkdir(parents=True, exist_ok=True)
    names = [n for n in traces if n not in REFERENCE_STYLE]
    fig, axes = _grid(len(names), 4.6, 3.0)
    for ax, name in zip(axes, names):
        for ref, style in REFERENCE_STYLE.items():
            if ref in traces:
                ax.plot(_steps(traces[ref]), traces[ref][D2_KEY][..., 0].double().mean(0), label=LABELS[ref], **style)
        mean, half = mean_ci_band(traces[name][D2_KEY][..., 0])
        (line,) = ax.plot(_steps(traces[name]), mean, lw=1.3, label=f"{LABELS.get(name, name)} (mean)")
        ax.fill_between(_steps(traces[name]), mean - half, mean + half, color=line.get_color(), alpha=0.25, lw=0)
        ax.axhline(SUCCESS_DISTANCE, color="k", lw=0.6, ls="--")
        ax.set_title(LABELS.get(name, name), fontsize=10)
        ax.set_xlabel("step")
        ax.set_ylabel("d2 [m]")
        ax.set_ylim(0, max(0.3, float(mean.max()) * 1.1))
        ax.legend(loc="upper right", fontsize=7)
    return save(fig, path, caption)


def _steps(trace: dict) -> torch.Tensor:
    return torch.arange(trace[D2_KEY].shape[1]) + 1


def plot_representative(
    traces: dict, per_episode: dict, path: Path, caption: str = "", metric: str = "fraction_d2_below_last_half"
) -> Path:
    """One table-plane (x-y) panel per controller: its median episode by ``metric`` — the block's path (start ○,
    end ●), the end effector's (faint, × where it touches the block) and the goal's circle drawn on top."""
    path.parent.mkdir(parents=True, exist_ok=True)
    x_min, x_max, y_min, y_max = table_top_bounds()
    fig, axes = _grid(len(traces), 4.2, 3.9)
    for ax, (name, trace) in zip(axes, traces.items()):
        values = per_episode[name][metric]
        i = int(values.argsort()[(len(values) - 1) // 2])  # the median episode (the lower one of an even count)
        block, grip, goal = trace[BLOCK_KEY][i], trace[GRIP_KEY][i], trace[GOAL_KEY][i]
        ax.plot(grip[:, 0], grip[:, 1], lw=0.6, alpha=0.45, color="tab:blue", label="end effector")
        contact = trace[CONTACT_KEY][i, :, 0] > 0.5
        ax.plot(grip[1:][contact, 0], grip[1:][contact, 1], "x", ms=3, color="tab:red", label="contact")
        ax.plot(block[:, 0], block[:, 1], lw=1.5, color="tab:orange", label="block")
        ax.plot(block[0, 0], block[0, 1], "o", mfc="none", color="tab:orange")
        ax.plot(block[-1, 0], block[-1, 1], "o", color="tab:orange")
        ax.plot(goal[:, 0], goal[:, 1], "k--", lw=1.1, label="goal", zorder=5)
        ax.set_title(
            f"{LABELS.get(name, name)}\nepisode {i}: {metric.replace('_', ' ')} {float(values[i]):.2f}", fontsize=9
        )
        ax.set_xlim(x_min, x_max)
        ax.set_ylim(y_min, y_max)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower left", fontsize=6)
    return save(fig, path, caption)


def plot_goal_map(result: dict, path: Path, caption: str = "") -> Path:
    """The robustness map: per radius, each controller's share (mean with its 95 % interval as error bars) against
    the goal's speed 2πR/T [m/step]."""
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = result["settings"]
    radii = sorted({r["radius_m"] for r in rows})
    score = result["score"]
    fig, axes = _grid(len(radii), 5.0, 3.6)
    for ax, radius in zip(axes, radii):
        points = sorted((r for r in rows if r["radius_m"] == radius), key=lambda r: r["speed_m_per_step"])
        names = list(points[0]["metrics"])
        for j, name in enumerate(names):
            speed = [p["speed_m_per_step"] * 1e3 * (1 + 0.012 * (j - len(names) / 2)) for p in points]  # dodge
            stats = [p["metrics"][name][score] for p in points]
            mean = [s["mean"] for s in stats]
            err = [s["ci95"] or 0.0 for s in stats]
            style = REFERENCE_STYLE.get(name, {"color": CONTROLLER_COLORS[j % len(CONTROLLER_COLORS)]})
            ax.errorbar(
                speed,
                mean,
                yerr=err,
                marker="o",
                ms=3,
                capsize=2,
                label=LABELS.get(name, name),
                color=style["color"],
                ls=style.get("ls", "-"),
                lw=style.get("lw", 1.2),
            )
        ax.set_xscale("log")
        ax.set_title(f"goal circle r = {radius:g} m", fontsize=10)
        ax.set_xlabel("goal speed 2πR/T [mm/step]")
        ax.set_ylabel("share of the last half d2 < 5 cm")
        ax.set_ylim(0, 1)
        ax.legend(fontsize=6, loc="upper right")
    return save(fig, path, caption)
