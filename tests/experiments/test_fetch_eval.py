import json
from pathlib import Path

from hydra import compose, initialize_config_dir

from esdrl.cli import run_experiment

ROOT = Path(__file__).resolve().parents[2]


def test_scores_the_shipped_actor_beside_the_zero_action_policy(tmp_path):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=["experiment=fetch_eval", "progress=false", "experiment.episodes=3", "experiment.steps=8"],
        )
    result = run_experiment(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["metrics"] == result["metrics"]
    for policy in ("actor", "zero_action"):
        assert saved["metrics"][policy]["episodes"] == 3 and saved["metrics"][policy]["steps"] == 8
    assert saved["metrics"]["zero_action"]["reach_rate"] == 0.0
    assert saved["actor"] == str(ROOT / "checkpoints" / "fetch" / "actor.pt")
