"""The FetchPush moving-goal study: metrics by hand, the contact supervisor, and a tiny smoke through the CLI entry."""

import json
import math
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from esdrl import keys
from esdrl.cli import run_experiment
from esdrl.config import validate
from esdrl.harness.fetch_actor import make_fetch_plant
from esdrl.harness.fetch_rollouts import push_metrics, rl_actor, rollout, run_rollouts
from esdrl.plants.fetch.env import BLOCK_KEY, CONTACT_KEY, D2_KEY, GOAL_KEY, GRIP_KEY

ROOT = Path(__file__).resolve().parents[2]


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=["experiment=fetch_moving_goal", "progress=false", *overrides])


def test_push_metrics_by_hand():
    d2 = torch.tensor([[0.2, 0.04, 0.06, 0.01], [0.3, 0.3, 0.3, 0.3]])[..., None]
    grip = torch.zeros(2, 5, 3)  # from the reset: T + 1 positions
    grip[0, :, 0] = torch.tensor([0.0, 0.1, 0.1, 0.4, 0.4])  # path 0.1 + 0 + 0.3 + 0
    grip[1, :, 1] = torch.tensor([0.1, 0.0, -0.2, 0.0, 0.0])  # path 0.1 + 0.2 + 0.2 (the first move counts)
    contact = torch.tensor([[False, True, True, False], [False] * 4])[..., None]
    block = torch.zeros(2, 5, 3)
    block[0, :, 1] = torch.tensor([0.0, 0.0, 0.01, 0.03, 0.03])  # moved 2 cm or more from step 3 on
    m = push_metrics({D2_KEY: d2, GRIP_KEY: grip, CONTACT_KEY: contact, BLOCK_KEY: block}, moved_m=0.02)
    assert m["fraction_d2_below"].tolist() == [0.5, 0.0]
    assert m["steps_to_d2_below"][0] == 2 and math.isnan(m["steps_to_d2_below"][1])
    # d2 < 5 cm at step 2 with the block where it started is a pass-over; the first push within 5 cm is step 4
    assert m["steps_to_pushed_d2_below"][0] == 4 and math.isnan(m["steps_to_pushed_d2_below"][1])
    assert torch.allclose(m["path_length_m"], torch.tensor([0.4, 0.5], dtype=torch.float64))
    assert torch.allclose(m["final_d2_m"], torch.tensor([0.01, 0.3], dtype=torch.float64))
    assert m["contact_fraction"].tolist() == [0.5, 0.0]
    assert m["fraction_d2_below_last_half"].tolist() == [0.5, 0.0]  # steps 3-4: 0.06 and 0.01
    assert torch.allclose(m["mean_d2_last_half_m"], torch.tensor([0.035, 0.3], dtype=torch.float64))
    # 4 steps are shorter than the 10-step window of the net speed: no value
    assert m["block_net_speed_m_per_step"].isnan().all()


def test_the_block_net_speed_averages_the_dither_out():
    steps = 40
    t = torch.arange(steps + 1, dtype=torch.float64)
    block = torch.zeros(2, steps + 1, 3, dtype=torch.float64)
    block[0, :, 0] = 0.003 * t  # 3 mm per step, straight
    block[1, :, 0] = 0.01 * (t % 2)  # back and forth by 1 cm every step: a fast dither, no net motion
    trace = {
        D2_KEY: torch.ones(2, steps, 1),
        GRIP_KEY: torch.zeros(2, steps + 1, 3),
        CONTACT_KEY: torch.ones(2, steps, 1, dtype=torch.bool),
        BLOCK_KEY: block,
    }
    speed = push_metrics(trace)["block_net_speed_m_per_step"]
    assert speed[0].item() == pytest.approx(0.003) and speed[1].item() == pytest.approx(0.0)


