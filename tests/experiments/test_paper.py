"""The main job on tiny settings: every study runs from the shipped actors, the report has every claim and figure,
the same seeds give the same report byte for byte, and a bad study config fails before any study starts."""

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from esdrl.cli import run_experiment
from esdrl.config import CONF_DIR, ConfigError
from esdrl.harness.claims import CLAIMS

TINY = {
    "scalar_tv": ["experiment.seeds=[0,1]", "experiment.horizon_s=0.3"],
    "lebt_robustness": [
        "experiment.beams=2",
        "experiment.steps=12",
        "experiment.plateau=[4,8]",
        "experiment.windows=[[0,4],[4,8],[8,12]]",
    ],
    "fetch_moving_goal": ["experiment.episodes=2", "experiment.steps=12"],
}


def paper_cfg(tiny=TINY, extra=()):
    overrides = [f"experiment.overrides.{k}=[{', '.join(repr(o) for o in v)}]" for k, v in tiny.items()]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=[*overrides, "progress=false", "logging=csv", *extra])


def test_the_main_job_is_the_default_and_runs_every_study(tmp_path):
    cfg = paper_cfg()
    assert cfg.experiment.name == "paper"
    result = run_experiment(cfg, tmp_path)
    report = (tmp_path / "report.md").read_text()
    assert result["report"] == str(tmp_path / "report.md")
    for claim in CLAIMS:
        assert f"| {claim.quote} ({claim.section}) | {claim.paper} |" in report
    # the tiny settings are overrides: the header names them and says these verdicts are not the published ones
    assert "`experiment.overrides.scalar_tv=['experiment.seeds=[0,1]', 'experiment.horizon_s=0.3']`" in report
    assert "These are not the published settings" in report
    # the shipped actors' recipes beside the paper's DDPG table
    assert (
        "| hyperparameter | scalar_tv's shipped actor | paper (accelerator) | lebt_robustness's shipped actor |"
        in report
    )
    # every shipped actor's training curve is drawn, or the report says its folder has none
    curves = report.split("## How the shipped actors were trained", 1)[1]
    for name in ("scalar_tv", "lebt_robustness", "fetch_moving_goal"):
        drawn = json.loads((tmp_path / "metrics.json").read_text())["training_curves"]
        assert name in drawn["drawn"] or f"`{name}`" in curves
    if drawn["drawn"]:
        assert "![training curves](figures/training_curves.png)" in curves
        assert (tmp_path / "figures" / "training_curves.png").stat().st_size > 0
    figures = sorted(tmp_path.glob("*/figures/*.png"))
    assert {p.parts[-3] for p in figures} == {"scalar_tv", "lebt_kv", "lebt_robustness", "fetch_moving_goal"}
    for png in figures:
        assert f"]({png.relative_to(tmp_path)})" in report
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert set(saved["studies"]) == set(cfg.experiment.studies)
    assert [r["id"] for r in saved["claims"]] == [c.id for c in CLAIMS]
    assert saved["studies"]["scalar_tv"]["seeds"] == [0, 1]  # the study's own overrides reached it
    timings = json.loads((tmp_path / "timings.json").read_text())
    assert set(timings) == {*cfg.experiment.studies, "total"} and all(t > 0 for t in timings.values())
    # the tiny LEBT run has no windows over steps 0-160: that claim says so rather than guessing
    rows = {r["id"]: r for r in saved["claims"]}
    assert rows["lebt-drl-early"]["verdict"] == "not comparable"
    assert "do not tile steps [0, 160)" in rows["lebt-drl-early"]["why"]


