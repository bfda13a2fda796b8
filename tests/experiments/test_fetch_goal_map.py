"""The FetchPush robustness map: every controller at every radius × period on the same episodes."""

import json
import math
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from esdrl.cli import run_experiment
from esdrl.config import ConfigError, validate

ROOT = Path(__file__).resolve().parents[2]


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=["experiment=fetch_goal_map", "progress=false", *overrides])


def test_a_tiny_map_writes_every_setting_and_the_figure(tmp_path):
    cfg = compose_cfg(["experiment.episodes=2", "experiment.steps=24", "experiment.periods=[200,50]",
                       "experiment.radii=[0.1]", "experiment.controllers=[rl,es,esdrl_residual]"])
    result = run_experiment(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert [(s["radius_m"], s["period_steps"]) for s in saved["settings"]] == [(0.1, 200.0), (0.1, 50.0)]
    fast = saved["settings"][1]
    assert fast["speed_m_per_step"] == pytest.approx(2 * math.pi * 0.1 / 50)
    assert set(fast["metrics"]) == {"rl", "es", "esdrl_residual", "zero_action", "pusher"}
    assert set(fast["paired_vs_parts"]) == {"esdrl_residual"} and fast["best_hybrid"] == "esdrl_residual"
    share = fast["metrics"]["rl"]["fraction_d2_below_last_half"]
    assert share["n"] == 2 and len(share["per_episode"]) == 2
    assert result["settings"][0]["metrics"]["pusher"]["mean_d2_last_half_m"]["n"] == 2
    assert (tmp_path / "figures" / "fetch_goal_map.png").read_bytes()[:4] == b"\x89PNG"


def test_the_map_checks_its_grid_naming_the_key():
    with pytest.raises(ConfigError, match=r"experiment.radii=\[0.3\] is invalid"):
        validate(compose_cfg(["experiment.radii=[0.3]"]))
    with pytest.raises(ConfigError, match=r"experiment.periods=\[\] is invalid"):
        validate(compose_cfg(["experiment.periods=[]"]))
