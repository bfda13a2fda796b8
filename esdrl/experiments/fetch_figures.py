"""Figure of the FetchPush moving-goal study (paper Fig. "Time-varying goal trajectory and block position")."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from esdrl.plants.fetch.env import BLOCK_KEY, GOAL_KEY, GRIP_KEY, table_top_bounds  # noqa: E402

LABELS = {"rl": "RL (DDPG)", "es": "ES", "esdrl": "ES-DRL", "zero_action": "zero action (floor)"}


def plot_goal_tracking(traces: dict, path: Path) -> Path:
    """One table-plane (x-y) panel per controller: the goal's circle, each episode's block path (start ○, end ●)
    and, faint, the end-effector path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    x_min, x_max, y_min, y_max = table_top_bounds()
    fig, axes = plt.subplots(1, len(traces), figsize=(4.2 * len(traces), 4.4), squeeze=False, sharey=True)
    for ax, (name, trace) in zip(axes[0], traces.items()):
        goal, block, grip = trace[GOAL_KEY], trace[BLOCK_KEY], trace[GRIP_KEY]
        ax.plot(goal[0, :, 0], goal[0, :, 1], "k--", lw=1.2, label="goal")
        for i in range(block.shape[0]):
            line, = ax.plot(block[i, :, 0], block[i, :, 1], lw=1.4, label="block" if i == 0 else None)
            ax.plot(grip[i, :, 0], grip[i, :, 1], lw=0.6, alpha=0.3, color=line.get_color(),
                    label="end effector" if i == 0 else None)
            ax.plot(block[i, 0, 0], block[i, 0, 1], "o", mfc="none", color=line.get_color())
            ax.plot(block[i, -1, 0], block[i, -1, 1], "o", color=line.get_color())
        ax.set_title(LABELS.get(name, name))
        ax.set_xlim(x_min, x_max)
        ax.set_ylim(y_min, y_max)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("y [m]")
    axes[0, 0].legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
