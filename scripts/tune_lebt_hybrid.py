"""Choose ES-DRL's options on the LEBT on the tuning beams, then (``--judge SEED``) score the choice on fresh ones.

Every candidate is the study's ES-DRL controller (conf/controller/lebt.yaml) with some options changed; each runs
the whole 500-step schedule on the same beams as ES, DRL and ES warm, and is scored by its paired difference to ES
in mean reward over steps 0–500 (mean ± 95 % t-interval over beams), beside its margins over 0–160 and 160–500,
its minimum over 200–400 and its failed steps by mode. The tuning run must use the study's ``tuning_seed`` (it
refuses any other seed): the study itself refuses to report there, so a number chosen here is never the number
reported. ``--judge SEED`` runs the same candidates on fresh beams, for the note that gives both.

    python scripts/tune_lebt_hybrid.py                # tuning beams (experiment.tuning_seed), all candidates
    python scripts/tune_lebt_hybrid.py --judge 0      # the same table on fresh beams (seed 0, the study's)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from tuning_table import rank, save

import esdrl.cli  # noqa: F401  (registers the config schemas)
from esdrl import keys
from esdrl.config import CONF_DIR, validate
from esdrl.experiments.lebt_robustness import robustness_metrics, run_controller
from esdrl.harness.lebt_actor import load_actor
from esdrl.stats import paired_mean_ci

torch.set_num_threads(1)

GRADED = {"cost_key": "diag.graded_cost"}  # ES-DRL's ES climbs the graded failure cost (ES, ES warm: the objective)
RECOVERY = [1.0, 0.75, 0.5, 0.25, 0.0]
NONE = {"warm_start_scales": [], "recovery_scales": [], "cost_key": None, "handback": "safe", "reward_threshold": None}
BLEND_RECOVERY = {"warm_start_scales": [0.5], "recovery_scales": RECOVERY}
CANDIDATES: dict[str, dict] = {  # name: the options of controller.supervisors.esdrl (on top of NONE)
    "paper (u_RL warm start)": {},
    "blend 0.5": {"warm_start_scales": [0.5]},
    "checked warm start": {"warm_start_scales": RECOVERY, "warm_start_checked": True},
    "recovery": {"recovery_scales": RECOVERY},
    "graded cost": GRADED,
    "blend 0.25 + recovery": {"warm_start_scales": [0.25], "recovery_scales": RECOVERY},
    "blend 0.5 + recovery": BLEND_RECOVERY,
    "blend 0.75 + recovery": {"warm_start_scales": [0.75], "recovery_scales": RECOVERY},
    "checked + recovery": {"warm_start_scales": RECOVERY, "warm_start_checked": True, "recovery_scales": RECOVERY},
    "blend 0.5 + recovery + graded": {**BLEND_RECOVERY, **GRADED},
    "blend 0.5 + recovery, hand back if better": {**BLEND_RECOVERY, "handback": "better"},
    "blend 0.5 + recovery + graded, hand back if better": {**BLEND_RECOVERY, **GRADED, "handback": "better"},
    **{f"blend 0.5 + recovery, predicted R < {r}": {**BLEND_RECOVERY, "reward_threshold": r} for r in (0.5, 0.6, 0.7)},
    **{
        f"blend 0.5 + recovery + graded, predicted R < {r}, hand back if better": {
            **BLEND_RECOVERY,
            **GRADED,
            "reward_threshold": r,
            "handback": "better",
        }
        for r in (0.5, 0.6, 0.7)
    },
}
BASELINES = ("es", "drl", "es_warm")
WINDOWS = ((0, 160), (160, 500), (0, 500))


def study_config(seed: int, tuning: bool, beams: int, esdrl: dict | None = None, steps: int | None = None):
    """The study's config on ``beams`` beams of ``seed`` (and ``steps``, if given), with ES-DRL's options ``esdrl``
    (on top of none) if given."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "experiment=lebt_robustness",
                f"experiment.seed={seed}",
                f"experiment.tuning={str(tuning).lower()}",
                f"experiment.beams={beams}",
                "progress=false",
                *(short_run(steps) if steps else []),
            ],
        )
    for key, value in ({} if esdrl is None else {**NONE, **esdrl}).items():
        OmegaConf.update(cfg, f"controller.supervisors.esdrl.{key}", value, force_add=True)
    return cfg, validate(cfg)


