"""How much reward the perturbed LEBT allows on the plateau: an offline search per beam, beside what ES-DRL and ES
reach there.

The claim "ES-DRL maintains rewards well above 0.6 throughout the plateau and the return ramp" needs a setting
above 0.6 to exist at every step of 200–400 for every beam. For the study's beams (``--seed``, ``--beams``) and a
few steps of that window, this freezes the lattice of the step (Q1 and Q10 overridden by the magnet perturbation,
Q10 moved by the drift, as the study's transforms write them) and runs a (1+λ) evolution strategy per beam over the
20 free relative actions (|û_i| ≤ plant.relative_range), keeping only settings that the plant's prediction says
solve with both mean envelopes below 0.7 r_max (the supervisor's limit), from Q(0) and from the shipped actor's
action. It prints per step the median and the worst beam's best reward found, beside ES-DRL's and ES's reward at
that step in the study (run here on the same beams). The search is a lower bound on the optimum: where its worst
beam is above 0.6, the limit of a controller below it is its tracking, not the lattice.

    python scripts/lebt_plateau_optimum.py                     # seed 0, 20 beams, steps 200 225 ... 400
    python scripts/lebt_plateau_optimum.py --generations 300   # a longer search
"""

from __future__ import annotations

import argparse

import torch
from hydra import compose, initialize_config_dir

import esdrl.cli  # noqa: F401  (registers the config schemas)
from esdrl import keys
from esdrl.config import CONF_DIR, validate
from esdrl.control.feasibility import SafetyLimit
from esdrl.experiments.lebt_robustness import run_controller
from esdrl.harness.build import make_perturbations, make_plant, with_transforms
from esdrl.harness.lebt_actor import load_actor
from esdrl.plants.lebt.env import OVERRIDE_KEY, SHIFT_KEY, X_MEAN_KEY, Y_MEAN_KEY

torch.set_num_threads(1)


def frozen_lattice(cfg, step: int):
    """The study's plant after reset, its tensordict carrying the lattice of ``step`` (overrides and shifts)."""
    plant = make_plant(
        cfg.plant,
        batch_size=int(cfg.experiment.beams),
        seed=int(cfg.experiment.seed),
        initial_condition=cfg.experiment.initial_condition,
    )
    env = with_transforms(plant, *make_perturbations(cfg.perturbation))
    td = env.reset()
    t = torch.full((plant.batch_size[0], 1), step, dtype=torch.int64)
    for transform in env.transform:
        td.set(transform.key, transform.value(t).to(td.get(transform.key).dtype).expand_as(td.get(transform.key)))
    return plant, env, td


def search(
    plant, td, starts: list[torch.Tensor], limit: SafetyLimit, generations: int, lam: int, seed: int, free: torch.Tensor
) -> torch.Tensor:
    """The best safe predicted reward per beam of a (1+λ) ES from each of ``starts``, over the ``free`` quads."""
    gen = torch.Generator().manual_seed(seed)
    bound = float(plant.relative_range)
    best_r = torch.full((plant.batch_size[0],), -1.0)
    for start in starts:
        best = start.clone()
        pred = plant.predict(td, best)
        r = torch.where(limit(pred)[:, 0], pred[keys.OBJECTIVE][:, 0], -1.0)
        sigma = torch.full((len(best), 1), 0.1)
        for _ in range(generations):
            noise = torch.randn(lam, *best.shape, generator=gen) * free
            cand = (best + sigma * noise).clamp(-bound, bound)
            pred = plant.predict(td, cand)
            score = torch.where(limit(pred)[..., 0], pred[keys.OBJECTIVE][..., 0], -1.0)  # (lam, B)
            top, k = score.max(0)
            better = top > r
            best[better] = cand[k, torch.arange(len(k))][better]
            r = torch.where(better, top, r)
            sigma = torch.where(better[:, None], (1.5 * sigma).clamp(max=0.5), (0.8 * sigma).clamp(min=1e-3))
        best_r = torch.maximum(best_r, r)
    return best_r


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--beams", type=int, default=20)
    parser.add_argument("--steps", type=int, nargs="+", default=[200, 225, 250, 275, 300, 325, 350, 375, 400])
    parser.add_argument("--generations", type=int, default=150)
    parser.add_argument("--lam", type=int, default=16)
    args = parser.parse_args(argv)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "experiment=lebt_robustness",
                f"experiment.seed={args.seed}",
                f"experiment.beams={args.beams}",
                "progress=false",
            ],
        )
    settings = validate(cfg)
    actor = load_actor(cfg.experiment.actor)
    traces = {
        name: run_controller(cfg, settings, name, None if name == "es" else actor)[keys.OBJECTIVE][..., 0]
        for name in ("esdrl", "es")
    }
    limit = SafetyLimit([X_MEAN_KEY, Y_MEAN_KEY], 0.7 * 25.4e-3)
    print(
        f"seed {args.seed}, {args.beams} beams; (1+{args.lam}) ES, {args.generations} generations from Q(0) and "
        "from the actor's action; safe = solves with both mean envelopes < 0.7 r_max"
    )
    print("step | search: median / worst beam | ES-DRL at the step: median / worst | ES: median / worst")
    worst = []
    for step in args.steps:
        plant, env, td = frozen_lattice(cfg, step)
        free = torch.isnan(td.get(OVERRIDE_KEY)[:1]).float()  # the quads the perturbation does not drive
        with torch.no_grad():
            rl = actor(td.clone())[keys.ACTION_RL]
        best = search(plant, td, [torch.zeros_like(rl), rl.clamp(-1, 1)], limit, args.generations, args.lam, step, free)
        worst.append(float(best.min()))
        row = [f"{float(best.median()):.3f} / {float(best.min()):.3f}"]
        for name in ("esdrl", "es"):
            r = traces[name][:, step - 1]  # the reward after the step-th control step
            row.append(f"{float(r.median()):.3f} / {float(r.min()):.3f}")
        print(f"{step} (ΔL {float(td.get(SHIFT_KEY)[0, 9]) * 1e3:.0f} mm) | " + " | ".join(row))
    print(f"lowest worst-beam search reward over these steps: {min(worst):.3f}")


if __name__ == "__main__":
    main()
