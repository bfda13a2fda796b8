"""A tiny smoke of the LEBT robustness run (ES alone under the perturbation schedules) through the CLI entry point."""

import json
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from esdrl.cli import run_experiment

CONF = Path(__file__).resolve().parents[2] / "conf"


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_es_alone_under_schedules_writes_metrics_and_figure(tmp_path):
    cfg = compose_cfg(["experiment=lebt_robustness", "experiment.seeds=[0,1]", "experiment.steps=130",
                       "experiment.plateau=[100,130]", "experiment.windows=[[0,100]]", "experiment.controllers=[es]",
                       "progress=false"])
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


def tiny_actor(path):
    """An untrained 1 x 8 actor on a 4 x 10 profile, saved as lebt_train ships one."""
    from esdrl.experiments.lebt_actor import ProfilePreprocess, save_actor
    from esdrl.hparams import NetworkConfig
    from esdrl.training.networks import FlatMLP

    torch.manual_seed(0)
    net = FlatMLP([torch.Size([4, 10])], 22, NetworkConfig(8, 1))
    pre = ProfilePreprocess(400, torch.zeros(4, 10), torch.full((4, 10), 1e-2))
    return save_actor(net, NetworkConfig(8, 1), pre, 0.05, path)


def test_four_controllers_and_the_reward_supervisor_with_an_untrained_actor(tmp_path):
    actor = tiny_actor(tmp_path / "actor.pt")
    steps = 40
    cfg = compose_cfg(["experiment=lebt_robustness", "experiment.seeds=[0,1]", f"experiment.steps={steps}",
                       "experiment.plateau=[10,20]", "experiment.windows=[[0,10],[10,40]]", f"experiment.actor={actor}",
                       "progress=false"])
    result = run_experiment(cfg, tmp_path / "run")
    m = result["metrics"]
    assert set(m) == {"hold", "drl", "es", "es_warm", "esdrl", "esdrl_reward"}
    assert m["drl"]["steps_in_es_mode"]["mean"] == 0
    assert m["es"]["steps_in_es_mode"]["mean"] == steps
    assert m["es_warm"]["steps_in_es_mode"]["mean"] == steps - 1  # RL at step 0, then ES for good
    assert m["es_warm"]["handoffs_to_es"]["mean"] == 1 and m["es_warm"]["first_es_step"]["mean"] == 2
    # a tiny beam: the paper's envelope supervisor stays in RL mode; the reward one fires where R <= 0.6
    assert m["esdrl"]["steps_in_es_mode"]["mean"] == 0 and m["esdrl"]["first_es_step"]["mean"] is None
    r = m["drl"]["mean_reward_steps_0_10"]
    assert r["n"] == 2 and r["ci95"] > 0 and 0 < r["mean"] <= 1
    assert (tmp_path / "run" / "figures" / "lebt_robustness.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_shipped_actor_reproduces_its_manifest_on_the_first_beams():
    from esdrl.experiments.lebt_eval import evaluate_actor
    from esdrl.experiments.lebt_actor import load_actor
    from esdrl.training.policies import REPO_ROOT

    manifest = json.loads((REPO_ROOT / "checkpoints" / "lebt" / "manifest.json").read_text())
    cfg = compose_cfg(["experiment=lebt_eval"])
    ev = manifest["config"]["experiment"]["eval"]
    beams = 8
    m = evaluate_actor(cfg.plant, load_actor("checkpoints/lebt/actor.pt", out_key="action"), beams, ev["seed"],
                       generations=1, lam=2, optimiser_seed=0, closed_loop_steps=1)
    # 1e-4: the float32 matrix products round differently with the thread count (1.2e-5 seen between a lone run and
    # the suite); a different actor or a different beam moves R by > 1e-2
    assert m["per_beam"]["actor_reward"] == pytest.approx(manifest["per_beam_actor_reward"][:beams], abs=1e-4)
    assert manifest["wall_time_s"] <= 3600
