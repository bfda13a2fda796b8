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
