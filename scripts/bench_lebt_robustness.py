"""Wall time of the LEBT robustness study at 20 beams beside 5, and what the predictive supervisor costs in KV solves.

Runs the study (every controller of conf/experiment/lebt_robustness.yaml, the hold baseline, 500 steps) in this
process at each beam count, one after the other, and prints per run the wall time (start-up and figure included,
actor loading excluded) and per controller the KV solves per env and step, split into solves that store the
trajectory (the plant's step, the observation of a kept setting after a failure) and predictions (no trajectory:
the supervisor's solve of u_RL, the recovery's candidates after a failed ES step).

    python scripts/bench_lebt_robustness.py              # 5 and 20 beams
    python scripts/bench_lebt_robustness.py --beams 20   # one size
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path
from tempfile import TemporaryDirectory

import torch
from hydra import compose, initialize_config_dir

import esdrl.cli  # noqa: F401  (registers the config schemas)
from esdrl.config import CONF_DIR, validate
from esdrl.experiments import lebt_robustness
from esdrl.plants.lebt.env import LEBTEnv

torch.set_num_threads(1)


class SolveCounter:
    """Counts the env rows LEBTEnv.solve integrates, by whether they store the trajectory (a plant step) or not
    (a prediction), while installed."""

    def __init__(self):
        self.rows = Counter()
        self._solve = LEBTEnv.solve

    def __enter__(self):
        counter, original = self, self._solve

        def counted(env, setting, init, shift, store=True):
            counter.rows["stored" if store else "predicted"] += int(setting.shape[0])
            return original(env, setting, init, shift, store)

        LEBTEnv.solve = counted
        return self

    def __exit__(self, *exc):
        LEBTEnv.solve = self._solve


def study_config(beams: int):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "experiment=lebt_robustness",
                f"experiment.beams={beams}",
                "progress=false",
                "logging.backend=none",
            ],
        )
    return cfg, validate(cfg)


def solves_per_step(beams: int) -> dict[str, tuple[float, float]]:
    """Per controller: (stored, predicted) KV solves per env and step over the whole schedule."""
    cfg, settings = study_config(beams)
    actor = lebt_robustness.load_actor(cfg.experiment.actor)
    out = {}
    for name in [lebt_robustness.HOLD, *cfg.experiment.controllers]:
        uses_rl = name != lebt_robustness.HOLD and settings.controller.supervisors[name].uses_rl
        with SolveCounter() as counter:
            lebt_robustness.run_controller(cfg, settings, name, actor if uses_rl else None)
        env_steps = beams * int(cfg.experiment.steps)
        out[name] = (counter.rows["stored"] / env_steps, counter.rows["predicted"] / env_steps)
    return out


def study_seconds(beams: int) -> float:
    cfg, settings = study_config(beams)
    with TemporaryDirectory() as run_dir:
        start = time.perf_counter()
        lebt_robustness.run(cfg, Path(run_dir), settings)
        return time.perf_counter() - start


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beams", type=int, nargs="+", default=[5, 20])
    args = parser.parse_args(argv)
    study_seconds(2)  # compile and warm the kernels once, outside the timings
    times = {beams: study_seconds(beams) for beams in args.beams}
    for beams, seconds in times.items():
        print(f"lebt_robustness, {beams} beams × 500 steps, every controller: {seconds:.1f} s")
    if len(times) > 1:
        small, large = min(times), max(times)
        print(f"ratio {large} / {small} beams: {times[large] / times[small]:.2f} (beams ratio {large / small:g})")
    beams = max(args.beams)
    print(
        f"KV solves per env and step at {beams} beams (stored = plant steps and kept-setting observations; "
        "predicted = no trajectory):"
    )
    for name, (stored, predicted) in solves_per_step(beams).items():
        print(f"  {name:15s} stored {stored:.3f}  predicted {predicted:.3f}")


if __name__ == "__main__":
    main()
