"""Wall time and peak memory of the main job (``esdrl``), and each study's cost against what its plant alone costs.

Part 1 runs the main job ``--runs`` times as a fresh process (``esdrl hydra.run.dir=<tmp>``; the first run is the
cold one) and prints, per study and for the whole job, min / median / max of the wall times it writes in
``timings.json``, and the peak memory of the job's whole process tree (the sum of the processes' proportional set
sizes, sampled every 0.2 s).

Part 2 measures, in this process and in the same run, each study's floor — the plant alone on the same work:

- FetchPush: the ``mujoco.mj_step`` calls (20 per env step) of one rollout of the moving-goal study, timed inside the
  plant, per env step, times the study's env steps (episodes × steps × rollouts), on one core and spread over the
  study's worker processes;
- LEBT: the time inside the KV kernel (``solve_kv``) while the robustness study runs here;
- the 1-D plant: its closed-form update alone (plain tensor operations) for the study's steps and batch.

and prints each study's time in the main job beside its floor, as a ratio.

    python scripts/bench_main_job.py            # 3 runs of the main job, then the floors
    python scripts/bench_main_job.py --runs 1 --keep /tmp/main   # and keep the run folder
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path
from tempfile import TemporaryDirectory

import torch
from hydra import compose, initialize_config_dir

import esdrl.cli  # noqa: F401  (registers the config schemas)
from esdrl.config import CONF_DIR, validate
from esdrl.parallel import usable_cpus, worker_count

torch.set_num_threads(1)
ESDRL = Path(sys.executable).with_name("esdrl")


def pss_bytes(pid: int) -> int:
    """Proportional set size of process ``pid`` (``/proc/<pid>/smaps_rollup``): its private memory plus its share
    of the pages it shares — forked workers share most of their parent's pages, which resident sizes would count
    once per process."""
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return 0


def tree_memory_bytes(root: int) -> int:
    """Memory of process ``root`` and all its descendants: the sum of their proportional set sizes."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            children.setdefault(int(stat.read_text().rsplit(")", 1)[1].split()[1]), []).append(int(stat.parent.name))
        except (OSError, ValueError, IndexError):
            continue
    total, stack = 0, [root]
    while stack:
        pid = stack.pop()
        total += pss_bytes(pid)
        stack.extend(children.get(pid, []))
    return total


def run_main_job(out: Path) -> tuple[dict, int]:
    """One main job into ``out``: its timings.json and the peak memory of its process tree [bytes]."""
    proc = subprocess.Popen(
        [str(ESDRL), f"hydra.run.dir={out}", "progress=false"], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT
    )
    peak = 0

    def sample():
        nonlocal peak
        while proc.poll() is None:
            peak = max(peak, tree_memory_bytes(proc.pid))
            time.sleep(0.2)

    watcher = threading.Thread(target=sample, daemon=True)
    watcher.start()
    if proc.wait() != 0:
        raise SystemExit(f"bench_main_job: the main job failed (exit {proc.returncode}); see {out}/cli.log")
    watcher.join()
    return json.loads((out / "timings.json").read_text()), peak


def compose_study(name: str, *overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"experiment={name}", "progress=false", *overrides])
    return cfg, validate(cfg)


def fetch_floor() -> dict:
    """MuJoCo's cost per env step (20 ``mj_step``), measured inside one RL rollout of the moving-goal study, and the
    study's env steps."""
    from esdrl.harness import fetch_rollouts as study
    from esdrl.plants.fetch.stepper import substep_timer

    cfg, settings = compose_study("fetch_moving_goal")
    exp = cfg.experiment
    with substep_timer() as mujoco_time:  # the substeps' mj_step (gym's set-up calls are not counted)
        start = time.perf_counter()
        study.rollout(settings, "rl", study.rl_actor(cfg, settings, Path(".")), progress=False)
        rollout_s = time.perf_counter() - start
    env_steps = int(exp.episodes) * int(exp.steps)
    rollouts = len(study.rollout_names(exp))
    return {
        "mujoco_s_per_env_step": mujoco_time["seconds"] / env_steps,
        "rollout_s_per_env_step": rollout_s / env_steps,
        "substeps_per_env_step": mujoco_time["calls"] / env_steps,
        "env_steps": env_steps * rollouts,
        "workers": worker_count(int(exp.workers), rollouts),
    }


