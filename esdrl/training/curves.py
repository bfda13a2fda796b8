"""The training curve of a run, read from its checkpoint, written beside the actor it ships: the trainer's
per-batch history (mean reward of each collected batch, the critic's and the actor's losses, against env steps) and,
where a held-out evaluation ran, its scores. The report draws the shipped actors' curves from these files
(:func:`esdrl.harness.figures.plot_training_curves`), so a reader sees how each shipped actor was trained.

A file is long-format CSV, ``source,frames,metric,value`` (``source``: ``train`` or ``heldout``); the per-batch
history is averaged into at most :data:`MAX_POINTS` bins of consecutive batches, so a million-step run ships a
curve of tens of kilobytes.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from esdrl.training import checkpoint
from esdrl.training.trainer import CHECKPOINT_NAME

CURVE_PREFIX = "curve"
MAX_POINTS = 400
TRAIN_METRICS = ("reward", "loss_value", "loss_actor")


def curve_file(out_dir: Path, label: str = "") -> Path:
    """``curve.csv`` (or ``curve_<label>.csv``, one per actor of a folder that ships several) in ``out_dir``."""
    return Path(out_dir) / (f"{CURVE_PREFIX}_{label}.csv" if label else f"{CURVE_PREFIX}.csv")


def binned(history: list[dict], metric: str, max_points: int = MAX_POINTS) -> list[tuple[int, float]]:
    """``(frames, mean of metric)`` over consecutive batches, at most ``max_points`` of them; a bin's frames are its
    last batch's (the steps collected when its last value was logged). Batches without ``metric`` (the losses
    before the first update) are skipped."""
    rows = [(int(r["frames"]), float(r[metric])) for r in history if metric in r]
    if not rows:
        return []
    size = -(-len(rows) // max_points)
    return [
        (rows[min(i + size, len(rows)) - 1][0], sum(v for _, v in rows[i : i + size]) / len(rows[i : i + size]))
        for i in range(0, len(rows), size)
    ]


def curve_rows(state: dict) -> list[dict]:
    """The curve of a trainer checkpoint ``state`` (its ``history`` and, if any, the held-out evaluation's rows)."""
    rows = [
        {"source": "train", "frames": frames, "metric": metric, "value": value}
        for metric in TRAIN_METRICS
        for frames, value in binned(state.get("history", []), metric)
    ]
    for row in state.get("hooks", {}).get("heldout_evaluation", {}).get("rows", []):
        rows += [
            {"source": "heldout", "frames": int(row["frames"]), "metric": k, "value": float(v)}
            for k, v in row.items()
            if k not in ("frames", "wall_time_s")
        ]
    return rows


def ship_curve(train_dir: Path, out_dir: Path, label: str = "") -> Path:
    """Write the curve of the training run in ``train_dir`` (from its last checkpoint) into ``out_dir``
    (:func:`curve_file`), atomically; the manifest written after it records its hash."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=["source", "frames", "metric", "value"], lineterminator="\n")
    writer.writeheader()
    writer.writerows(curve_rows(checkpoint.load(Path(train_dir) / "checkpoints" / CHECKPOINT_NAME)))
    return checkpoint.write_text_atomic(curve_file(out_dir, label), text.getvalue())


def read_curve(path: Path) -> dict[tuple[str, str], list[tuple[int, float]]]:
    """``{(source, metric): [(frames, value), ...]}`` of a curve file, in file order."""
    series: dict[tuple[str, str], list[tuple[int, float]]] = {}
    with open(path, newline="") as handle:
        for row in csv.DictReader(handle):
            series.setdefault((row["source"], row["metric"]), []).append((int(row["frames"]), float(row["value"])))
    return series


def shipped_curves(folder: Path) -> dict[str, dict]:
    """Every curve file in a shipped actor's ``folder``: ``{label: read_curve(...)}`` (label ``""`` for
    ``curve.csv``); empty for a folder shipped before curves were kept."""
    out = {}
    for path in sorted(Path(folder).glob(f"{CURVE_PREFIX}*.csv")):
        label = path.stem[len(CURVE_PREFIX) + 1 :] if path.stem != CURVE_PREFIX else ""
        out[label] = read_curve(path)
    return out
