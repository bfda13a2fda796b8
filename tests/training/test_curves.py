"""Training curves shipped beside an actor: binned from the trainer's history, the held-out rows kept whole, written
to CSV and read back, found by label in a folder."""

from pathlib import Path

import pytest
import torch

from esdrl.training import checkpoint
from esdrl.training.curves import MAX_POINTS, binned, curve_file, curve_rows, read_curve, ship_curve, shipped_curves
from esdrl.training.trainer import CHECKPOINT_NAME


def history(n: int) -> list[dict]:
    rows = [{"frames": 10 * (i + 1), "reward": float(i), "dropped": 0} for i in range(n)]
    for row in rows[2:]:  # no losses before the first update
        row["loss_value"], row["loss_actor"] = 1.0 / row["frames"], -row["reward"]
    return rows


def test_a_short_history_keeps_every_batch():
    assert binned(history(5), "reward") == [(10, 0.0), (20, 1.0), (30, 2.0), (40, 3.0), (50, 4.0)]
    assert binned(history(5), "loss_actor") == [(30, -2.0), (40, -3.0), (50, -4.0)]
    assert binned([], "reward") == []


def test_a_long_history_is_averaged_into_consecutive_bins_at_their_last_frame():
    points = binned(history(10), "reward", max_points=4)  # bins of 3: [0,1,2] [3,4,5] [6,7,8] [9]
    assert points == [(30, 1.0), (60, 4.0), (90, 7.0), (100, 9.0)]
    assert len(binned(history(10 * MAX_POINTS + 7), "reward")) <= MAX_POINTS


def test_rows_hold_the_binned_history_and_every_held_out_score():
    state = {
        "history": history(3),
        "hooks": {"heldout_evaluation": {"rows": [{"frames": 20, "wall_time_s": 1.5, "success_rate": 0.25}]}},
    }
    rows = curve_rows(state)
    assert {"source": "heldout", "frames": 20, "metric": "success_rate", "value": 0.25} in rows
    assert not any(r["metric"] == "wall_time_s" for r in rows)
    assert [r["frames"] for r in rows if r["metric"] == "reward"] == [10, 20, 30]
    assert curve_rows({"history": []}) == []


def test_a_shipped_curve_reads_back_and_is_found_by_label(tmp_path):
    run = tmp_path / "run"
    checkpoint.save_atomic(
        {"history": history(4), "hooks": {}, "agent": {"w": torch.ones(1)}}, run / "checkpoints" / CHECKPOINT_NAME
    )
    out = tmp_path / "ship"
    out.mkdir()
    assert ship_curve(run, out, "seed3") == curve_file(out, "seed3") == out / "curve_seed3.csv"
    ship_curve(run, out)
    series = read_curve(out / "curve.csv")
    assert series["train", "reward"] == [(10, 0.0), (20, 1.0), (30, 2.0), (40, 3.0)]
    assert series["train", "loss_value"] == [(30, pytest.approx(1 / 30)), (40, pytest.approx(1 / 40))]
    assert set(shipped_curves(out)) == {"", "seed3"}
    assert shipped_curves(tmp_path / "empty_or_missing") == {}


def test_a_run_without_a_checkpoint_ships_no_curve(tmp_path):
    from esdrl.training.checkpoint import CheckpointError

    with pytest.raises(CheckpointError):
        ship_curve(Path(tmp_path / "never_trained"), tmp_path)
