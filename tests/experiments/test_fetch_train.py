"""DDPG on the stationary-goal FetchPush task: tiny training smokes through the CLI entry (the HER recipe and the
paper's), exact resume, the held-out selection, and the shipped actor."""

import json
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict

from esdrl import keys
from esdrl.cli import run_experiment
from esdrl.config import ConfigError
from esdrl.harness.fetch_actor import ACTOR_FILE, ZeroAction, evaluate_stationary, load_actor
from esdrl.provenance import cpu_model
from esdrl.training.curves import read_curve

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "checkpoints" / "fetch"
TINY = ["agent.network.width=16", "agent.network.depth=1", "buffer.size=2000", "logging.backend=none"]
DEMOS = ["experiment.demos.episodes=2"]  # the shipped recipe stores 200 pusher episodes first


def compose_cfg(overrides, experiment="fetch_train"):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=[f"experiment={experiment}", "progress=false", *overrides])


def test_tiny_her_training_selects_on_held_out_episodes_and_ships_a_loadable_actor(tmp_path):
    ship = tmp_path / "ship"
    cfg = compose_cfg(
        [
            *TINY,
            *DEMOS,
            "experiment.train.total_frames=300",
            "experiment.train.frames_per_batch=50",
            "experiment.train.init_random_frames=100",
            "experiment.train.updates_per_batch=10",
            "experiment.train.checkpoint_every=100",
            "experiment.select.every=100",
            "experiment.select.episodes=2",
            "experiment.select.steps=10",
            "experiment.eval.episodes=3",
            "experiment.eval.steps=10",
            f"experiment.ship_to={ship}",
        ]
    )
    result = run_experiment(cfg, tmp_path)
    assert result["train"]["frames"] == 300 and result["train"]["demo_frames"] == 2 * 50
    assert result["train"]["updates"] == 40  # 10 per batch after the first 100 (random) frames: batches 3-6
    rows = (tmp_path / "heldout.csv").read_text().splitlines()
    assert rows[0].startswith("frames,wall_time_s,") and [r.split(",")[0] for r in rows[1:]] == ["100", "200", "300"]
    assert (tmp_path / "heldout.png").stat().st_size > 0
    assert result["train"]["selected"]["by"] == "held-out success_rate"
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert {m["episodes"] for m in saved["metrics"].values()} == {3}
    assert set(saved["metrics"]) == {"actor", "zero_action", "scripted_pusher"}
    manifest = json.loads((ship / "manifest.json").read_text())
    assert manifest["frames"] == 300 and manifest["seed"] == 0 and manifest["wall_time_s"] > 0
    assert manifest["cpu"] == cpu_model()
    assert manifest["config"]["agent"]["obs_norm"] is True and manifest["config"]["buffer"]["her_ratio"] == 0.8
    assert manifest["metrics_stationary_goal"] == saved["metrics"]
    # the curve ships too: the per-batch reward and the held-out scores at 100, 200, 300 frames
    curve = read_curve(ship / "curve.csv")
    assert [f for f, _ in curve["train", "reward"]] == [50 * i for i in range(1, 7)]
    assert [f for f, _ in curve["heldout", "success_rate"]] == [100, 200, 300]
    assert set(manifest["files"]) == {ACTOR_FILE, "curve.csv"}
    actor = load_actor(ship / ACTOR_FILE, out_key=keys.ACTION)
    td = TensorDict({keys.OBSERVATION: torch.randn(5, 28)}, [5])
    assert actor(td)[keys.ACTION].abs().max() <= 1.0
    # the evaluation the experiment ran is reproducible from the shipped weights alone (normaliser included)
    again = evaluate_stationary(cfg.plant, actor, 3, 10, cfg.experiment.eval.seed)
    assert again == saved["metrics"]["actor"]


@pytest.mark.parametrize("collection", ["sync", "pipelined"])  # pipelined: the env factory travels to a worker
def test_tiny_paper_recipe_training(tmp_path, collection):
    cfg = compose_cfg(
        [
            *TINY,
            "experiment.train.total_frames=200",
            "experiment.train.frames_per_batch=50",
            "experiment.train.init_random_frames=100",
            "experiment.eval.episodes=2",
            "experiment.eval.steps=5",
            "experiment.obs_norm_frames=200",
            f"experiment.train.collection={collection}",
        ],
        experiment="fetch_train_paper",
    )
    result = run_experiment(cfg, tmp_path)
    assert result["train"]["frames"] == 200 and result["train"]["updates"] == 100
    assert result["train"]["selected"] == {"frames": 200, "by": "last"}


