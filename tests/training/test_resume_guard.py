import pytest
from hydra import compose, initialize_config_dir

import esdrl.cli  # noqa: F401  (registers schemas and resolvers)
from esdrl.cli import CONF_DIR
from esdrl.training import checkpoint
from esdrl.training.resume_guard import changed_keys, check_resume_config, config_snapshot


def composed(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=["experiment=scalar_tv", *overrides])


def test_the_snapshot_survives_a_weights_only_checkpoint(tmp_path):
    snap = config_snapshot(composed())
    path = checkpoint.save_atomic({"config": snap}, tmp_path / "last.pt")
    assert checkpoint.load(path)["config"] == snap
    assert snap["controller"]["es"]["dt"] == snap["plant"]["dt"]  # interpolations resolved


def test_changed_learning_rate_and_width_are_refused_by_key():
    stored = config_snapshot(composed())
    current = composed("agent.actor_lr=0.5", "agent.network.width=32")
    with pytest.raises(ValueError, match=r"agent\.actor_lr: 0\.0001 -> 0\.5; agent\.network\.width: 64 -> 32"):
        check_resume_config(stored, current, "run/checkpoints/last.pt")


def test_the_allow_list_may_change():
    stored = config_snapshot(composed())
    current = composed("experiment.train.total_frames=9000", "progress=false", "logging=wandb", "threads=2")
    check_resume_config(stored, current, "last.pt")
    assert changed_keys(stored, config_snapshot(current), may_change=()) == [
        "experiment.train.progress",
        "experiment.train.total_frames",
        "logging.backend",
        "progress",
        "threads",
    ]


def test_an_added_or_removed_key_counts_and_a_checkpoint_without_config_is_refused():
    assert changed_keys({"a": {"b": 1}}, {"a": {"b": 1, "c": 2}}) == ["a.c"]
    assert changed_keys({"a": {}}, {"a": {"x": 1}}) == ["a", "a.x"]
    with pytest.raises(ValueError, match="stores no config"):
        check_resume_config(None, {"a": 1}, "last.pt")


def test_a_refused_resume_is_a_user_error_the_cli_prints_as_one_line():
    from esdrl.errors import UserError
    from esdrl.training.resume_guard import ResumeRefused, check_resume_config

    with pytest.raises(ResumeRefused) as err:
        check_resume_config(None, {"agent": {"actor_lr": 1.0}}, "last.pt")
    assert isinstance(err.value, UserError) and isinstance(err.value, ValueError)
