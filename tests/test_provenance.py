import json

from esdrl.provenance import cpu_model, git_commit, write_manifest


def test_manifest_holds_command_commit_cpu_and_the_fields(tmp_path):
    path = write_manifest(tmp_path / "ship", {"seed": 3, "metrics": {"a": 1.0}})
    manifest = json.loads(path.read_text())
    assert manifest["seed"] == 3 and manifest["metrics"] == {"a": 1.0}
    assert manifest["cpu"] == cpu_model() != ""
    assert manifest["git_commit"] == git_commit() and (len(git_commit()) == 40 or git_commit() == "unknown")
    assert manifest["command"].startswith("python -m esdrl.cli")
