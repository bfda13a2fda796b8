"""Hostile inputs, as a user would give them: each fails fast, as a user error the CLI prints as one line with exit
code 2 (``esdrl.errors.UserError``, or the CLI's own one-line exit), naming the key or the file, and leaving the
run folder empty."""

import shutil
import time

import pytest
import torch
from hydra import compose, initialize_config_dir

from esdrl.cli import check_composes, check_sweep, run_experiment
from esdrl.config import CONF_DIR
from esdrl.errors import UserError
from esdrl.provenance import write_manifest
from esdrl.resources import PACKAGE_ROOT
from esdrl.run_lock import LOCK_NAME

FAST_S = 10.0


def composed(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=["progress=false", *overrides])


def fails_as_user_error(cfg, run_dir, names: str):
    start = time.perf_counter()
    with pytest.raises(UserError) as err:
        run_experiment(cfg, run_dir)
    assert time.perf_counter() - start < FAST_S
    assert names in str(err.value) and "\n" not in str(err.value).strip()
    assert not run_dir.exists() or not any(run_dir.iterdir())  # nothing written to the run folder
    return str(err.value)


@pytest.mark.parametrize(
    "overrides, names",
    [
        (["experiment=scalar_tv", "experiment.f_values=[0.05,1000]"], "experiment.f_values"),  # at/above Nyquist
        (["experiment=scalar_tv", "experiment.train_f=600"], "experiment.train_f"),
        (
            ["experiment=scalar_tv", "experiment.retrain=true", "experiment.train.init_random_frames=6000"],
            "experiment.train.init_random_frames",
        ),  # no gradient update would run
        (["experiment=lebt_robustness", "experiment.good_reward=5"], "experiment.good_reward"),  # R <= 1
        (["experiment=lebt_kv", "plant.weights.w_e=-1"], "plant.weights.w_e"),
        (["experiment=fetch_moving_goal", "experiment.workers=-1"], "experiment.workers"),
        (["plant=lebt"], "cannot be resolved"),  # a plant under the main job, whose studies choose theirs
        (["experiment=lebt_kv", "experiment.scale=nan"], "experiment.scale"),
    ],
)
def test_a_bad_value_fails_before_any_work_naming_the_key(tmp_path, overrides, names):
    fails_as_user_error(composed(*overrides), tmp_path / "run", names)


def test_ship_to_under_a_file_fails_before_training(tmp_path):
    (tmp_path / "a_file").write_text("x")
    cfg = composed("experiment=scalar_tv", "experiment.retrain=true", f"experiment.ship_to={tmp_path}/a_file/out")
    fails_as_user_error(cfg, tmp_path / "run", "experiment.ship_to")


def shipped_copy(tmp_path):
    """A copy of the shipped FetchPush actor and its manifest (which records the actor's SHA-256)."""
    folder = tmp_path / "fetch"
    shutil.copytree(PACKAGE_ROOT / "checkpoints" / "fetch", folder)
    return folder / "actor.pt"


def test_a_swapped_actor_fails_at_the_preflight_naming_the_file_and_its_manifest(tmp_path):
    actor = shipped_copy(tmp_path)
    state = torch.load(actor, weights_only=True)
    state["state_dict"] = {k: v + 0.01 for k, v in state["state_dict"].items()}  # another valid actor
    torch.save(state, actor)
    cfg = composed("experiment=fetch_moving_goal", f"experiment.actor={actor}", "experiment.episodes=2")
    message = fails_as_user_error(cfg, tmp_path / "run", str(actor))
    assert "does not match its manifest" in message


def test_a_truncated_actor_fails_at_the_preflight_naming_the_file(tmp_path):
    actor = shipped_copy(tmp_path)
    actor.write_bytes(actor.read_bytes()[:-200])
    write_manifest(actor.parent, {})  # its manifest agrees with the damaged bytes: the load itself must fail
    cfg = composed("experiment=fetch_moving_goal", f"experiment.actor={actor}", "experiment.episodes=2")
    assert "cannot be read" in fails_as_user_error(cfg, tmp_path / "run", str(actor))


def test_another_plants_actor_fails_at_the_preflight_naming_the_file(tmp_path):
    lebt = PACKAGE_ROOT / "checkpoints" / "lebt" / "actor.pt"
    cfg = composed("experiment=fetch_moving_goal", f"experiment.actor={lebt}", "experiment.episodes=2")
    fails_as_user_error(cfg, tmp_path / "run", str(lebt))


def test_a_run_folder_held_by_a_live_run_is_refused_naming_it(tmp_path):
    import os

    run = tmp_path / "run"
    run.mkdir()
    (run / LOCK_NAME).write_text(f"{os.getppid()} \n")  # a live process: the test runner's parent
    with pytest.raises(UserError, match=f"hydra.run.dir='{run}' is in use by process {os.getppid()}"):
        run_experiment(composed("experiment=lebt_kv"), run)
    assert sorted(p.name for p in run.iterdir()) == [LOCK_NAME]  # nothing else written; the holder's lock kept


@pytest.mark.parametrize(
    "args, names",
    [
        (["experiment.seeds=[0,1]"], "experiment.overrides.scalar_tv"),  # the main job's studies take their own seeds
        (["experiment=paper_schema"], "experiment=paper_schema is invalid"),
        (["experiment=nope"], "Could not find 'experiment/nope'"),
        (["agent.batch_size=lots"], "agent.batch_size=lots"),
        (["controller.es.k=5"], "controller.es.k=5 is invalid for the main job"),  # equal to its default: still dropped
    ],
)
def test_an_override_that_does_not_compose_is_one_line_with_exit_code_2(args, names, capsys):
    with pytest.raises(SystemExit) as err:
        check_composes(args)
    printed = capsys.readouterr().err
    assert err.value.code == 2 and names in printed and printed.count("\n") == 1


def test_a_sweep_with_a_bad_last_job_stops_before_the_first_starts(capsys):
    with pytest.raises(SystemExit) as err:
        check_sweep(["-m", "experiment=lebt_kv", "experiment.scale=0.9,nan"])
    assert err.value.code == 2 and "sweep job 1" in capsys.readouterr().err


@pytest.mark.parametrize("override", ["controller.es.k=7", "agent=ddpg_robot", "buffer.size=1000", "perturbation=none"])
def test_a_root_override_of_a_group_the_main_jobs_studies_compose_is_refused(tmp_path, override):
    message = fails_as_user_error(composed(override), tmp_path / "run", "is invalid for the main job")
    assert "experiment.overrides.<study>" in message
