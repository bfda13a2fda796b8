"""The Fig. 1 rollout on the tensordict path and fused: wall time of each, their ratio, the largest relative
difference of the recorded numbers.

The batch is the study's own: ``scalar_tv.evaluate`` builds it (controllers × seeds × f envs, the shipped actors)
and calls its rollout (``closed_loop``), which this script replaces by ``run_closed_loop`` and then by
``fused_closed_loop``, timing each call. ``--repeats R`` alternates the two R times (the minimum of each is the
figure least disturbed by other load on the machine). ``--compile`` also times ``torch.compile`` of the fused step
(its compilation included).

    .venv/bin/python scripts/bench_fused_scalar.py                  # the study's 20 000 steps
    .venv/bin/python scripts/bench_fused_scalar.py --steps 2000 --repeats 3
"""

from __future__ import annotations

import argparse
import time

import torch
from hydra import compose, initialize_config_dir

import esdrl.cli  # noqa: F401  (the config resolvers and schemas)
from esdrl import keys
from esdrl.config import validate
from esdrl.experiments import scalar_tv
from esdrl.fused import fused_closed_loop
from esdrl.fused.scalar import Leaves, fusable
from esdrl.harness.evaluation import run_closed_loop
from esdrl.plants.scalar import B_KEY, X_KEY
from esdrl.resources import CONF_DIR

ROLLOUT = "closed_loop"  # the name scalar_tv.evaluate calls its rollout by


def study(steps: int):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["experiment=scalar_tv", "progress=false"])
    cfg.experiment.horizon_s = steps * float(cfg.plant.dt)
    return cfg, validate(cfg)


def timed_evaluate(cfg, settings, actors, rollout) -> tuple[float, float, dict, int]:
    """scalar_tv.evaluate with its rollout replaced by ``rollout``: (rollout wall s, rollout CPU s of this thread,
    evaluate wall s, recorded, envs)."""
    seen = {}

    def run(env, policy, steps, record, progress=True, desc="rollout"):
        start, cpu = time.perf_counter(), time.thread_time()
        seen["rec"] = rollout(env, policy, steps, record, progress=progress, desc=desc)
        seen["s"], seen["cpu"] = time.perf_counter() - start, time.thread_time() - cpu
        seen["envs"] = env.batch_size.numel()
        return seen["rec"]

    if not hasattr(scalar_tv, ROLLOUT):
        raise SystemExit(f"scalar_tv no longer calls its rollout {ROLLOUT}: update this script")
    original = getattr(scalar_tv, ROLLOUT)
    setattr(scalar_tv, ROLLOUT, run)
    try:
        start = time.perf_counter()
        scalar_tv.evaluate(settings, actors)
        total = time.perf_counter() - start
    finally:
        setattr(scalar_tv, ROLLOUT, original)
    return seen["s"], seen["cpu"], total, seen["rec"], seen["envs"]


BITS = {torch.float32: torch.int32, torch.float64: torch.int64}


def max_rel_diff(got: dict, want: dict) -> tuple[float, bool]:
    """The largest |got − want| / |want| over every recorded value (0 where both are 0), and whether every value
    has the same bits."""
    worst, same = 0.0, True
    for key, value in want.items():
        bits = BITS.get(value.dtype)
        same &= bool(torch.equal(got[key].view(bits), value.view(bits)) if bits else torch.equal(got[key], value))
        a, b = got[key].double(), value.double()
        rel = torch.where(a == b, 0.0, (a - b).abs() / b.abs())
        worst = max(worst, float(rel.max()))
    return worst, same


class _Captured(Exception):
    pass


def capture(cfg, settings, actors):
    """The env, policy, steps and record keys that scalar_tv.evaluate hands its rollout (evaluate stops there)."""
    parts = {}

    def grab(env, policy, steps, record, progress=True, desc="rollout"):
        parts.update(env=env, policy=policy, steps=steps, record=record)
        raise _Captured

    original = getattr(scalar_tv, ROLLOUT)
    setattr(scalar_tv, ROLLOUT, grab)
    try:
        scalar_tv.evaluate(settings, actors)
    except _Captured:
        pass
    finally:
        setattr(scalar_tv, ROLLOUT, original)
    return parts["env"], parts["policy"], parts["steps"], parts["record"]


