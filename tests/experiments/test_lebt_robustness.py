"""A tiny smoke of the LEBT robustness run (ES alone under the perturbation schedules) through the CLI entry point."""

import json
from pathlib import Path

from hydra import compose, initialize_config_dir

from esdrl.cli import run_experiment

CONF = Path(__file__).resolve().parents[2] / "conf"


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_es_alone_under_schedules_writes_metrics_and_figure(tmp_path):
    cfg = compose_cfg(["experiment=lebt_robustness", "experiment.seeds=[0,1]", "experiment.steps=130",
                       "experiment.plateau=[100,130]", "progress=false"])
    result = run_experiment(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    es = saved["metrics"]["es"]
    assert es["mean_reward"]["n"] == 2
    assert es["steps_in_es_mode"]["mean"] == 130
    assert saved["metrics"]["hold"]["steps_in_es_mode"]["mean"] == 0  # the no-control baseline ran too
    assert es["solver_failures"]["mean"] == 0
    assert 0.4 < es["mean_reward"]["mean"] <= 1.0
    assert result["metrics"]["es"]["final_reward"]["mean"] == es["final_reward"]["mean"]
    assert (tmp_path / "figures" / "lebt_robustness.png").read_bytes()[:4] == b"\x89PNG"


def test_kv_figure_of_the_nominal_setting(tmp_path):
    result = run_experiment(compose_cfg(["experiment=lebt_kv"]), tmp_path)
    assert result["status"] == "OK"
    assert 10.0 < result["y_peak_mm"] < 11.5  # the lattice's nominal peak is 10.85 mm
    assert (tmp_path / "figures" / "kv_solution.png").exists()
