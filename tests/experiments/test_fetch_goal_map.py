"""The FetchPush robustness map: every controller at every radius × period on the same episodes."""

import json
import math
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from esdrl.cli import run_experiment
from esdrl.config import ConfigError, validate
from esdrl.experiments.fetch_goal_map import es_dither_bound_m, tracking

ROOT = Path(__file__).resolve().parents[2]


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=["experiment=fetch_goal_map", "progress=false", *overrides])


def test_a_tiny_map_writes_every_setting_and_the_figure(tmp_path):
    cfg = compose_cfg(
        [
            "experiment.episodes=2",
            "experiment.steps=40",
            "experiment.periods=[200,50]",
            "experiment.radii=[0.1]",
            "experiment.controllers=[rl,es,esdrl_residual]",
        ]
    )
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
    track = fast["tracking"]
    assert track["goal_net_speed_m_per_step"] == pytest.approx(2 * 0.1 * math.sin(math.pi * 10 / 50) / 10)
    assert track["es_dither_bound_m_per_step"] == pytest.approx(es_dither_bound_m(validate(cfg)))
    assert {"es_block_net_speed_m_per_step", "rl_block_net_speed_m_per_step"} <= set(track)
    table = (tmp_path / "fetch_goal_map.md").read_text()
    assert "| 0.1 m, 50 | 12.6 |" in table and "esdrl_residual:" in table


def test_the_map_checks_its_grid_naming_the_key():
    with pytest.raises(ConfigError, match=r"experiment.radii=\[0.3\] is invalid"):
        validate(compose_cfg(["experiment.radii=[0.3]"]))
    with pytest.raises(ConfigError, match=r"experiment.periods=\[\] is invalid"):
        validate(compose_cfg(["experiment.periods=[]"]))


def test_the_dither_bound_is_the_largest_xy_step_of_the_preset():
    settings = validate(compose_cfg([]))
    # alpha 0.008, omega 18, ratios 1 and 1.45 in x and y: 0.05 m * sqrt(0.008 * 18 * 1.45)
    assert es_dither_bound_m(settings) == pytest.approx(0.05 * math.sqrt(0.008 * 18 * 1.45), rel=1e-6)


def test_tracking_says_es_keeps_up_only_when_it_pushes_as_fast_as_the_goal_moves():
    import torch

    slow = {
        "es": {"block_net_speed_m_per_step": torch.tensor([0.001, 0.002, 0.0015, 0.0012, math.nan])},
        "rl": {"block_net_speed_m_per_step": torch.tensor([0.004, 0.005, 0.006])},
    }
    out = tracking(slow, goal_speed=0.006, dither_bound_m=0.02)
    assert out["es_block_net_speed_m_per_step"]["n"] == 4 and out["es_keeps_up"] is False
    assert out["rl_block_net_speed_m_per_step"]["mean"] == pytest.approx(0.005)
    assert tracking(slow, goal_speed=0.001, dither_bound_m=0.02)["es_keeps_up"] is True


def test_the_best_hybrid_is_the_one_most_surely_not_worse_than_rl():
    from esdrl.experiments.fetch_goal_map import best_hybrid

    versus = {
        "wide": {"rl": {"mean": 0.02, "ci95": 0.07}},
        "tight": {"rl": {"mean": 0.0, "ci95": 0.01}},
        "worse": {"rl": {"mean": -0.05, "ci95": 0.01}},
    }
    assert best_hybrid(versus) == "tight" and best_hybrid({}) is None
