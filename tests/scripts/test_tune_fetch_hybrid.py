"""The FetchPush hybrids' tuning script: tuning episodes only, fresh ones only when asked."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))  # the script imports its sibling tuning_table
import tune_fetch_hybrid as script  # noqa: E402


def test_the_tuning_seed_is_never_the_judged_one(capsys):
    with pytest.raises(SystemExit):
        script.main(["--judge", "1"])
    assert "--judge=1 is invalid: it is experiment.tuning_seed" in capsys.readouterr().err


def test_a_smoke_run_on_the_tuning_episodes(tmp_path, capsys):
    table = script.main(
        ["--episodes", "2", "--steps", "20", "--only", "residual during contact", "--json", str(tmp_path / "t.json")]
    )
    assert capsys.readouterr().out.startswith("tuning episodes: seed 1, 2 episodes")
    assert set(table) == {"rl", "es", "zero_action", "residual during contact"}
    assert table["rl"]["minus_rl"] == "+0.000 ± 0.000"
    assert json.loads((tmp_path / "t.json").read_text())["ranked"] == ["residual during contact"]
