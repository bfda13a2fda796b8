import os

import pytest
import torch

from esdrl.training import checkpoint


def test_round_trip_and_atomic_replace(tmp_path):
    path = tmp_path / "ck" / "last.pt"
    checkpoint.save_atomic({"a": torch.arange(3)}, path)
    checkpoint.save_atomic({"a": torch.arange(5)}, path)
    assert torch.equal(checkpoint.load(path)["a"], torch.arange(5))
    assert os.listdir(path.parent) == ["last.pt"]  # no temporary files left behind


def test_a_temporary_file_left_by_a_killed_write_is_cleared_by_the_next_write(tmp_path):
    path = tmp_path / "last.pt"
    (tmp_path / ".last.pt.abc123.tmp").write_bytes(b"")  # kill -9 mid-write leaves one (no finally runs)
    checkpoint.save_atomic({"a": torch.arange(3)}, path)
    assert os.listdir(tmp_path) == ["last.pt"]


def test_failed_write_keeps_previous_checkpoint(tmp_path):
    path = tmp_path / "last.pt"
    checkpoint.save_atomic({"v": 1}, path)

    class Unpicklable:
        def __reduce__(self):
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        checkpoint.save_atomic({"v": Unpicklable()}, path)
    assert checkpoint.load(path) == {"v": 1}
    assert os.listdir(tmp_path) == ["last.pt"]


def test_text_is_replaced_atomically(tmp_path):
    path = tmp_path / "curve.csv"
    path.write_text("20,1.0\n60,2.0\n")
    checkpoint.write_text_atomic(path, "20,1.0\n")
    assert path.read_text() == "20,1.0\n" and os.listdir(tmp_path) == ["curve.csv"]


@pytest.mark.parametrize("damage", ["empty", "truncated", "random bytes"])
def test_a_damaged_checkpoint_is_named_corrupt(tmp_path, damage):
    path = tmp_path / "last.pt"
    checkpoint.save_atomic({"w": torch.randn(100, 100), "rng": torch.get_rng_state()}, path)
    data = path.read_bytes()
    damaged = {"empty": b"", "truncated": data[: len(data) // 2], "random bytes": bytes(range(256)) * 64}[damage]
    path.write_bytes(damaged)
    with pytest.raises(checkpoint.CheckpointError, match=f"checkpoint {path} is corrupt or incomplete"):
        checkpoint.load(path)


def test_a_tampered_checkpoint_runs_no_code(tmp_path):
    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    path = tmp_path / "last.pt"
    torch.save({"agent": Payload()}, path)
    with pytest.raises(checkpoint.CheckpointError, match=r"holds posix\.system.*not loaded"):
        checkpoint.load(path)
    assert not marker.exists()


def test_what_a_checkpoint_holds_loads_with_weights_only(tmp_path):
    """RNG states (numpy's is an array), MuJoCo-like float64 arrays and tensordicts: the allow-list."""
    import random

    import numpy as np
    from tensordict import TensorDict

    state = {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "mujoco": {"qpos": np.arange(3.0), "flags": np.array([True]), "n": np.arange(2)},
        "carrier": TensorDict({"a": torch.zeros(2, 1), ("n", "b"): torch.ones(2)}, [2]),
        "history": [{"r": 1.0}],
    }
    path = checkpoint.save_atomic(state, tmp_path / "last.pt")
    back = checkpoint.load(path)
    assert back["python"] == state["python"] and np.array_equal(back["numpy"][1], state["numpy"][1])
    assert torch.equal(back["carrier"]["n", "b"], torch.ones(2)) and back["mujoco"]["qpos"].dtype == np.float64


@pytest.mark.parametrize("buffering", [0, -1])
def test_a_full_disk_is_named_and_keeps_the_previous_checkpoint(tmp_path, monkeypatch, buffering):
    path = tmp_path / "last.pt"
    checkpoint.save_atomic({"v": torch.arange(3)}, path)
    real_fdopen = os.fdopen

    def full_disk(fd, mode):  # the temporary file's writes go to /dev/full (ENOSPC)
        os.close(fd)
        return real_fdopen(os.open("/dev/full", os.O_WRONLY), mode, buffering=buffering)

    monkeypatch.setattr(os, "fdopen", full_disk)
    with pytest.raises(OSError, match=f"no space left writing {path}") as err:
        checkpoint.save_atomic({"v": torch.randn(1000, 100)}, path)
    assert err.value.errno == 28 and isinstance(err.value, checkpoint.DiskFull)  # one line from the CLI, exit 2
    monkeypatch.undo()
    assert torch.equal(checkpoint.load(path)["v"], torch.arange(3))
    assert os.listdir(tmp_path) == ["last.pt"]


def test_a_missing_checkpoint_names_the_path_looked_for(tmp_path):
    path = tmp_path / "run" / "checkpoints" / "last.pt"
    with pytest.raises(checkpoint.CheckpointError, match=f"no checkpoint at {path}"):
        checkpoint.require_checkpoint(path)
    path.parent.mkdir(parents=True)
    checkpoint.save_atomic({}, path)
    assert checkpoint.require_checkpoint(path) == path
