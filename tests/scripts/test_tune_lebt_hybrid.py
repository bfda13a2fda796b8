"""The LEBT hybrid's tuning script: it tunes on the tuning beams only and scores fresh ones only when asked."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))  # the script imports its sibling tuning_table
import tune_lebt_hybrid as script  # noqa: E402


def test_the_tuning_seed_is_never_the_judged_one(capsys):
    with pytest.raises(SystemExit):
        script.main(["--judge", "1"])
    assert "--judge=1 is invalid: it is experiment.tuning_seed" in capsys.readouterr().err


def test_a_smoke_run_on_the_tuning_beams_prints_every_baseline_and_the_candidate(tmp_path, capsys):
    table = script.main(
        [
            "--beams",
            "2",
            "--steps",
            "24",
            "--only",
            "paper (u_RL warm start)",
            "recovery",
            "--json",
            str(tmp_path / "t.json"),
        ]
    )
    out = capsys.readouterr().out
    assert out.startswith("tuning beams: seed 1, 2 beams")
    assert set(table) == {"es", "drl", "es_warm", "paper (u_RL warm start)", "recovery"}
    assert table["es"]["minus_es_0_500"] == "+0.000 ± 0.000"
    saved = json.loads((tmp_path / "t.json").read_text())
    assert saved["seed"] == 1 and saved["tuning"] is True and len(saved["ranked"]) == 2


def test_an_unknown_candidate_is_refused(capsys):
    with pytest.raises(SystemExit):
        script.main(["--only", "magic"])
    assert "--only=['magic'] is invalid" in capsys.readouterr().err
