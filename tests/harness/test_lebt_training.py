import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from esdrl.cli import CONF_DIR
from esdrl.config import validate
from esdrl.harness import lebt_training
from esdrl.training.curves import read_curve
from esdrl.training.networks import actor_net

TINY = [
    "experiment=lebt_train",
    "progress=false",
    "logging.backend=none",
    "agent.batch_size=4",
    "agent.network.width=8",
    "experiment.train_envs=2",
    "experiment.episode_steps=2",
    "experiment.stats_beams=8",
    "experiment.train.frames_per_batch=4",
    "experiment.train.updates_per_batch=1",
    "experiment.train.init_random_frames=0",
    "buffer.size=200",
    "experiment.curriculum.groups=[[0,1,2,3,4,5,6,7,8,9,10],[11,12,13,14,15,16,17,18,19,20,21]]",
    "experiment.curriculum.budgets.I={min_episodes:2,max_episodes:4}",
    "experiment.curriculum.budgets.II={min_episodes:2,max_episodes:4}",
    "experiment.curriculum.budgets.III={min_episodes:100,max_episodes:null}",
    "experiment.curriculum.saturation.window=1",
]


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=TINY + overrides)


def train(tmp_path, overrides, resume=False):
    cfg = compose_cfg(overrides + [f"resume={str(resume).lower()}"])
    return lebt_training.train(cfg, lebt_training.experiment_conf(cfg.experiment), tmp_path, validate(cfg))


def test_full_resolution_training_step_runs_on_cpu(tmp_path):
    agent, summary, cur, pre = train(
        tmp_path, ["experiment.decimation=1", "experiment.train.total_frames=4", "agent.batch_size=2"]
    )
    assert actor_net(agent.actor).body[0].in_features == 4 * 4000  # the paper's 4 x 4000 profile
    assert agent.updates == 1 and summary["frames"] == 4
    assert pre.loc.shape == (4, 4000)


def test_an_unchecked_sub_config_trains_the_same_actor(tmp_path):
    """An untyped config node (a library caller's) is checked and trains as the typed one."""
    common = ["experiment.decimation=400", "experiment.train.total_frames=8"]
    typed, _, _, _ = train(tmp_path / "typed", common)
    cfg = compose_cfg(common + ["resume=false"])
    plain = OmegaConf.create(OmegaConf.to_container(cfg.experiment, resolve=True))
    untyped, _, _, _ = lebt_training.train(cfg, plain, tmp_path / "plain", validate(cfg))
    for a, b in zip(actor_net(typed.actor).parameters(), actor_net(untyped.actor).parameters(), strict=True):
        assert torch.equal(a, b)


def test_killed_run_resumes_exactly_where_the_curriculum_was(tmp_path):
    common = ["experiment.decimation=400", "experiment.train.checkpoint_every=8"]
    straight, s_sum, s_cur, _ = train(tmp_path / "a", common + ["experiment.train.total_frames=40"])
    train(tmp_path / "b", common + ["experiment.train.total_frames=20"])  # "killed" at 20 frames
    resumed, r_sum, r_cur, _ = train(tmp_path / "b", common + ["experiment.train.total_frames=40"], resume=True)
    assert len(s_cur.transitions) >= 2  # the run crossed stages (Phase I groups, II, ...)
    assert r_cur.state_dict()["transitions"] == s_cur.state_dict()["transitions"]
    assert r_cur.stage == s_cur.stage and r_cur.episodes == s_cur.episodes and r_cur.scores == s_cur.scores
    assert torch.equal(r_cur.running_sum, s_cur.running_sum)
    for a, b in zip(actor_net(straight.actor).parameters(), actor_net(resumed.actor).parameters()):
        assert torch.equal(a, b)


def test_observation_statistics_are_per_decimated_point_and_positive():
    cfg = compose_cfg(["experiment.decimation=400"])
    loc, scale = lebt_training.observation_stats(cfg.plant, 400, 8, seed=1)
    assert loc.shape == (4, 10) and bool((scale > 0).all())


def test_unknown_experiment_key_is_named():
    cfg = compose_cfg(["+experiment.decimations=3"])
    with pytest.raises(Exception, match="decimations"):
        lebt_training.experiment_conf(cfg.experiment)


@pytest.mark.parametrize(
    "override, message",
    [
        ("experiment.curriculum.groups=[[0,1],[1,2]]", r"^experiment\."),
        ("plant.action_mode=absolute", r"^plant\.action_mode='absolute' is invalid with experiment=lebt_train"),
    ],
)
def test_bad_training_objects_fail_before_any_work(tmp_path, override, message):
    from esdrl.cli import run_experiment
    from esdrl.config import ConfigError

    with pytest.raises(ConfigError, match=message):
        run_experiment(compose_cfg([override]), tmp_path)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("failure_reward, expected", [("0.0", 0.0), ("null", -1.0)])
def test_training_env_scores_a_failed_solve_with_the_experiment_penalty(failure_reward, expected):
    from esdrl import keys

    cfg = compose_cfg(["experiment.decimation=400", f"experiment.failure_reward={failure_reward}"])
    env, _ = lebt_training.make_training_env(
        cfg.plant, lebt_training.experiment_conf(cfg.experiment), torch.zeros(()), torch.ones(()), envs=2
    )
    td = env.reset()
    td.set(keys.ACTION, torch.tensor([[0.0] * 22, [float("nan")] * 22]))  # env 1 fails (a non-finite action)
    nxt = env.step(td)["next"]
    assert nxt.get(keys.REWARD)[1, 0].item() == expected and 0 < nxt.get(keys.REWARD)[0, 0].item() <= 1
    assert bool(nxt.get("terminated")[1, 0]) and not bool(nxt.get("terminated")[0, 0])


def test_a_shipped_actor_gets_a_manifest_with_its_hash_seed_and_curriculum(tmp_path):
    import json

    from esdrl.cli import run_experiment

    ship = tmp_path / "ship"
    run_experiment(compose_cfg([f"experiment.ship_to={ship}", "experiment.train.total_frames=16"]), tmp_path / "run")
    manifest = json.loads((ship / "manifest.json").read_text())
    assert manifest["seed"] == 0 and manifest["threads"] == 1 and manifest["frames"] == 16
    assert set(manifest["files"]) == {"actor.pt", "curve.csv"} and manifest["curriculum"]["per_phase"]
    # the training curve ships beside the actor: one point per batch of 4 frames
    assert [f for f, _ in read_curve(ship / "curve.csv")["train", "reward"]] == [4, 8, 12, 16]
    assert manifest["config"]["experiment"]["name"] == "lebt_train"
