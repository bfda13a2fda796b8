"""Choose the FetchPush hybrids' constants on the tuning episodes, then (``--judge SEED``) score them on fresh ones.

Every candidate is a controller of conf/controller/fetch_push_around.yaml (through fetch.yaml) with some options
changed; each runs the moving-goal study's episodes (``--episodes`` of ``experiment.seed``; 400 steps, the goal
circling the table) beside RL, ES and the zero-action floor on the same episodes, and is scored by the share of the
last 200 steps with the block within 5 cm of the goal, paired with RL and with ES (mean ± 95 % t-interval over
episodes). The tuning run uses the study's ``tuning_seed`` (the study refuses to report there); ``--judge SEED``
runs the same table on fresh episodes, for the note that gives both.

    python scripts/tune_fetch_hybrid.py                    # tuning episodes (experiment.tuning_seed), all candidates
    python scripts/tune_fetch_hybrid.py --judge 0 --episodes 50
    python scripts/tune_fetch_hybrid.py --only "progress beyond 0.15 m" -- perturbation.transforms.goal_drift.period=100
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf, open_dict
from tuning_table import rank, save

import esdrl.cli  # noqa: F401  (registers the config schemas)
from esdrl.config import CONF_DIR, SupervisorConf, validate
from esdrl.harness.fetch_actor import load_actor
from esdrl.harness.fetch_rollouts import FLOOR, push_metrics, rollout
from esdrl.stats import mean_ci, paired_mean_ci

torch.set_num_threads(1)

CONTACT = {"kind": "threshold", "keys": ["diag.contact"], "threshold": 0.5, "es_when": "above"}
CANDIDATES: dict[str, dict] = {  # name: the controller's supervisor entry (a new key of controller.supervisors)
    "paper's contact switch": CONTACT,
    "ES from the first contact on (latched)": {**CONTACT, "latch": True},
    "residual from the first contact on (latched)": {**CONTACT, "latch": True, "mix": "residual"},
    "residual during contact": {**CONTACT, "mix": "residual"},
    "residual, dither only (k ~ 0)": {**CONTACT, "mix": "residual", "es": {"k": 1.0e-9}},
    **{f"residual, alpha {a}": {**CONTACT, "mix": "residual", "es": {"alpha": a}} for a in (0.004, 0.002)},
    **{
        f"progress, window {w}": {"kind": "progress", "keys": ["diag.d2"], "window": w, "min_drop": 0.0}
        for w in (20, 40, 80)
    },
    "progress, window 40, drop 1 cm": {"kind": "progress", "keys": ["diag.d2"], "window": 40, "min_drop": 0.01},
    **{
        f"progress away from the goal, window {w}": {
            "kind": "progress",
            "keys": ["diag.d2"],
            "window": w,
            "satisfied": 0.05,
        }
        for w in (20, 40, 80)
    },
    "residual, alpha 0.001": {**CONTACT, "mix": "residual", "es": {"alpha": 0.001}},
    # ES only where the actor has clearly lost the block: d2 at least `satisfied` and not falling over 40 steps
    **{
        f"progress beyond {d} m{', residual' if mix == 'residual' else ''}": {
            "kind": "progress",
            "keys": ["diag.d2"],
            "window": 40,
            "satisfied": d,
            "mix": mix,
            **({"es": {"alpha": 0.001}} if mix == "residual" else {}),
        }
        for d in (0.10, 0.15, 0.20)
        for mix in ("switch", "residual")
    },
    # ES alone around the preset's omega 18, k 140 (chosen here from omega 9..36, k 35..280: the preset's comment)
    "ES alone (the preset)": {"kind": "always_es"},
    **{
        f"ES alone, {label}": {"kind": "always_es", "es": changes}
        for label, changes in (
            ("omega 9, k 70 (before)", {"omega": 9.0, "k": 70.0}),
            ("omega 14", {"omega": 14.0}),
            ("omega 24", {"omega": 24.0}),
            ("k 200", {"k": 200.0}),
            ("alpha 0.012", {"alpha": 0.012}),
        )
    },
}
METRIC = "fraction_d2_below_last_half"


def study_config(seed: int, tuning: bool, episodes: int, steps: int | None = None, overrides=()):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(
            config_name="config",
            overrides=[
                "experiment=fetch_moving_goal",
                f"experiment.seed={seed}",
                f"experiment.tuning={str(tuning).lower()}",
                f"experiment.episodes={episodes}",
                "progress=false",
                *([f"experiment.steps={steps}"] if steps else []),
                *overrides,
            ],
        )


def fmt(a, b=None) -> str:
    """Mean ± 95 % half-width over episodes (paired a − b with ``b``)."""
    _, mean, half = mean_ci(a.tolist()) if b is None else paired_mean_ci(a.tolist(), b.tolist())
    return f"{mean:+.3f} ± {half:.3f}" if b is not None else f"{mean:.3f} ± {half:.3f}"


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--judge", type=int, default=None, help="score on fresh episodes of this seed instead")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--steps", type=int, default=None, help="fewer steps than the study's 400 (a smoke run)")
    parser.add_argument("--only", nargs="*", default=None, help="candidate names (default: all)")
    parser.add_argument("--json", type=Path, default=None, help="also write the table as JSON")
    parser.add_argument(
        "overrides",
        nargs="*",
        help="Hydra overrides of the study, e.g. "
        "perturbation.transforms.goal_drift.period=100 (a setting of the goal map)",
    )
    args = parser.parse_args(argv)
    tuning_seed = int(study_config(0, False, args.episodes).experiment.tuning_seed)
    if args.judge == tuning_seed:
        parser.error(f"--judge={args.judge} is invalid: it is experiment.tuning_seed; allowed: any other seed")
    names = list(CANDIDATES) if args.only is None else args.only
    unknown = [n for n in names if n not in CANDIDATES]
    if unknown:
        parser.error(f"--only={unknown} is invalid; allowed: {list(CANDIDATES)}")
    seed, tuning = (tuning_seed, True) if args.judge is None else (args.judge, False)
    cfg = study_config(seed, tuning, args.episodes, args.steps, args.overrides)
    with open_dict(cfg.controller.supervisors):
        for i, name in enumerate(names):
            cfg.controller.supervisors[f"candidate{i}"] = OmegaConf.structured(SupervisorConf(**CANDIDATES[name]))
    settings = validate(cfg)
    actor = load_actor(cfg.experiment.actor)
    start = time.perf_counter()
    runs = {
        name: push_metrics(rollout(settings, name, None if name in ("es", FLOOR) else actor))
        for name in ("rl", "es", FLOOR)
    }
    for i, name in enumerate(names):
        runs[name] = push_metrics(rollout(settings, f"candidate{i}", actor))
    print(
        f"{'tuning' if tuning else 'fresh'} episodes: seed {seed}, {args.episodes} episodes, "
        f"{time.perf_counter() - start:.0f} s; share of the last half within 5 cm (mean ± 95 % t-interval), "
        "paired differences"
    )
    print(" | ".join(["controller", "share", "− RL", "− ES", "− zero action", "mean d2, last half [m]"]))
    table = {}
    for name, m in runs.items():
        row = {
            "share": fmt(m[METRIC]),
            "minus_rl": fmt(m[METRIC], runs["rl"][METRIC]),
            "minus_es": fmt(m[METRIC], runs["es"][METRIC]),
            "minus_floor": fmt(m[METRIC], runs[FLOOR][METRIC]),
            "mean_d2_last_half_m": fmt(m["mean_d2_last_half_m"]),
        }
        table[name] = row
        print(" | ".join([name, *row.values()]))
    ranked = rank(names, lambda n: float((runs[n][METRIC] - runs["rl"][METRIC]).mean()), "mean share − RL")
    save(args.json, table, ranked, seed=seed, tuning=tuning, episodes=args.episodes)
    return table


if __name__ == "__main__":
    main()