def short_run(steps: int) -> list[str]:
    """Overrides for a run shorter than the schedule (a smoke test): the plateau and windows inside it."""
    return [f"experiment.steps={steps}", f"experiment.plateau=[0,{steps}]", f"experiment.windows=[[0,{steps}]]"]


def scores(trace: dict, plateau, good) -> dict[str, torch.Tensor]:
    """The study's per-beam metrics on :data:`WINDOWS` and 200–400, clipped to the steps run."""
    steps = trace[keys.OBJECTIVE].shape[1]
    windows = [[min(a, steps - 1), min(b, steps)] for a, b in WINDOWS + ((200, 400),)]
    per_beam = robustness_metrics(trace, (min(plateau[0], steps - 1), min(plateau[1], steps)), good, windows)
    for (a, b), (ca, cb) in zip(WINDOWS + ((200, 400),), windows):  # named as the study names them
        for kind in ("mean", "min"):
            per_beam[f"{kind}_reward_steps_{a}_{b}"] = per_beam[f"{kind}_reward_steps_{ca}_{cb}"]
    return per_beam


def fmt(a, b) -> str:
    """Paired a − b over beams, mean ± 95 % half-width."""
    _, mean, half = paired_mean_ci(a.tolist(), b.tolist())
    return f"{mean:+.3f} ± {half:.3f}"


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--judge", type=int, default=None, help="score on fresh beams of this seed instead")
    parser.add_argument("--beams", type=int, default=20)
    parser.add_argument(
        "--steps", type=int, default=None, help="fewer steps than the study's (a smoke run; the windows need 500)"
    )
    parser.add_argument("--only", nargs="*", default=None, help="candidate names (default: all)")
    parser.add_argument("--json", type=Path, default=None, help="also write the table as JSON")
    args = parser.parse_args(argv)
    base_cfg, _ = study_config(0, False, args.beams)
    tuning_seed = int(base_cfg.experiment.tuning_seed)
    if args.judge == tuning_seed:
        parser.error(f"--judge={args.judge} is invalid: it is experiment.tuning_seed; allowed: any other seed")
    seed, tuning = (tuning_seed, True) if args.judge is None else (args.judge, False)
    names = list(CANDIDATES) if args.only is None else args.only
    unknown = [n for n in names if n not in CANDIDATES]
    if unknown:
        parser.error(f"--only={unknown} is invalid; allowed: {list(CANDIDATES)}")
    cfg, settings = study_config(seed, tuning, args.beams, steps=args.steps)
    actor = load_actor(cfg.experiment.actor)
    plateau, good = tuple(cfg.experiment.plateau), cfg.experiment.good_reward
    start = time.perf_counter()
    runs = {b: scores(run_controller(cfg, settings, b, None if b == "es" else actor), plateau, good) for b in BASELINES}
    for name in names:
        c_cfg, c_settings = study_config(seed, tuning, args.beams, CANDIDATES[name], args.steps)
        runs[name] = scores(run_controller(c_cfg, c_settings, "esdrl", actor), plateau, good)
    print(
        f"{'tuning' if tuning else 'fresh'} beams: seed {seed}, {args.beams} beams, "
        f"{time.perf_counter() - start:.0f} s; paired differences, mean ± 95 % t-interval over beams"
    )
    header = ["controller"] + [f"− ES {a}–{b}" for a, b in WINDOWS] + ["− DRL 0–500", "min 200–400", "failed RL/ES"]
    print(" | ".join(header))
    table = {}
    for name, m in runs.items():
        row = {
            f"minus_es_{a}_{b}": fmt(m[f"mean_reward_steps_{a}_{b}"], runs["es"][f"mean_reward_steps_{a}_{b}"])
            for a, b in WINDOWS
        }
        row["minus_drl_0_500"] = fmt(m["mean_reward_steps_0_500"], runs["drl"]["mean_reward_steps_0_500"])
        row["min_200_400"] = f"{float(m['min_reward_steps_200_400'].mean()):.3f}"
        row["failed_rl_es"] = (
            f"{float(m['failed_steps_rl_mode'].sum()):.0f}/{float(m['failed_steps_es_mode'].sum()):.0f}"
        )
        table[name] = row
        print(" | ".join([name, *row.values()]))
    key = "mean_reward_steps_0_500"
    ranked = rank(names, lambda n: float((runs[n][key] - runs["es"][key]).mean()), "mean ES-DRL − ES over 0–500")
    save(args.json, table, ranked, seed=seed, tuning=tuning, beams=args.beams)
    return table


if __name__ == "__main__":
    main()
