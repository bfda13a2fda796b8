"""The LEBT robustness study's rollouts on the tensordict path and fused, beside the KV kernel inside them: wall time
of each, their ratios, the largest relative difference of the recorded numbers.

The rollouts are the study's own: ``lebt_robustness.run_controller`` builds each controller's env and policy (the
hold baseline and every controller of ``experiment.controllers``, the shipped actor) and calls its rollout
(``closed_loop``), which this script replaces by ``run_closed_loop`` and then by ``fused_closed_loop``, timing each
call and the time spent inside the KV kernel (``solve_kv``, as ``scripts/bench_main_job.py`` measures it) during it.
``--repeats R`` alternates the two R times (the minimum of each is the figure least disturbed by other load on the
machine).

    .venv/bin/python scripts/bench_fused_lebt.py                   # the study's 20 beams × 500 steps
    .venv/bin/python scripts/bench_fused_lebt.py --steps 100 --repeats 3
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

import esdrl.cli  # noqa: F401  (the config resolvers and schemas)
from esdrl.config import validate
from esdrl.experiments import lebt_robustness
from esdrl.fused.lebt import fused_closed_loop
from esdrl.harness.evaluation import run_closed_loop
from esdrl.plants.lebt import env as lebt_env
from esdrl.resources import CONF_DIR

ROLLOUT = "closed_loop"  # the name lebt_robustness.run_controller calls its rollout by
BITS = {torch.float32: torch.int32, torch.float64: torch.int64}


def study(steps: int | None):
    overrides = ["experiment=lebt_robustness", "progress=false"]
    if steps is not None:  # the plateau and windows inside the shorter run (the rollouts do not read them)
        overrides += [f"experiment.steps={steps}", f"experiment.plateau=[0,{steps}]"]
        overrides.append(f"experiment.windows=[[0,{steps}]]")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    return cfg, validate(cfg)


def timed_rollouts(cfg, settings, actor, rollout) -> tuple[float, float, dict]:
    """Every controller's rollout by ``rollout``: (rollout wall s, of which inside the KV kernel s, the traces by
    controller)."""
    spent, kernel, traces = [0.0], [0.0], {}
    solve_kv = lebt_env.solve_kv

    def timed_kernel(*args, **kwargs):
        start = time.perf_counter()
        try:
            return solve_kv(*args, **kwargs)
        finally:
            kernel[0] += time.perf_counter() - start

    def run(env, policy, steps, record, progress=True, desc="rollout", policies=()):
        extra = {"policies": policies} if rollout is fused_closed_loop else {}
        start = time.perf_counter()
        out = rollout(env, policy, steps, record, progress=progress, desc=desc, **extra)
        spent[0] += time.perf_counter() - start
        return out

    if not hasattr(lebt_robustness, ROLLOUT):
        raise SystemExit(f"lebt_robustness no longer calls its rollout {ROLLOUT}: update this script")
    original = getattr(lebt_robustness, ROLLOUT)
    setattr(lebt_robustness, ROLLOUT, run)
    lebt_env.solve_kv = timed_kernel
    try:
        exp = settings.experiment
        for name in [lebt_robustness.HOLD, *exp.controllers]:
            uses_rl = name != lebt_robustness.HOLD and settings.controller.supervisors[name].uses_rl
            traces[name] = lebt_robustness.run_controller(cfg, settings, name, actor if uses_rl else None)
    finally:
        setattr(lebt_robustness, ROLLOUT, original)
        lebt_env.solve_kv = solve_kv
    return spent[0], kernel[0], traces


def max_rel_diff(got: dict, want: dict) -> tuple[float, bool]:
    """The largest |got − want| / |want| over every recorded value of every controller (0 where both are equal,
    NaN included), and whether every value has the same bits."""
    worst, same = 0.0, True
    for name, trace in want.items():
        for key, value in trace.items():
            bits = BITS.get(value.dtype)
            mine = got[name][key]
            same &= bool(torch.equal(mine.view(bits), value.view(bits)) if bits else torch.equal(mine, value))
            a, b = mine.double(), value.double()
            rel = torch.where((a == b) | (a.isnan() & b.isnan()), 0.0, (a - b).abs() / b.abs())
            worst = max(worst, float(rel.max()))
    return worst, same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=None, help="control steps (default: the study's, 500)")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg, settings = study(args.steps)
    actor = lebt_robustness.rl_actor(cfg, Path("."), settings)
    timed_rollouts(cfg, settings, actor, fused_closed_loop)  # warm-up: the kernel's compiled functions load
    rows = []
    for _ in range(args.repeats):
        td_s, td_kernel, want = timed_rollouts(cfg, settings, actor, run_closed_loop)
        fused_s, fused_kernel, got = timed_rollouts(cfg, settings, actor, fused_closed_loop)
        rows.append((td_s, fused_s, td_kernel, fused_kernel))
    worst, same = max_rel_diff(got, want)
    exp = settings.experiment
    print(
        f"LEBT robustness rollouts: {lebt_robustness.HOLD} and {', '.join(exp.controllers)}, {exp.beams} beams × "
        f"{exp.steps} steps each, torch threads 1"
    )
    for i, (td_s, fused_s, td_kernel, fused_kernel) in enumerate(rows):
        print(
            f"  run {i + 1}: TD path {td_s:.2f} s (kernel {td_kernel:.2f} s, ×{td_s / td_kernel:.2f}), fused "
            f"{fused_s:.2f} s (kernel {fused_kernel:.2f} s, ×{fused_s / fused_kernel:.2f}), TD / fused "
            f"{td_s / fused_s:.2f}"
        )
    best = [min(r[i] for r in rows) for i in range(2)]
    ratios = [min(r[i] / r[i + 2] for r in rows) for i in range(2)]  # each path against the kernel inside it
    print(
        f"minimum of {len(rows)}: TD path {best[0]:.2f} s (×{ratios[0]:.2f} its kernel), fused {best[1]:.2f} s "
        f"(×{ratios[1]:.2f} its kernel), TD / fused {best[0] / best[1]:.2f}"
    )
    print(f"max relative difference over every recorded key of every controller: {worst:.3g} (bit-identical: {same})")


if __name__ == "__main__":
    main()