def test_esdrl_hands_over_to_es_exactly_while_in_contact_and_is_reproducible():
    cfg = compose_cfg(["experiment.episodes=3", "experiment.steps=60"])
    settings = validate(cfg)
    actor = rl_actor(cfg, settings, ROOT)
    trace = rollout(settings, "esdrl", actor)
    beta, contact = trace[keys.BETA][..., 0], trace[CONTACT_KEY][..., 0]
    # beta at step t is decided from c_t, the contact flag of the state the step starts from (eq. fetch_switch)
    assert torch.equal(beta[:, 0], torch.ones(3))
    assert torch.equal(beta[:, 1:], 1.0 - contact[:, :-1].float())
    grip = trace[GRIP_KEY]  # from the reset on: the gripper starts where FetchPush puts it, in every episode
    assert grip.shape == (3, 61, 3) and trace[CONTACT_KEY].shape == (3, 60, 1)
    assert torch.allclose(grip[:, 0], grip[:1, 0].expand(3, 3)) and not torch.allclose(grip[:, 0], grip[:, 1])
    again = rollout(settings, "esdrl", actor)
    assert all(torch.equal(trace[k], again[k]) for k in trace)
    # the goal circles the table-top centre with radius 0.10 m
    radius = torch.linalg.vector_norm(trace[GOAL_KEY][..., :2] - torch.tensor([1.30, 0.75]), dim=-1)
    assert torch.allclose(radius, torch.full_like(radius, 0.10), atol=1e-4)


