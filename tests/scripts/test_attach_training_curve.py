"""Attaching a reproduced run's training curve to a shipped actor: only when the actor files are byte-identical."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))

from attach_training_curve import attach, main  # noqa: E402

from esdrl.provenance import file_sha256  # noqa: E402


def folder(path: Path, actor: bytes, curve: str | None = None, command: str = "python -m esdrl.cli x") -> Path:
    path.mkdir()
    (path / "actor.pt").write_bytes(actor)
    if curve is not None:
        (path / "curve.csv").write_text(curve)
    files = {p.name: file_sha256(p) for p in path.iterdir()}
    (path / "manifest.json").write_text(
        json.dumps({"command": command, "git_commit": "c", "cpu": "AMD", "files": files})
    )
    return path


def test_a_byte_identical_reproduction_attaches_its_curve_to_the_manifest(tmp_path):
    shipped = folder(tmp_path / "shipped", b"weights")
    reproduced = folder(tmp_path / "again", b"weights", "source,frames,metric,value\ntrain,1,reward,0.5\n", "again")
    assert attach(shipped, reproduced) == ["curve.csv"]
    manifest = json.loads((shipped / "manifest.json").read_text())
    assert manifest["files"]["curve.csv"] == file_sha256(shipped / "curve.csv")
    assert manifest["files"]["actor.pt"] == file_sha256(shipped / "actor.pt")
    assert manifest["curve"]["command"] == "again" and "byte-identical" in manifest["curve"]["how"]


def test_another_actor_or_no_curve_is_refused_and_nothing_changes(tmp_path, capsys):
    shipped = folder(tmp_path / "shipped", b"weights")
    before = (shipped / "manifest.json").read_text()
    other = folder(tmp_path / "other", b"other weights", "source,frames,metric,value\n")
    with pytest.raises(ValueError, match="differ from the shipped ones: actor.pt"):
        attach(shipped, other)
    with pytest.raises(ValueError, match="holds no curve"):
        attach(shipped, folder(tmp_path / "bare", b"weights"))
    assert main(["--shipped", str(shipped), "--reproduced", str(other)]) == 1
    assert "nothing attached" in capsys.readouterr().err
    assert (shipped / "manifest.json").read_text() == before and not (shipped / "curve.csv").exists()
