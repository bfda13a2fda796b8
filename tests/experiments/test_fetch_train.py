"""DDPG on the stationary-goal FetchPush task: a tiny training smoke through the CLI entry, and the shipped actor."""

import json
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict

from esdrl import keys
from esdrl.cli import run_experiment
from esdrl.experiments.fetch_train import ACTOR_FILE, MANIFEST_FILE, cpu_model, evaluate_stationary, load_actor

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "checkpoints" / "fetch"


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=["experiment=fetch_train", "progress=false", *overrides])


def test_tiny_training_writes_checkpoint_metrics_and_a_loadable_actor(tmp_path):
    ship = tmp_path / "ship"
    cfg = compose_cfg([
        "agent.network.width=16", "agent.network.depth=1", "buffer.size=2000", "logging.backend=none",
        "experiment.train.total_frames=300", "experiment.train.frames_per_batch=50",
        "experiment.train.init_random_frames=100", "experiment.train.checkpoint_every=100",
        "experiment.eval.episodes=3", "experiment.eval.steps=10", "experiment.obs_norm_frames=200",
        f"experiment.ship_to={ship}",
    ])
    result = run_experiment(cfg, tmp_path)
    assert result["train"]["frames"] == 300
    assert result["train"]["updates"] == 200  # one update per env step once the 100 random frames are in
    assert (tmp_path / "checkpoints" / "last.pt").exists()
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["metrics"]["episodes"] == 3
    for rate in ("reach_rate", "success_rate", "success_any_rate"):
        assert 0.0 <= saved["metrics"][rate] <= 1.0
    manifest = json.loads((ship / MANIFEST_FILE).read_text())
    assert manifest["frames"] == 300 and manifest["seed"] == 0 and manifest["wall_time_s"] > 0
    assert manifest["cpu"] == cpu_model()
    assert manifest["config"]["agent"]["network"] == {"width": 16, "depth": 1, "layer_norm": True, "hidden_dtype": "float32"}
    assert manifest["metrics_stationary_goal"] == saved["metrics"]
    actor = load_actor(ship / ACTOR_FILE, out_key=keys.ACTION)
    td = TensorDict({keys.OBSERVATION: torch.randn(5, 28)}, [5])
    assert actor(td)[keys.ACTION].abs().max() <= 1.0
    # the evaluation the experiment ran is reproducible from the shipped weights alone
    again = evaluate_stationary(cfg.plant, actor, 3, 10, cfg.experiment.eval.seed)
    assert again == saved["metrics"]


@pytest.mark.parametrize("collection", ["sync", "pipelined"])  # pipelined: the env factory travels to a worker
def test_tiny_training_with_hindsight_relabelling(tmp_path, collection):
    cfg = compose_cfg([
        "agent.network.width=16", "agent.network.depth=1", "buffer.size=2000", "buffer.her_ratio=0.8",
        "logging.backend=none", "experiment.train.total_frames=200", "experiment.train.frames_per_batch=50",
        "experiment.train.init_random_frames=100", "experiment.eval.episodes=2", "experiment.eval.steps=5",
        "experiment.obs_norm_frames=200", f"experiment.train.collection={collection}",
    ])
    result = run_experiment(cfg, tmp_path)
    assert result["train"]["frames"] == 200 and result["train"]["updates"] == 100


@pytest.mark.parametrize("collection", ["sync", "pipelined"])
def test_a_resumed_run_matches_the_uninterrupted_one(tmp_path, collection):
    """The MuJoCo state, the sims' generators and goals travel in the checkpoint (FetchPushEnv.plant_state)."""
    def run(folder, frames, resume=False):
        cfg = compose_cfg([
            "agent.network.width=16", "agent.network.depth=1", "buffer.size=2000", "logging.backend=none",
            f"experiment.train.total_frames={frames}", "experiment.train.frames_per_batch=40",
            "experiment.train.init_random_frames=40", "experiment.train.checkpoint_every=80",
            "experiment.eval.episodes=2", "experiment.eval.steps=5", "experiment.obs_norm_frames=100",
            "experiment.episode_steps=30", f"experiment.train.collection={collection}", f"resume={resume}",
        ])
        return run_experiment(cfg, tmp_path / folder)

    full = run("full", 160)
    run("cut", 80)  # "killed" after its checkpoint at 80 frames
    resumed = run("cut", 160, resume=True)
    assert resumed["train"] == full["train"] and resumed["metrics"] == full["metrics"]


def test_pipelined_collection_with_a_parallel_env_is_rejected_by_name(tmp_path):
    cfg = compose_cfg(["plant.num_workers=2", "experiment.train.collection=pipelined", "logging.backend=none"])
    with pytest.raises(ValueError, match="plant.num_workers=2 is invalid with train.collection=pipelined"):
        run_experiment(cfg, tmp_path)


def test_missing_actor_file_names_the_path(tmp_path):
    with pytest.raises(ValueError, match="nothing.pt"):
        load_actor(tmp_path / "nothing.pt")


def test_shipped_actor_evaluates_deterministically_and_reproduces_its_manifest():
    manifest = json.loads((SHIPPED / MANIFEST_FILE).read_text())
    assert {"command", "git_commit", "seed", "frames", "wall_time_s", "metrics_stationary_goal", "config"} <= set(manifest)
    actor = load_actor(SHIPPED / ACTOR_FILE, out_key=keys.ACTION)
    plant = compose_cfg([]).plant
    first = evaluate_stationary(plant, actor, 4, 25, seed=7)
    second = evaluate_stationary(plant, actor, 4, 25, seed=7)
    assert first == second
    # the stationary-goal numbers in the manifest come back from the shipped weights alone: exactly on the CPU model
    # that measured them; on another one the matrix kernels round differently and the contact dynamics amplify it
    # (seen: reach 0.845 vs 0.85 of 200 episodes), so there within a few episodes' worth
    ev = manifest["config"]["experiment"]["eval"]
    again = evaluate_stationary(plant, actor, ev["episodes"], ev["steps"], ev["seed"])
    shipped = manifest["metrics_stationary_goal"]
    if manifest.get("cpu") == cpu_model():
        assert again == shipped
    else:
        assert again["episodes"] == shipped["episodes"] and again["steps"] == shipped["steps"]
        for rate in ("reach_rate", "success_rate", "success_any_rate"):
            assert again[rate] == pytest.approx(shipped[rate], abs=0.03), rate
        for distance in ("final_d1_mean", "final_d2_mean"):
            assert again[distance] == pytest.approx(shipped[distance], abs=0.02), distance
    assert min(shipped["reach_rate"], again["reach_rate"]) >= 0.8  # the bar for the shipped actor


@pytest.mark.parametrize("d1_weight,success_bonus,expected", [(1.0, False, [-0.3, -0.4]), (3.0, False, [-0.5, -1.2]),
                                                               (3.0, True, [1.5, -1.2])])
def test_training_reward_weighs_d1_and_drops_the_bonus(d1_weight, success_bonus, expected):
    from esdrl.experiments.fetch_train import TrainingReward
    from esdrl.plants.fetch.env import D1_KEY, D2_KEY, SUCCESS_KEY

    nxt = TensorDict({keys.REWARD: torch.tensor([[1.7], [-0.4]]), SUCCESS_KEY: torch.tensor([[True], [False]]),
                      D1_KEY: torch.tensor([[0.1], [0.4]]), D2_KEY: torch.tensor([[0.2], [0.0]])}, [2])
    out = TrainingReward(d1_weight, success_bonus)._step(TensorDict({}, [2]), nxt)
    assert torch.allclose(out[keys.REWARD], torch.tensor(expected)[:, None])