@pytest.mark.parametrize("collection", ["sync", "pipelined"])
def test_a_resumed_run_matches_the_uninterrupted_one(tmp_path, collection):
    """The MuJoCo state, the sims' generators and goals, the running normaliser and the held-out curve travel in
    the checkpoint."""

    def run(folder, frames, resume=False):
        cfg = compose_cfg(
            [
                *TINY,
                *DEMOS,
                f"experiment.train.total_frames={frames}",
                "experiment.train.frames_per_batch=40",
                "experiment.train.init_random_frames=40",
                "experiment.train.checkpoint_every=80",
                "experiment.train.updates_per_batch=8",
                "experiment.select.every=80",
                "experiment.select.episodes=2",
                "experiment.select.steps=5",
                "experiment.eval.episodes=2",
                "experiment.eval.steps=5",
                "experiment.episode_steps=30",
                f"experiment.train.collection={collection}",
                f"resume={resume}",
            ]
        )
        return run_experiment(cfg, tmp_path / folder)

    full = run("full", 160)
    run("cut", 80)  # "killed" after its checkpoint at 80 frames
    resumed = run("cut", 160, resume=True)
    assert resumed["train"] == full["train"] and resumed["metrics"] == full["metrics"]
    assert (tmp_path / "cut" / "heldout.csv").read_text().count("\n") == 3  # header + 80 + 160


def test_pipelined_collection_with_a_parallel_env_is_rejected_by_name(tmp_path):
    cfg = compose_cfg(["plant.num_workers=2", "experiment.train.collection=pipelined", "logging.backend=none"])
    with pytest.raises(ConfigError, match="plant.num_workers=2 is invalid with experiment.train.collection=pipelined"):
        run_experiment(cfg, tmp_path)
    assert not list(tmp_path.iterdir())  # refused before the observation statistics or any training


def test_missing_actor_file_names_the_path(tmp_path):
    from esdrl.training.policies import ActorFileError

    with pytest.raises(ActorFileError, match="nothing.pt"):
        load_actor(tmp_path / "nothing.pt")


def test_zero_action_policy_leaves_the_block_where_it_spawned():
    plant = compose_cfg([]).plant
    rates = evaluate_stationary(plant, ZeroAction(), 6, 20, seed=3)
    assert rates["reach_rate"] == 0.0 and rates["final_d1_mean"] > 0.05


def test_shipped_actor_evaluates_deterministically_and_reproduces_its_manifest():
    manifest = json.loads((SHIPPED / "manifest.json").read_text())
    assert {"command", "git_commit", "seed", "frames", "wall_time_s", "metrics_stationary_goal", "config"} <= set(
        manifest
    )
    actor = load_actor(SHIPPED / ACTOR_FILE, out_key=keys.ACTION)
    plant = compose_cfg([]).plant
    first = evaluate_stationary(plant, actor, 4, 25, seed=7)
    second = evaluate_stationary(plant, actor, 4, 25, seed=7)
    assert first == second


@pytest.mark.slow
def test_shipped_actor_pushes_as_its_manifest_says():
    """The stationary-goal numbers in the manifest come back from the shipped weights alone: exactly on the CPU model
    that measured them; on another the matrix kernels round differently and the contact dynamics amplify it."""
    manifest = json.loads((SHIPPED / "manifest.json").read_text())
    shipped = manifest["metrics_stationary_goal"]["actor"]
    ev = manifest["config"]["experiment"]["eval"]
    actor = load_actor(SHIPPED / ACTOR_FILE, out_key=keys.ACTION)
    again = evaluate_stationary(compose_cfg([]).plant, actor, ev["episodes"], ev["steps"], ev["seed"])
    if manifest.get("cpu") == cpu_model():
        assert again == shipped
    else:
        for rate in ("reach_rate", "success_rate", "success_any_rate"):
            assert again[rate] == pytest.approx(shipped[rate], abs=0.03), rate
    assert min(shipped["success_rate"], again["success_rate"]) >= 0.9  # the bar for the shipped actor


def test_training_reward_transform_rewrites_the_reward():
    from esdrl.plants.fetch.env import D1_KEY, D2_KEY, SUCCESS_KEY
    from esdrl.plants.fetch.reward import TrainingRewardSpec
    from esdrl.transforms.training_reward import TrainingReward

    nxt = TensorDict(
        {
            keys.REWARD: torch.tensor([[1.7], [-0.4]]),
            SUCCESS_KEY: torch.tensor([[True], [False]]),
            D1_KEY: torch.tensor([[0.1], [0.4]]),
            D2_KEY: torch.tensor([[0.02], [0.3]]),
        },
        [2],
    )
    out = TrainingReward(TrainingRewardSpec("sparse"))._step(TensorDict({}, [2]), nxt.clone())
    assert out[keys.REWARD].flatten().tolist() == [0.0, -1.0]
    out = TrainingReward(TrainingRewardSpec("dense", 3.0, True))._step(TensorDict({}, [2]), nxt.clone())
    assert torch.allclose(out[keys.REWARD], torch.tensor([[-0.32 + 2.0], [-1.5]]))
