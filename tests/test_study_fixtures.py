"""Every study on tiny settings writes the same ``metrics.json`` as the committed fixture, number for number: a
refactor that changes a study's behaviour fails here. ``ESDRL_WRITE_FIXTURES=1`` rewrites the fixtures (only for a
change of behaviour that is meant, said in the commit)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from esdrl.cli import run_experiment
from esdrl.config import CONF_DIR
from esdrl.resources import PACKAGE_ROOT

FIXTURES = Path(__file__).parent / "fixtures" / "metrics"
WRITE = os.environ.get("ESDRL_WRITE_FIXTURES") == "1"
COMMON = ["progress=false", "logging.backend=none"]

TINY = {
    "scalar_tv": ["experiment.seeds=[0,1]", "experiment.horizon_s=0.3"],
    "lebt_kv": [],
    "lebt_eval": [
        "experiment.beams=2",
        "experiment.generations=3",
        "experiment.lam=4",
        "experiment.closed_loop_steps=2",
    ],
    "lebt_train": [
        "agent.batch_size=4",
        "agent.network.width=8",
        "buffer.size=200",
        "experiment.train_envs=2",
        "experiment.episode_steps=2",
        "experiment.stats_beams=8",
        "experiment.train.frames_per_batch=4",
        "experiment.train.updates_per_batch=1",
        "experiment.train.total_frames=16",
        "experiment.curriculum.groups=[[0,1,2,3,4,5,6,7,8,9,10],[11,12,13,14,15,16,17,18,19,20,21]]",
        "experiment.curriculum.budgets.I={min_episodes:2,max_episodes:4}",
        "experiment.curriculum.budgets.II={min_episodes:2,max_episodes:4}",
        "experiment.curriculum.saturation.window=1",
        "experiment.eval.beams=2",
        "experiment.eval.generations=3",
        "experiment.eval.lam=4",
    ],
    "fetch_train": [
        "agent.network.width=16",
        "agent.network.depth=1",
        "buffer.size=2000",
        "experiment.demos.episodes=2",
        "experiment.train.total_frames=200",
        "experiment.train.frames_per_batch=50",
        "experiment.train.init_random_frames=100",
        "experiment.train.updates_per_batch=4",
        "experiment.train.checkpoint_every=100",
        "experiment.select.every=100",
        "experiment.select.episodes=2",
        "experiment.select.steps=10",
        "experiment.eval.episodes=2",
        "experiment.eval.steps=10",
    ],
    "lebt_robustness": [
        "experiment.beams=2",
        "experiment.steps=12",
        "experiment.plateau=[4,8]",
        "experiment.windows=[[0,4],[4,8],[8,12]]",
    ],
    "fetch_eval": ["experiment.episodes=2", "experiment.steps=8"],
    "gym_drift": ["experiment.episodes=2", "experiment.steps=10"],
    "fetch_moving_goal": ["experiment.episodes=2", "experiment.steps=12"],
    "fetch_goal_map": [
        "experiment.episodes=2",
        "experiment.steps=12",
        "experiment.radii=[0.1]",
        "experiment.periods=[50]",
        "experiment.controllers=[rl,es,esdrl_fallback]",
    ],
}

VOLATILE = ("wall_time_s", "time_s", "seconds", "elapsed_s", "run_dir", "path", "commit")


def stable(value):
    """``value`` without what differs between two runs of the same settings (wall times, paths, the commit), and
    with the checkout's or the package's folder cut from the paths it names."""
    if isinstance(value, dict):
        return {k: stable(v) for k, v in value.items() if not any(k.endswith(s) for s in VOLATILE)}
    if isinstance(value, list):
        return [stable(v) for v in value]
    if isinstance(value, str):
        for root in (PACKAGE_ROOT, Path.cwd()):
            value = value.removeprefix(f"{root}/")
    return value


def study_metrics(name: str, run_dir: Path) -> dict:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"experiment={name}", *COMMON, *TINY[name]])
    run_experiment(cfg, run_dir)
    return stable(json.loads((run_dir / "metrics.json").read_text()))


@pytest.mark.parametrize("name", sorted(TINY))
def test_a_study_on_tiny_settings_writes_its_fixture(name, tmp_path):
    measured = study_metrics(name, tmp_path)
    fixture = FIXTURES / f"{name}.json"
    if WRITE:
        FIXTURES.mkdir(parents=True, exist_ok=True)
        fixture.write_text(json.dumps(measured, indent=1, sort_keys=True) + "\n")
    assert json.dumps(measured, indent=1, sort_keys=True) + "\n" == fixture.read_text()
