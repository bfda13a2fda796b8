"""Held-out evaluation during training: every ``every`` frames the deterministic policy is scored on fixed
episodes that training never sees; the curve (score against frames and wall-clock time) is written as CSV and PNG,
and the policy with the best score so far is kept (``best.pt``, the agent's state) — the checkpoint a run ships.

A :class:`~esdrl.training.trainer.TrainerHook`: its state (the rows so far, the best score) is in every
checkpoint, so a resumed run keeps its curve and its best.
"""

from __future__ import annotations

import csv
import io
import logging
import math
from collections.abc import Callable
from pathlib import Path

from esdrl.errors import ConfigError
from esdrl.training import checkpoint

log = logging.getLogger(__name__)

BEST_NAME = "best.pt"


class HeldOutEvaluation:
    """Calls ``evaluate(agent) -> dict`` every ``every`` frames; ``score`` names the metric to maximise.

    Writes ``<out_dir>/heldout.csv`` and ``<out_dir>/heldout.png`` after each evaluation and
    ``<out_dir>/checkpoints/best.pt`` (``{"agent": agent.state_dict(), "frames", "score", "metrics"}``) whenever
    the score improves (ties keep the earlier policy)."""

    name = "heldout_evaluation"

    def __init__(self, evaluate: Callable, every: int, out_dir: str | Path, score: str = "success_rate"):
        if int(every) < 1:
            raise ConfigError(owner="HeldOutEvaluation", field="every", value=every, allowed="an integer ≥ 1 (frames)")
        self.evaluate, self.every, self.score = evaluate, int(every), score
        self.out_dir = Path(out_dir)
        self.rows: list[dict] = []
        self.best = -math.inf

    @property
    def best_path(self) -> Path:
        return self.out_dir / "checkpoints" / BEST_NAME

    def on_batch(self, trainer, data) -> None:
        done_before = (trainer.frames - data.numel()) // self.every
        if trainer.frames // self.every == done_before:
            return
        metrics = self.evaluate(trainer.agent)
        row = {"frames": int(trainer.frames), "wall_time_s": round(float(trainer.wall_time), 3), **metrics}
        self.rows.append(row)
        if float(metrics[self.score]) > self.best:
            self.best = float(metrics[self.score])
            checkpoint.save_atomic(
                {
                    "agent": trainer.agent.state_dict(),
                    "frames": int(trainer.frames),
                    "score": self.best,
                    "metrics": dict(metrics),
                },
                self.best_path,
            )
        log.info(
            "held-out evaluation at %d frames: %s = %.3f (best %.3f)",
            trainer.frames,
            self.score,
            float(metrics[self.score]),
            self.best,
        )
        if trainer.logger is not None:
            for key, value in metrics.items():
                trainer.logger.log_scalar(f"heldout_{key}", float(value), step=trainer.frames)
        self.write()

    def write(self) -> None:
        """The curve so far as ``heldout.csv`` and ``heldout.png`` (score against frames and wall-clock minutes)."""
        if not self.rows:
            return
        self.out_dir.mkdir(parents=True, exist_ok=True)
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=list(self.rows[0]))
        writer.writeheader()
        writer.writerows(self.rows)
        checkpoint.write_text_atomic(self.out_dir / "heldout.csv", text.getvalue())
        plot_curve({"esdrl": self.rows}, self.score, self.out_dir / "heldout.png")

    def state_dict(self) -> dict:
        return {"rows": [dict(r) for r in self.rows], "best": self.best}

    def load_state_dict(self, state: dict) -> None:
        self.rows, self.best = [dict(r) for r in state["rows"]], float(state["best"])


def plot_curve(series: dict[str, list[dict]], score: str, path: Path, ylabel: str | None = None) -> Path:
    """``score`` against frames (left) and wall-clock minutes (right), one line per ``series`` label (rows with
    ``frames``, ``wall_time_s`` and ``score``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (by_frames, by_time) = plt.subplots(1, 2, figsize=(9, 3.2), sharey=True)
    for label, rows in series.items():
        values = [r[score] for r in rows]
        by_frames.plot([r["frames"] for r in rows], values, marker=".", label=label)
        by_time.plot([r["wall_time_s"] / 60 for r in rows], values, marker=".", label=label)
    by_frames.set(xlabel="env steps (thousands)", ylabel=ylabel or f"held-out {score}")
    by_frames.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1000:g}"))
    by_time.set(xlabel="wall-clock time (min)")
    for ax in (by_frames, by_time):
        ax.grid(alpha=0.3)
    by_frames.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