def test_moving_goal_smoke_writes_metrics_and_figures(tmp_path):
    cfg = compose_cfg(["experiment.episodes=2", "experiment.steps=40"])
    result = run_experiment(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["metrics"] == json.loads(json.dumps(result["metrics"]))
    hybrids = {"esdrl", "esdrl_latch", "esdrl_residual", "esdrl_residual_dither", "esdrl_progress", "esdrl_fallback"}
    assert set(saved["metrics"]) == {"rl", "es", *hybrids, "zero_action", "pusher"}
    for name, stats in saved["metrics"].items():
        assert set(stats) == {
            "fraction_d2_below",
            "fraction_d2_below_last_half",
            "mean_d2_last_half_m",
            "steps_to_d2_below",
            "steps_to_pushed_d2_below",
            "path_length_m",
            "final_d2_m",
            "contact_fraction",
            "block_net_speed_m_per_step",
        }
        assert stats["final_d2_m"]["n"] == 2 and stats["final_d2_m"]["ci95"] is not None
        assert (stats["path_length_m"]["mean"] > 0.05) == (name != "zero_action")  # a = 0: the gripper holds
    assert set(saved["paired_vs_zero_action"]) == {"rl", "es", *hybrids}
    assert set(saved["paired_vs_parts"]) == hybrids and set(saved["paired_vs_parts"]["esdrl"]) == {"rl", "es"}
    assert "centred on the table's middle" in saved["goal"] and saved["tuning_seed"] == 1
    diff = saved["paired_vs_zero_action"]["es"]["final_d2_m"]["mean"]
    per = saved["per_episode"]
    expected = sum(a - b for a, b in zip(per["es"]["final_d2_m"], per["zero_action"]["final_d2_m"])) / 2
    assert diff == pytest.approx(expected)
    for png in ("fetch_moving_goal.png", "fetch_moving_goal_d2.png", "fetch_moving_goal_beta.png"):
        assert (tmp_path / "figures" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_tuning_episodes_are_refused_unless_tuning():
    from esdrl.config import ConfigError

    with pytest.raises(ConfigError, match="experiment.seed=1 is invalid.*tuning_seed = 1, the episodes"):
        validate(compose_cfg(["experiment.seed=1"]))


def test_the_residual_hybrid_adds_es_to_rl_only_in_contact_and_the_progress_one_waits_for_a_stall():
    cfg = compose_cfg(["experiment.episodes=2", "experiment.steps=50"])
    settings = validate(cfg)
    actor = rl_actor(cfg, settings, ROOT)
    residual = rollout(settings, "esdrl_residual", actor)
    beta = residual[keys.BETA][..., 0]
    assert bool((beta == 0).any()) and bool((beta == 1).any())  # it touched the block, and not all the time
    progress = rollout(settings, "esdrl_progress", actor)
    assert torch.equal(progress[keys.BETA][:, :40, 0], torch.ones(2, 40))  # RL through the first window


def test_rollouts_in_two_processes_equal_those_in_one_bit_for_bit():
    cfg = compose_cfg(["experiment.episodes=2", "experiment.steps=20"])
    settings = validate(cfg)
    actor = rl_actor(cfg, settings, ROOT)
    jobs = {name: (settings, name) for name in ("rl", "esdrl_residual", "zero_action")}
    alone, side_by_side = (run_rollouts(jobs, actor, workers, progress=False) for workers in (1, 2))
    assert list(side_by_side) == list(jobs)
    assert all(torch.equal(alone[n][k], side_by_side[n][k]) for n in jobs for k in alone[n])


def test_the_fallback_hybrid_is_rl_until_the_block_is_lost():
    cfg = compose_cfg(["experiment.episodes=2", "experiment.steps=60"])
    settings = validate(cfg)
    actor = rl_actor(cfg, settings, ROOT)
    rl, fallback = (rollout(settings, name, actor) for name in ("rl", "esdrl_fallback"))
    d2 = rl[D2_KEY][..., 0]
    # the actor keeps the block within 15 cm or brings it closer over every 40 steps here: the fallback never fires
    assert bool((fallback[keys.BETA] == 1).all()) and torch.equal(fallback[D2_KEY][..., 0], d2)


def test_a_negative_worker_count_is_refused_naming_the_key():
    from esdrl.config import ConfigError

    with pytest.raises(ConfigError, match=r"experiment.workers=-1 is invalid.*allowed: an integer ≥ 0"):
        validate(compose_cfg(["experiment.workers=-1"]))


def test_the_preflight_loads_the_actor_and_refuses_one_of_another_plant_naming_the_file(tmp_path):
    from esdrl.experiments.fetch_moving_goal import preflight
    from esdrl.training.policies import ActorFileError

    lebt_actor = ROOT / "checkpoints" / "lebt" / "actor.pt"
    cfg = compose_cfg([f"experiment.actor={lebt_actor}"])
    with pytest.raises(ActorFileError, match=r"lebt/actor.pt' (does not fit this study's plant|is not an actor)"):
        preflight(cfg, validate(cfg))
    damaged = tmp_path / "actor.pt"
    damaged.write_bytes((ROOT / "checkpoints" / "fetch" / "actor.pt").read_bytes()[:-100])
    cfg = compose_cfg([f"experiment.actor={damaged}"])
    with pytest.raises(ActorFileError, match=r"actor.pt' cannot be read"):
        preflight(cfg, validate(cfg))


def test_a_retrained_actor_comes_from_the_studys_own_training_settings(tmp_path):
    tiny = [
        "experiment.retrain=true",
        "logging.backend=none",
        "agent.network.width=16",
        "agent.network.depth=1",
        "buffer.size=2000",
        "experiment.training.demos.episodes=1",
        "experiment.training.train.total_frames=100",
        "experiment.training.train.frames_per_batch=50",
        "experiment.training.train.init_random_frames=50",
        "experiment.training.train.updates_per_batch=2",
        "experiment.training.select.every=0",
        "experiment.training.eval.episodes=1",
    ]
    cfg = compose_cfg(tiny)
    settings = validate(cfg)
    actor = rl_actor(cfg, settings, tmp_path)
    assert (tmp_path / "train" / "checkpoints").is_dir()
    td = make_fetch_plant(settings.plant, 1, 0, max_steps=5, num_workers=1).reset()
    assert torch.isfinite(actor(td).get("action_rl")).all()
