"""Start-up cost of the CLI against importing torch, measured in the same run.

Every sweep job pays the CLI's start-up, and ``esdrl --help`` / ``esdrl --cfg job`` should not cost more than
importing torch does. Runs ``python -c 'import torch'``, ``esdrl --help`` and ``esdrl --cfg job`` in turn
(interleaved rounds after a warm-up, so a drift in the machine's speed hits all three), and prints each one's
median wall and CPU seconds and the median of the per-round ratios to the torch import.

    python scripts/bench_startup.py [--rounds 7]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ESDRL = str(Path(sys.executable).parent / "esdrl")
COMMANDS = {
    "import torch": [sys.executable, "-c", "import torch"],
    "esdrl --help": [ESDRL, "--help"],
    "esdrl --cfg job": [ESDRL, "--cfg", "job", "experiment=lebt_robustness"],
}


def timed(command: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one run of ``command`` (its output discarded; a failure raises)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        command,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    for command in COMMANDS.values():  # warm-up: file caches, bytecode
        timed(command)
    runs = {name: [] for name in COMMANDS}
    for _ in range(args.rounds):
        for name, command in COMMANDS.items():
            runs[name].append(timed(command))
    load = os.getloadavg()[0]
    print(f"{args.rounds} interleaved rounds, load average {load:.2f} on {os.cpu_count()} CPUs")
    base = runs["import torch"]
    print(f"{'command':<18} {'wall s':>8} {'cpu s':>8} {'wall / import torch':>20}")
    for name, values in runs.items():
        ratio = statistics.median(w / b[0] for (w, _), b in zip(values, base))
        print(
            f"{name:<18} {statistics.median(w for w, _ in values):>8.2f} "
            f"{statistics.median(c for _, c in values):>8.2f} {ratio:>20.2f}"
        )


if __name__ == "__main__":
    main()
