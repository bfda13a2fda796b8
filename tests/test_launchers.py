"""The launcher presets in conf/hydra/launcher/: composed here, and (slow suite) a real two-job sweep through each
launcher whose plugin is installed — joblib, submitit's local pool, Slurm through stand-in sbatch/srun/sacct
that run the submitted array on this machine, and Ray on a local cluster."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from esdrl.cli import CONF_DIR

SCRIPT = Path(sys.executable).parent / "esdrl"
PLUGINS = {
    "esdrl_joblib": "hydra_plugins.hydra_joblib_launcher",
    "esdrl_submitit_local": "hydra_plugins.hydra_submitit_launcher",
    "esdrl_slurm": "hydra_plugins.hydra_submitit_launcher",
    "esdrl_ray": "hydra_plugins.hydra_ray_launcher",
}


def launcher_cfg(preset, *overrides):
    pytest.importorskip(PLUGINS[preset])
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config", overrides=[f"hydra/launcher={preset}", *overrides], return_hydra_config=True
        )
    return OmegaConf.to_container(cfg.hydra.launcher, resolve=False), cfg


def test_the_slurm_preset_composes_with_the_cluster_settings_from_config():
    launcher, cfg = launcher_cfg(
        "esdrl_slurm", "hydra.launcher.partition=cpu", "threads=4", "hydra.launcher.timeout_min=240"
    )
    assert launcher["_target_"].endswith("submitit_launcher.SlurmLauncher")
    assert (launcher["partition"], launcher["timeout_min"], launcher["mem_gb"]) == ("cpu", 240, 8)
    assert cfg.hydra.launcher.cpus_per_task == 4 and launcher["gpus_per_node"] == 0


def test_the_local_presets_take_their_cpus_from_threads():
    local, cfg = launcher_cfg("esdrl_submitit_local", "threads=2")
    assert local["_target_"].endswith("LocalLauncher") and cfg.hydra.launcher.cpus_per_task == 2
    joblib, _ = launcher_cfg("esdrl_joblib", "hydra.launcher.n_jobs=3")
    assert joblib["_target_"].endswith("JoblibLauncher") and joblib["n_jobs"] == 3


def test_the_ray_preset_starts_a_local_cluster_unless_given_an_address():
    ray, cfg = launcher_cfg("esdrl_ray", "threads=2")
    assert ray["ray"]["init"]["address"] is None and cfg.hydra.launcher.ray.remote.num_cpus == 2


def sweep(tmp_path, *launcher, env=None, timeout=600):
    """A two-job ``esdrl -m`` (the KV solution at 0.9 and 1.1 x the nominal gradients); the job folders' metrics."""
    sweep_dir = tmp_path / "sweep"
    command = [
        str(SCRIPT),
        "-m",
        *launcher,
        "experiment=lebt_kv",
        "experiment.scale=0.9,1.1",
        "progress=false",
        f"hydra.sweep.dir={sweep_dir}",
    ]
    out = subprocess.run(
        command,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "OMP_NUM_THREADS": "1", **(env or {})},
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    jobs = sorted(p for p in sweep_dir.iterdir() if (p / ".hydra").is_dir())
    assert [p.name.split("_")[0] for p in jobs] == ["0", "1"]
    return {p.name: json.loads((p / "metrics.json").read_text()) for p in jobs}


@pytest.fixture(scope="module")
def basic_metrics(tmp_path_factory):
    return sweep(tmp_path_factory.mktemp("basic"), "hydra/launcher=basic")


def stand_in_slurm(bin_dir: Path) -> Path:
    """sbatch answers at once and runs the array's tasks in the background, one after another, once submitit has
    put each task's pickle in place, with the SLURM_* variables a cluster sets (a copy of the script stays in
    ``bin_dir``); srun runs its command; sacct reports a task RUNNING until it has exited, then COMPLETED."""
    bin_dir.mkdir()
    scripts = {
        "sbatch": """#!/bin/bash
bin=$(dirname "$0"); cp "$1" "$bin/submitted.sh"
range=$(sed -n 's/^#SBATCH --array=\\([0-9]*-[0-9]*\\).*/\\1/p' "$1")
folder=$(sed -n 's/.*submitit.core._submit //p' "$1")
(for i in $(seq ${range%-*} ${range#*-}); do
  until [ -e "${folder//%j/4242_$i}/4242_${i}_submitted.pkl" ]; do sleep 0.2; done
  SLURM_JOB_ID=$((4242 + i)) SLURM_ARRAY_JOB_ID=4242 SLURM_ARRAY_TASK_ID=$i SLURM_NTASKS=1 SLURM_JOB_NUM_NODES=1 \\
  SLURM_NODEID=0 SLURM_JOB_NODELIST=localhost SLURM_PROCID=0 SLURM_LOCALID=0 bash "$1"
  touch "$bin/done_$i"
done) >"$bin/array.log" 2>&1 </dev/null &
echo "Submitted batch job 4242"
""",
        "srun": """#!/bin/bash
while [[ "$1" == --* ]]; do case "$1" in --output|--error) shift 2;; *) shift;; esac; done
exec "$@"
""",
        "sacct": """#!/bin/bash
echo "JobID|State|NodeList"
for i in 0 1; do
  state=RUNNING; [ -e "$(dirname "$0")/done_$i" ] && state=COMPLETED
  echo "4242_$i|$state|localhost"
done
""",
    }
    for name, text in scripts.items():
        (bin_dir / name).write_text(text)
        (bin_dir / name).chmod(0o755)
    return bin_dir


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["esdrl_joblib", "esdrl_submitit_local"])
def test_a_two_job_sweep_runs_through_the_local_launchers(tmp_path, preset, basic_metrics):
    pytest.importorskip(PLUGINS[preset])
    assert (
        sweep(
            tmp_path,
            f"hydra/launcher={preset}",
            "hydra.launcher.n_jobs=2" if preset == "esdrl_joblib" else "hydra.launcher.timeout_min=10",
        )
        == basic_metrics
    )
    assert len({m["x_peak_mm"] for m in basic_metrics.values()}) == 2


@pytest.mark.slow
def test_the_slurm_submission_carries_the_config_and_its_array_runs(tmp_path, basic_metrics):
    pytest.importorskip(PLUGINS["esdrl_slurm"])
    bin_dir = stand_in_slurm(tmp_path / "bin")
    metrics = sweep(
        tmp_path,
        "hydra/launcher=esdrl_slurm",
        "hydra.launcher.partition=debugq",
        "threads=1",
        env={"PATH": f"{bin_dir}:{os.environ['PATH']}"},
    )
    assert metrics == basic_metrics
    submitted = (bin_dir / "submitted.sh").read_text()
    # the array runs at most array_parallelism tasks at once, and no more than it has
    for flag in (
        "--partition=debugq",
        "--cpus-per-task=1",
        "--time=120",
        "--mem=8GB",
        "--array=0-1%2",
        "--gpus-per-node=0",
    ):
        assert f"#SBATCH {flag}\n" in submitted, submitted


@pytest.mark.slow
def test_a_two_job_sweep_runs_on_a_local_ray_cluster(tmp_path, basic_metrics):
    pytest.importorskip(PLUGINS["esdrl_ray"])
    assert sweep(tmp_path, "hydra/launcher=esdrl_ray", env={"RAY_USAGE_STATS_ENABLED": "0"}) == basic_metrics
