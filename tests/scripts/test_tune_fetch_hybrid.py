"""The FetchPush hybrids' tuning script: tuning episodes only, fresh ones only when asked."""

import importlib.util
import json
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "tune_fetch_hybrid.py"


def load():
    spec = importlib.util.spec_from_file_location("tune_fetch_hybrid", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_tuning_seed_is_never_the_judged_one(capsys):
    with pytest.raises(SystemExit):
        load().main(["--judge", "1"])
    assert "--judge=1 is invalid: it is experiment.tuning_seed" in capsys.readouterr().err


def test_a_smoke_run_on_the_tuning_episodes(tmp_path, capsys):
    table = load().main(["--episodes", "2", "--steps", "20", "--only", "residual during contact",
                         "--json", str(tmp_path / "t.json")])
    assert capsys.readouterr().out.startswith("tuning episodes: seed 1, 2 episodes")
    assert set(table) == {"rl", "es", "zero_action", "residual during contact"}
    assert table["rl"]["minus_rl"] == "+0.000 ± 0.000"
    assert json.loads((tmp_path / "t.json").read_text())["ranked"] == ["residual during contact"]