def lebt_floor() -> dict:
    """The time inside the KV kernel while the LEBT robustness study runs in this process, and the study's time.
    Every solve goes through the plant's ``solve`` (the fused rollout's, ``esdrl.fused.lebt``, too), which calls
    the kernel by the name patched here."""
    from esdrl.experiments import lebt_robustness
    from esdrl.plants.lebt import env as lebt_env

    cfg, settings = compose_study("lebt_robustness", "logging.backend=none")
    spent, original = [0.0], lebt_env.solve_kv

    def timed(*args, **kwargs):
        start = time.perf_counter()
        result = original(*args, **kwargs)
        spent[0] += time.perf_counter() - start
        return result

    lebt_env.solve_kv = timed
    try:
        with TemporaryDirectory() as tmp:
            start = time.perf_counter()
            lebt_robustness.run(cfg, Path(tmp), settings)
            study_s = time.perf_counter() - start
    finally:
        lebt_env.solve_kv = original
    return {"kernel_s": spent[0], "study_here_s": study_s}


def scalar_floor() -> dict:
    """The 1-D plant's closed-form update alone for the scalar study's steps and batch (plain tensor operations)."""
    from esdrl.plants.scalar import ScalarTVEnv

    cfg, _ = compose_study("scalar_tv")
    exp = cfg.experiment
    batch = len(exp.seeds) * len(exp.f_values) * len(exp.controllers)
    steps = int(round(exp.horizon_s / cfg.plant.dt))
    plant = ScalarTVEnv(a=cfg.plant.a, b0=cfg.plant.b0, dt=cfg.plant.dt, batch_size=batch)
    x = torch.full((batch, 1), 0.1, dtype=torch.float64)
    b, u = torch.ones(batch, 1, dtype=torch.float64), torch.zeros(batch, 1, dtype=torch.float64)
    start = time.perf_counter()
    for _ in range(steps):
        x = plant.propagate(x, b, u)
    return {"update_s": time.perf_counter() - start, "steps": steps, "batch": batch}


def spread(values: list[float]) -> str:
    return f"{min(values):7.1f} {statistics.median(values):7.1f} {max(values):7.1f}"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--runs", type=int, default=3, help="main-job runs (the first is the cold one; 0: the floors only)"
    )
    parser.add_argument("--keep", type=Path, default=None, help="keep the runs' folders here (run0, run1, ...)")
    args = parser.parse_args(argv)
    print(f"bench_main_job: {usable_cpus()} usable CPUs; {args.runs} runs of `esdrl`")
    runs, peaks = [], []
    with TemporaryDirectory() as tmp:
        for i in range(args.runs):
            timings, peak = run_main_job((args.keep or Path(tmp)) / f"run{i}")
            runs.append(timings)
            peaks.append(peak)
            print(f"  run {i + 1}: {timings['total']:.1f} s, peak memory {peak / 2**30:.2f} GiB", flush=True)
    if runs:
        print(f"{'study':<20s} {'min':>7s} {'median':>7s} {'max':>7s}  [s, wall, in the main job]")
        for name in runs[0]:
            print(f"{name:<20s} {spread([r[name] for r in runs])}")
        print(f"peak memory of the job's processes: max {max(peaks) / 2**30:.2f} GiB")
    median = {name: statistics.median(r[name] for r in runs) for name in runs[0]} if runs else {}
    print("\nfloors, measured here now (the plant alone on the same work):")
    fetch = fetch_floor()
    mujoco_s = fetch["mujoco_s_per_env_step"] * fetch["env_steps"]
    print(
        f"  FetchPush: {fetch['env_steps']} env steps; MuJoCo {1e3 * fetch['mujoco_s_per_env_step']:.3f} ms per env "
        f"step ({fetch['substeps_per_env_step']:.0f} mj_step), a whole rollout "
        f"{1e3 * fetch['rollout_s_per_env_step']:.3f} ms per env step "
        f"(×{fetch['rollout_s_per_env_step'] / fetch['mujoco_s_per_env_step']:.2f})"
    )
    if "fetch_moving_goal" in median:
        on_workers = mujoco_s / fetch["workers"]
        print(
            f"    study {median['fetch_moving_goal']:.1f} s against MuJoCo alone {mujoco_s:.1f} s on one core, "
            f"{on_workers:.1f} s over its {fetch['workers']} workers: ×{median['fetch_moving_goal'] / on_workers:.2f}"
        )
    lebt = lebt_floor()
    in_job = median.get("lebt_robustness")
    print(
        f"  LEBT: KV kernel {lebt['kernel_s']:.1f} s of the study's {lebt['study_here_s']:.1f} s here "
        f"(×{lebt['study_here_s'] / lebt['kernel_s']:.2f})"
        + (f"; in the main job {in_job:.1f} s (×{in_job / lebt['kernel_s']:.2f})" if in_job else "")
    )
    scalar = scalar_floor()
    in_job = median.get("scalar_tv")
    print(
        f"  1-D plant: its update alone {scalar['update_s']:.2f} s for {scalar['steps']} steps of {scalar['batch']} "
        "envs" + (f"; the study {in_job:.1f} s (×{in_job / scalar['update_s']:.0f})" if in_job else "")
    )


if __name__ == "__main__":
    main()
