"""experiment=gym_drift on tiny settings: every controller and the floor on the same episodes, the paired intervals,
the figure; the feedback law; fresh episodes only; DDPG trained by the existing trainer."""

import json
import math
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict

from esdrl import keys
from esdrl.cli import run_experiment
from esdrl.config import ConfigError, validate
from esdrl.experiments.gym_drift import PendulumLaw

CONF = Path(__file__).resolve().parents[2] / "conf"
TINY = ["experiment.episodes=2", "experiment.steps=10", "progress=false", "logging.backend=none"]


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=["experiment=gym_drift", *overrides])


def test_tiny_run_writes_every_controller_and_pair(tmp_path):
    run_experiment(compose_cfg(TINY), tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert set(m["controllers"]) == {"do_nothing", "law", "drl", "es", "esdrl"}
    assert {"es - do_nothing", "esdrl - do_nothing", "esdrl - drl", "esdrl - es"} <= set(m["paired"])
    for summary in m["controllers"].values():
        assert summary["n"] == 2 and len(summary["per_episode"]) == 2 and summary["failed_fraction"] == 0.0
    pair = m["paired"]["es - do_nothing"]
    diffs = [
        a - b for a, b in zip(m["controllers"]["es"]["per_episode"], m["controllers"]["do_nothing"]["per_episode"])
    ]
    assert math.isclose(pair["mean"], sum(diffs) / 2)
    assert m["g_first_last"][0] == 10.0 and m["g_first_last"][1] > 10.0  # the drift is on
    assert (tmp_path / "figures" / "gym_drift.png").exists()


def test_the_law_pumps_energy_away_from_the_top_and_holds_near_it():
    law = PendulumLaw((0.2, 10.0, 2.0), in_key=None)
    # hanging down (φ = π), moving: E < 0, so the torque pushes along the motion
    td = law(TensorDict({keys.OBSERVATION: torch.tensor([[-1.0, 0.0, 1.0], [-1.0, 0.0, -1.0]])}, [2]))
    assert td[keys.ACTION][0, 0] > 0 > td[keys.ACTION][1, 0]
    # near the top, tilted to φ = 0.1 at rest: PD back towards φ = 0
    near = torch.tensor([[math.cos(0.1), math.sin(0.1), 0.0]])
    assert torch.allclose(law(TensorDict({keys.OBSERVATION: near}, [1]))[keys.ACTION], torch.tensor([[-1.0]]))
    tuned = PendulumLaw((0.2, 10.0, 2.0))  # θ (the gains' offsets) read from the action
    td = tuned(TensorDict({keys.OBSERVATION: near, keys.ACTION: torch.tensor([[0.0, 5.0, 0.0]])}, [1]))
    assert torch.allclose(td[keys.ACTION], torch.tensor([[-1.5]]))


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["experiment.seed=1000"], r"experiment.seed=1000 is invalid.*tuning_seed = 1000"),
        (["experiment.seed=999"], r"experiment.seed=999 is invalid.*miss the tuning episodes"),
        (["experiment.law=[magic]"], r"experiment.law=\['magic'\] is invalid"),
    ],
)
def test_fresh_episodes_only_and_bad_values_named(overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate(compose_cfg([*TINY, *overrides]))


def test_retrain_trains_ddpg_with_the_existing_trainer(tmp_path):
    cfg = compose_cfg(
        [
            *TINY,
            "experiment.retrain=true",
            "experiment.train_envs=2",
            "experiment.train.total_frames=200",
            "experiment.train.frames_per_batch=50",
            "experiment.train.init_random_frames=100",
            "experiment.train.updates_per_batch=2",
            "agent.batch_size=16",
            "experiment.controllers=[drl]",
            "experiment.law=[]",
        ]
    )
    run_experiment(cfg, tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert set(m["controllers"]) == {"do_nothing", "law", "drl"} and "drl - do_nothing" in m["paired"]
    assert (tmp_path / "train").is_dir()
