import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(sys.executable).parent / "esdrl"


@pytest.mark.skipif(not SCRIPT.exists(), reason="the esdrl console script is not installed beside this Python")
def test_the_console_script_finds_the_configs_from_any_folder(tmp_path):
    """The README's command (the console script of the editable install), run outside the project folder."""
    out = subprocess.run(
        [str(SCRIPT), "--cfg", "job", "experiment=fetch_train"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "name: fetch_train" in out.stdout


def hydra_cfg(overrides, job_num=0):
    """The composed config with its ``hydra`` node, as a multirun job ``job_num`` sees it."""
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    from esdrl.cli import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides, return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.job.num = job_num
    HydraConfig.instance().set_config(cfg)
    return cfg


def test_resume_progress_and_threads_leave_the_job_folder_name_alone():
    """A multirun resumed with resume=true (and other progress/threads) must find the first launch's folders."""
    first = hydra_cfg(["experiment=lebt_kv", "experiment.scale=0.9"], job_num=3)
    first_dir = first.hydra.sweep.subdir
    again = hydra_cfg(
        ["experiment=lebt_kv", "experiment.scale=0.9", "resume=true", "progress=false", "threads=2"], job_num=3
    )
    assert again.hydra.sweep.subdir == first_dir
    other = hydra_cfg(["experiment=lebt_kv", "experiment.scale=1.1"], job_num=3)
    assert other.hydra.sweep.subdir != first_dir


def test_job_folders_are_the_job_number_and_a_short_hash_of_the_overrides():
    from esdrl.cli import HASH_CHARS, short_hash

    long_value = "0." + "9" * 300  # one override alone longer than a file name may be
    cfg = hydra_cfg(["experiment=lebt_kv", f"experiment.scale={long_value}"], job_num=12)
    name = cfg.hydra.sweep.subdir
    assert name == f"12_{short_hash(cfg.hydra.job.override_dirname)}"
    assert len(name) == 3 + HASH_CHARS and len(cfg.hydra.job.override_dirname) > 255
    assert short_hash("a=1") != short_hash("a=2") and short_hash("a=1") == short_hash("a=1")


def test_a_multirun_runs_on_joblib_unless_a_launcher_is_named():
    from esdrl.cli import PARALLEL_LAUNCHER, with_default_launcher

    pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    assert with_default_launcher(["-m", "a=1,2"]) == ["-m", "a=1,2", PARALLEL_LAUNCHER]
    assert with_default_launcher(["-m", "hydra/launcher=basic"]) == ["-m", "hydra/launcher=basic"]
    assert with_default_launcher(["a=1"]) == ["a=1"]


def test_help_and_cfg_job_do_not_import_torch_or_a_study():
    """``esdrl --cfg job`` composes the config from the torch-free schemas; a study's modules load when it runs."""
    code = (
        "import sys; sys.argv = ['esdrl', '--cfg', 'job', 'experiment=lebt_robustness']\n"
        "import esdrl.cli\n"
        "try:\n    esdrl.cli.main()\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('torch', 'tensordict', 'torchrl', 'numba', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "name: lebt_robustness" in out.stdout
    assert out.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.skipif(not SCRIPT.exists(), reason="the esdrl console script is not installed beside this Python")
@pytest.mark.parametrize("debug", [False, True])
def test_a_config_error_is_one_line_naming_the_key_and_a_debug_flag_shows_the_traceback(tmp_path, debug):
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), **({"HYDRA_FULL_ERROR": "1"} if debug else {})}
    out = subprocess.run(
        [str(SCRIPT), "experiment=lebt_kv", "agent.actor_lr=inf", f"hydra.run.dir={tmp_path / 'run'}"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert out.returncode != 0
    assert "agent.actor_lr=inf is invalid; allowed: a finite number" in out.stderr
    if debug:
        assert "Traceback" in out.stderr
    else:
        assert out.returncode == 2 and out.stderr.strip().splitlines() == [
            "esdrl: error: agent.actor_lr=inf is invalid; allowed: a finite number"
        ]


def test_a_multirun_without_the_joblib_plugin_runs_on_hydras_basic_launcher(monkeypatch):
    """Without the ``sweep`` extra there is no ``hydra_plugins`` namespace at all: ``find_spec`` of the plugin
    raises, and the sweep must still start (on the basic launcher) rather than crash."""
    import importlib.util

    from esdrl.cli import with_default_launcher

    def no_namespace(name, *args):
        raise ModuleNotFoundError(f"No module named {name.split('.')[0]!r}")

    monkeypatch.setattr(importlib.util, "find_spec", no_namespace)
    assert with_default_launcher(["-m", "a=1,2"]) == ["-m", "a=1,2"]


def test_resume_on_a_study_that_trains_nothing_says_so(tmp_path, caplog):
    from hydra import compose, initialize_config_dir

    from esdrl.cli import CONF_DIR, run_experiment, trains

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["experiment=lebt_kv", "resume=true", "progress=false"])
        retrain = compose(config_name="config", overrides=["experiment=scalar_tv", "experiment.retrain=true"])
    assert not trains(cfg) and trains(retrain)
    with caplog.at_level("WARNING", logger="esdrl"):
        run_experiment(cfg, tmp_path)
    assert "resume=true: experiment=lebt_kv trains nothing" in caplog.text


def test_a_sweep_is_expanded_into_its_jobs_without_the_hydra_overrides():
    from esdrl.cli import sweep_jobs

    jobs = sweep_jobs(
        [
            "-m",
            "experiment=lebt_kv",
            "experiment.scale=0.9,1.1",
            "hydra.sweep.dir=/x",
            "hydra/launcher=basic",
            "controller.es.k=5,15",
        ]
    )
    assert len(jobs) == 4 and all("experiment=lebt_kv" in job for job in jobs)
    assert not any(o.startswith("hydra") for job in jobs for o in job)


def test_a_bad_value_in_the_last_job_of_a_sweep_stops_it_before_the_first_starts(capsys):
    from esdrl.cli import check_sweep

    check_sweep(["-m", "experiment=lebt_kv", "experiment.scale=0.9,1.1"])  # all valid: no exit
    with pytest.raises(SystemExit) as err:
        check_sweep(["-m", "experiment=lebt_kv", "experiment.scale=0.9,1.1,nan"])
    assert err.value.code == 2
    assert (
        "sweep job 2 (experiment=lebt_kv experiment.scale=nan): experiment.scale=nan is invalid; allowed: a "
        "finite number"
    ) in capsys.readouterr().err


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "experiment.seeds=[0,1]",
            "Key 'seeds' not in 'PaperExperimentConf'; allowed: set it for one study of the main "
            "job, e.g. \"experiment.overrides.scalar_tv=['experiment.seeds=[0,1]']\"",
        ),
        ("experiment=nope", "Could not find 'experiment/nope'; allowed: fetch_eval, fetch_goal_map"),
        (
            "agent.batch_size=lots",
            "Error merging override agent.batch_size=lots; Value 'lots' of type 'str' could not "
            "be converted to Integer",
        ),
        ("experiment=paper_schema", "experiment=paper_schema is invalid: it is the schema of the experiment presets"),
    ],
)
def test_an_override_that_does_not_compose_is_one_line_and_exit_code_2(override, message, capsys):
    from esdrl.cli import check_composes

    with pytest.raises(SystemExit) as err:
        check_composes([override])
    printed = capsys.readouterr().err
    assert err.value.code == 2 and printed.count("\n") == 1 and printed.startswith("esdrl: error: ")
    assert message in printed and "_schema" not in printed.replace("paper_schema", "")


def test_help_lists_every_preset_and_no_schema():
    from esdrl.cli import help_text

    text = help_text()
    assert "experiment: fetch_eval, fetch_goal_map" in text and "plant: epics, fetch, gym, lebt, scalar" in text
    assert "_schema" not in text


@pytest.mark.skipif(not SCRIPT.exists(), reason="the esdrl console script is not installed beside this Python")
def test_shell_completion_offers_presets_and_no_schema(tmp_path):
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "COMP_LINE": "esdrl experiment="}
    out = subprocess.run([str(SCRIPT), "-sc", "query=bash"], capture_output=True, text=True, env=env, timeout=120)
    words = out.stdout.split()
    assert out.returncode == 0 and "experiment=lebt_kv" in words and "experiment=paper" in words
    assert not [w for w in words if w.endswith("_schema")]
