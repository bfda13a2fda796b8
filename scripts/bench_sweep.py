"""Wall time of one ``esdrl -m`` sweep through joblib against Hydra's basic launcher, measured in the same run.

Runs the same N-job sweep (the LEBT robustness study, all its controllers, one seed per job: ~25 s of work each
here) with
``hydra/launcher=basic`` (the jobs one after another in one process) and with ``hydra/launcher=esdrl_joblib``
(``--n-jobs`` worker processes, each paying its own start-up), in alternating rounds, and prints each one's wall
seconds and the per-round ratio joblib / basic. Needs the ``sweep`` extra (``pip install -e '.[sweep]'``).

    python scripts/bench_sweep.py --jobs 4 8 [--rounds 1]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ESDRL = str(Path(sys.executable).parent / "esdrl")


def sweep(launcher: list[str], jobs: int, out: Path) -> float:
    """Wall seconds of one sweep of ``jobs`` jobs (its output discarded; a failure raises)."""
    seeds = ",".join(str(s) for s in range(10, 10 + jobs))  # the study's default beams: 0; its tuning seed: 1
    command = [
        ESDRL,
        "-m",
        "experiment=lebt_robustness",
        f"experiment.seed={seeds}",
        "experiment.beams=2",
        "progress=false",
        "logging.backend=none",
        f"hydra.sweep.dir={out}",
        *launcher,
    ]
    start = time.perf_counter()
    subprocess.run(
        command,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, nargs="+", default=[4, 8], help="sweep sizes N")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--n-jobs", type=int, default=2, help="joblib worker processes")
    args = parser.parse_args()
    launchers = {
        "basic": ["hydra/launcher=basic"],
        "joblib": ["hydra/launcher=esdrl_joblib", f"hydra.launcher.n_jobs={args.n_jobs}"],
    }
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; joblib with {args.n_jobs} workers")
    print(f"{'N':>3} {'basic s':>9} {'joblib s':>9} {'joblib / basic':>15}")
    with tempfile.TemporaryDirectory() as scratch:
        for n in args.jobs:
            walls = {name: [] for name in launchers}
            for r in range(args.rounds):
                for name, launcher in launchers.items():
                    walls[name].append(sweep(launcher, n, Path(scratch) / f"{name}_{n}_{r}"))
            ratio = statistics.median(j / b for j, b in zip(walls["joblib"], walls["basic"]))
            print(
                f"{n:>3} {statistics.median(walls['basic']):>9.1f} {statistics.median(walls['joblib']):>9.1f} "
                f"{ratio:>15.2f}"
            )


if __name__ == "__main__":
    main()