def test_the_same_seeds_give_the_same_report_byte_for_byte(tmp_path):
    tiny = {"scalar_tv": TINY["scalar_tv"], "lebt_robustness": TINY["lebt_robustness"]}
    cfg = paper_cfg(tiny, ["experiment.studies=[scalar_tv,lebt_robustness]"])
    run_experiment(cfg, tmp_path / "a")
    run_experiment(cfg, tmp_path / "b")
    for name in ("report.md", "metrics.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_a_bad_study_setting_fails_before_the_first_study_starts(tmp_path):
    tiny = {**TINY, "fetch_moving_goal": ["experiment.actor=checkpoints/fetch/none.pt"]}
    with pytest.raises(
        ConfigError,
        match=r"experiment.actor='checkpoints/fetch/none.pt' is invalid: .*none.pt does "
        r"not exist",
    ):
        run_experiment(paper_cfg(tiny), tmp_path)
    assert not list(tmp_path.glob("*/metrics.json"))


def test_unknown_studies_and_overrides_are_refused_by_name():
    with pytest.raises(ConfigError, match=r"experiment.studies=\['scalar_tv', 'fig9'\] is invalid"):
        run_experiment(paper_cfg({}, ["experiment.studies=[scalar_tv,fig9]"]), Path("/nonexistent"))
    with pytest.raises(
        ConfigError,
        match=r"experiment.overrides=.* is invalid; allowed: override lists for studies "
        r"of .* \(not for \['fetch_moving_goal', 'lebt_robustness'\]\)",
    ):
        run_experiment(paper_cfg(TINY, ["experiment.studies=[scalar_tv]"]), Path("/nonexistent"))


@pytest.mark.slow
def test_the_default_main_job_prints_its_time_per_study_and_ends_with_the_report(tmp_path):
    import subprocess
    import sys

    script = Path(sys.executable).parent / "esdrl"
    out = subprocess.run(
        [str(script), "progress=false", f"hydra.run.dir={tmp_path}"], capture_output=True, text=True, timeout=1800
    )
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.strip().splitlines()
    assert lines[-1] == str(tmp_path / "report.md")
    timed = {
        line.split()[1]: float(line.split()[2]) for line in lines if line.startswith("esdrl: ") and line.endswith(" s")
    }
    assert set(timed) == {"scalar_tv", "lebt_kv", "lebt_robustness", "fetch_moving_goal", "total"}
    assert timed["total"] <= 15 * 60


def test_studies_side_by_side_give_the_report_of_studies_in_turn_byte_for_byte(tmp_path):
    tiny = {"lebt_kv": [], "lebt_robustness": TINY["lebt_robustness"], "fetch_moving_goal": TINY["fetch_moving_goal"]}
    studies = "experiment.studies=[lebt_kv,lebt_robustness,fetch_moving_goal]"
    run_experiment(paper_cfg(tiny, [studies, "experiment.workers=1"]), tmp_path / "in_turn")
    run_experiment(paper_cfg(tiny, [studies, "experiment.workers=2"]), tmp_path / "side_by_side")
    for name in ("report.md", "metrics.json"):
        assert (tmp_path / "in_turn" / name).read_bytes() == (tmp_path / "side_by_side" / name).read_bytes()
    timings = json.loads((tmp_path / "side_by_side" / "timings.json").read_text())
    assert timings["total"] < sum(timings[s] for s in ("lebt_kv", "lebt_robustness", "fetch_moving_goal")) + 1.0


def test_the_main_job_with_wandb_writes_one_offline_run_per_study_and_one_with_the_claims(
    tmp_path, monkeypatch, written
):
    pytest.importorskip("wandb")
    monkeypatch.delenv("WANDB_MODE", raising=False)
    tiny = {"lebt_kv": [], "fetch_moving_goal": TINY["fetch_moving_goal"]}
    cfg = paper_cfg(tiny, ["experiment.studies=[lebt_kv,fetch_moving_goal]", "logging=wandb"])
    run_experiment(cfg, tmp_path)
    for folder in (tmp_path / "lebt_kv", tmp_path / "fetch_moving_goal", tmp_path):
        runs = list((folder / "wandb").glob("offline-run-*"))
        assert len(runs) == 1, folder
    main_run = next((tmp_path / "wandb").glob("offline-run-*"))
    assert list((main_run / "files" / "media" / "table").glob("claims_*.table.json"))
    assert written(next(main_run.glob("run-*.wandb")), f"paper/{tmp_path.name}".encode())  # the group