def compiled_step(cfg, settings, actors, steps: int, want: dict) -> None:
    """torch.compile of one fused step (the chain's forwards, b(t), the plant's advance), timed on ``steps``."""
    env, policy, _, record = capture(cfg, settings, actors)
    loop = fusable(env, policy)
    state = Leaves(env.reset())
    drift = loop.schedules[0]

    def step(state: Leaves) -> Leaves:
        for forward in loop.modules:
            forward(state)
        drift._inv_call(state)
        state.update(
            loop.plant.advance(
                state[X_KEY], state[keys.PLANT_STEP], state[keys.STATUS], state[B_KEY], state[keys.ACTION]
            )
        )
        return state

    fast = torch.compile(step)
    traces = {k: [] for k in record}
    with torch.no_grad():
        start = time.perf_counter()
        state = fast(state)
        first = time.perf_counter() - start
        for key in record:
            traces[key].append(state[key].clone())
        start = time.perf_counter()
        for _ in range(steps - 1):
            state = fast(state)
            for key in record:
                traces[key].append(state[key].clone())
        rest = time.perf_counter() - start
    got = {k: torch.stack(v, dim=1) for k, v in traces.items()}
    worst, same = max_rel_diff(got, {k: v[:, :steps] for k, v in want.items()})
    print(
        f"torch.compile of the fused step: first call (compilation) {first:.1f} s, then "
        f"{rest / (steps - 1) * 1e6:.0f} µs/step; max rel. difference {worst:.3g} (bit-identical: {same})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="control steps (the study: 20 000)")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--compile", action="store_true", help="also time torch.compile of the fused step")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg, settings = study(args.steps)
    actors = scalar_tv.shipped_actors(cfg.experiment)
    rows = []
    for _ in range(args.repeats):
        td_s, td_cpu, td_total, want, envs = timed_evaluate(cfg, settings, actors, run_closed_loop)
        fused_s, fused_cpu, fused_total, got, _ = timed_evaluate(cfg, settings, actors, fused_closed_loop)
        rows.append((td_s, fused_s, td_cpu, fused_cpu, td_total, fused_total))
    worst, same = max_rel_diff(got, want)
    exp = cfg.experiment
    print(
        f"Fig. 1 batch: {envs} envs ({', '.join(exp.controllers)} × {len(exp.seeds)} seeds × f "
        f"{', '.join(f'{f:g}' for f in exp.f_values)}), {args.steps} steps, torch threads 1"
    )
    per = 1e6 / args.steps
    for i, (td_s, fused_s, td_cpu, fused_cpu, td_total, fused_total) in enumerate(rows):
        print(
            f"  run {i + 1}: TD path {td_s:.2f} s ({td_s * per:.0f} µs/step), fused {fused_s:.2f} s "
            f"({fused_s * per:.0f} µs/step), ratio {td_s / fused_s:.2f}; CPU time {td_cpu:.2f} s vs {fused_cpu:.2f} s, "
            f"ratio {td_cpu / fused_cpu:.2f}; evaluate() {td_total:.2f} s vs {fused_total:.2f} s"
        )
    best = [min(r[i] for r in rows) for i in range(4)]
    print(
        f"minimum of {len(rows)}: TD path {best[0]:.2f} s, fused {best[1]:.2f} s, ratio {best[0] / best[1]:.2f}; "
        f"CPU time {best[2]:.2f} s vs {best[3]:.2f} s, ratio {best[2] / best[3]:.2f}"
    )
    names = [k if isinstance(k, str) else ".".join(k) for k in want]
    print(f"max relative difference over {names}: {worst:.3g} (bit-identical: {same})")
    if args.compile:
        compiled_step(cfg, settings, actors, min(args.steps, 2000), want)


if __name__ == "__main__":
    main()
