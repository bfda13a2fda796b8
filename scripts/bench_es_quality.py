"""Bounded-ES quality and speed against the public ES libraries, on a noisy, time-varying maximisation.

The problem: maximise J(θ, t) = exp(−½ Σ_i ((θ_i − θ*_i(t)) / (w·h_i))²), measured with Gaussian noise, over
``n`` parameters whose bounds have half-ranges h_i spread over two decades (magnet-like: different units and
ranges), optimum width w = 0.3 of each half-range, start at J = 0.2. Scenarios (``--evals`` evaluations each):

* static — θ* fixed;
* drift  — θ* moves linearly by ~1 width per parameter over the middle third, then stops;
* jump   — θ* jumps at mid-run so that J falls to ~0.3.

Methods, tuned by grid searches of equal size on the default problem (seeds 1000–1002, not the reported ones), each
grid's best point then refined by the same 9-point grid (:func:`refine_grid`: phase gain and dither amplitude each
× {2/3 or 1/√2, 1, 3/2 or √2}) until its centre wins (:func:`refine`); Xopt, at ~ms per ask/tell, gets cernml
plain's tuned gain and size (its update is the same rule): the project's BoundedES with the paper's
constant-amplitude rule ("es plain") and with the adaptive options ("es adaptive"), cernml-extremum-seeking's
ExtremumSeeker (plain and with AdaptiveAmplitude) and Xopt's ExtremumSeekingGenerator driven ask/tell, beside
"hold", the do-nothing baseline (θ kept at the start). "es adaptive" is the better scoring of two candidates: the
best of its own grid and refinement (adaptive amplitude, its gain schedule ``amp_gain``, α as the power of all
parameters ``alpha_total``), and cernml adaptive's tuned values translated (:func:`from_cernml`); the other
candidate is a row of its own, "es own grid" or "es cernml's values". Every method gets the bounds and moves
parameters in units of their half-range (BoundedES ``normalize``, cernml's per-parameter ``oscillation_size``,
Xopt's built-in normalisation). The problems not tuned for (``--variants``: n = 10 and 40, noise 0.03, drift × ½
and × 2, or those named; ``--variant-evals``: their horizon, to see where each method levels off) reuse the tuned
values; there "es adaptive, α each" is the adaptive ES with its tuned α_i kept per parameter, and on a drift faster
than the tuned one "es adaptive, A = amp_max" holds its amplitude at the largest its bound allows.
``--json`` writes every metric per seed as well, ``--figure`` the tuned problem's J against evaluations (PNG).

Metrics per scenario (on the noise-free J of each evaluated point; mean ± 95 % CI over seeds): evaluations to
first reach J ≥ 0.9, mean J, final J (mean of the last 10 %), the share of seeds that lost the optimum (final J
< 0.5), RMS distance to θ* in widths during and after the drift, evaluations to recover J ≥ 0.9 after the jump;
and µs per call at batch 1 and per env-step at batch 1024.

Needs the ``bench`` extra (``pip install -e '.[bench]'``):

    python scripts/bench_es_quality.py [--seeds 10] [--evals 800] [--xopt-seeds 5] [--variants [NAME ...]]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from bench_es import best_of  # scripts/ is on sys.path when a script runs
from bench_es import state as es_state
from tensordict import TensorDict

from esdrl import keys
from esdrl.control.es import BoundedES, ESConfig, dither_ratios
from esdrl.provenance import cpu_model
from esdrl.stats import mean_ci, paired_mean_ci

SCENARIOS = ("static", "drift", "jump")
WIDTH = 0.3  # optimum width, in half-ranges
REACH = 0.9
LOST = 0.5  # a final J below this: the method lost the optimum (a mean over seeds hides such bimodal outcomes)


@dataclass(frozen=True)
class Problem:
    n: int = 22
    noise: float = 0.01
    drift: float = 1.0  # widths per parameter moved during the drift third
    evals: int = 1500

    def instance(self, scenario: str, seed: int) -> Instance:
        return Instance(self, scenario, seed)


class Instance:
    """One seeded draw of the problem: bounds, optimum path, start point and the noise stream."""

    def __init__(self, problem: Problem, scenario: str, seed: int):
        n, self.problem, self.scenario = problem.n, problem, scenario
        machine = np.random.default_rng(n)  # the bounds are the machine's: the same for every seed
        self.half = 10.0 ** machine.permutation(np.linspace(-1.0, 1.0, n))  # half-ranges 0.1 … 10
        self.centre = machine.uniform(-5.0, 5.0, n) * self.half
        self.low, self.high = self.centre - self.half, self.centre + self.half
        rng = np.random.default_rng(seed)
        self.width = WIDTH * self.half
        self.opt0 = self.centre + rng.uniform(-0.3, 0.3, n) * self.half
        self.x0 = self.opt0 + self.width * _on_sphere(rng, n, math.sqrt(2 * math.log(1 / 0.2)))
        self.move = self.width * _on_sphere(rng, n, problem.drift * math.sqrt(n))  # drift: ~drift widths each
        self.jump = self.width * _on_sphere(rng, n, math.sqrt(2 * math.log(1 / 0.3)))
        self.noise = np.random.default_rng(seed + 10**6).normal(0.0, problem.noise, problem.evals)
        t = problem.evals
        self.drift_window = (t // 3, 2 * t // 3)
        self.jump_at = t // 2

    def optimum(self, t: int) -> np.ndarray:
        if self.scenario == "drift":
            lo, hi = self.drift_window
            return self.opt0 + self.move * min(max(t - lo, 0), hi - lo) / (hi - lo)
        if self.scenario == "jump" and t >= self.jump_at:
            return self.opt0 + self.jump
        return self.opt0

    def distance(self, theta: np.ndarray, t: int) -> np.ndarray:
        """RMS over parameters of (θ − θ*)/width (θ of shape (..., n))."""
        return np.sqrt((((theta - self.optimum(t)) / self.width) ** 2).mean(-1))

    def value(self, theta: np.ndarray, t: int) -> np.ndarray:
        return np.exp(-0.5 * (((theta - self.optimum(t)) / self.width) ** 2).sum(-1))


def _on_sphere(rng, n: int, radius: float) -> np.ndarray:
    v = rng.normal(size=n)
    return radius * v / np.linalg.norm(v)


# --- the methods: each returns the evaluated points, shape (evals, n), for one instance or a batch ----------


def run_bounded_es(instances: list[Instance], params: dict) -> np.ndarray:
    """All seeds in one batch of BoundedES (parameter form, θ in physical units, steps in half-ranges)."""
    first, evals = instances[0], instances[0].problem.evals
    n, batch = first.problem.n, len(instances)
    cfg = ESConfig(
        n_params=n,
        form="parameter",
        dt=1.0,
        maximize=True,
        normalize=True,
        low=first.low.tolist(),
        high=first.high.tolist(),
        **params,
    )
    es = BoundedES(cfg, init_key=("start",))
    td = TensorDict(
        {
            keys.OBJECTIVE: torch.zeros(batch, 1),
            keys.ES_THETA: torch.zeros(batch, n),
            keys.ES_STEP: torch.zeros(batch, 1, dtype=torch.int64),
            keys.ES_ENGAGED: torch.zeros(batch, 1, dtype=torch.bool),
            "start": torch.tensor(np.stack([i.x0 for i in instances]), dtype=torch.float32),
        },
        [batch],
    )
    for key, spec in es.primer_specs().items():
        if key not in td.keys(True):
            td.set(key, spec.zero((batch,)))
    points = np.empty((evals, batch, n))
    theta = td["start"].double().numpy()
    for t in range(evals):
        points[t] = theta
        measured = np.array([inst.value(theta[b], t) + inst.noise[t] for b, inst in enumerate(instances)])
        td.set(keys.OBJECTIVE, torch.tensor(measured, dtype=torch.float32).unsqueeze(-1))
        td = es(td)
        theta = td[keys.ES_THETA].double().numpy()
    return points


def run_cernml(inst: Instance, params: dict) -> np.ndarray:
    import cernml.extremum_seeking as ces

    params = dict(params)
    adaptive = params.pop("adaptive", None)
    seeker = ces.ExtremumSeeker(
        gain=-params["gain"],  # negative gain: maximise
        oscillation_size=params["osc"] * inst.half,
        oscillation_sampling=params.get("sampling", 10),
        adaptive_amplitude=None if adaptive is None else ces.AdaptiveAmplitude(cost_target=1.0, **adaptive),
    )
    step = ces.Step(np.asarray(inst.x0, dtype=float), bounds=(inst.low, inst.high))
    points = np.empty((inst.problem.evals, inst.problem.n))
    for t in range(inst.problem.evals):
        points[t] = step.params
        step = seeker.calc_next_step(step, cost=float(inst.value(step.params, t) + inst.noise[t]))
    return points


def run_xopt(inst: Instance, params: dict) -> np.ndarray:
    import pandas as pd
    from xopt.generators.sequential.extremumseeking import ExtremumSeekingGenerator
    from xopt.vocs import VOCS

    names = [f"x{i}" for i in range(inst.problem.n)]
    vocs = VOCS(
        variables={k: [float(lo), float(hi)] for k, lo, hi in zip(names, inst.low, inst.high)},
        objectives={"f": "MAXIMIZE"},
    )
    gen = ExtremumSeekingGenerator(vocs=vocs, k=params["k"], oscillation_size=params["osc"])
    x = np.asarray(inst.x0, dtype=float)
    points = np.empty((inst.problem.evals, inst.problem.n))
    for t in range(inst.problem.evals):
        points[t] = x
        f = float(inst.value(x, t) + inst.noise[t])
        gen.add_data(pd.DataFrame([{**dict(zip(names, x)), "f": f}]))
        x = np.array([gen.generate(1)[0][k] for k in names])
    return points


# --- runs and metrics -----------------------------------------------------------------------------------------


def trajectories(method: str, params: dict, problem: Problem, scenario: str, seeds: list[int]):
    """Per seed: the noise-free J and the RMS distance (in widths) of each evaluated point."""
    instances = [problem.instance(scenario, s) for s in seeds]
    if method.startswith("es "):
        points = run_bounded_es(instances, params).transpose(1, 0, 2)
    elif method.startswith("cernml"):
        points = [run_cernml(i, params) for i in instances]
    elif method == HOLD:
        points = [np.broadcast_to(i.x0, (problem.evals, problem.n)) for i in instances]
    else:
        points = [run_xopt(i, params) for i in instances]
    ts = np.arange(problem.evals)
    value = np.stack([[inst.value(p[t], t) for t in ts] for inst, p in zip(instances, points)])
    dist = np.stack([[inst.distance(p[t], t) for t in ts] for inst, p in zip(instances, points)])
    return instances[0], value, dist


def first_reach(value: np.ndarray, start: int = 0) -> np.ndarray:
    """Evaluations from ``start`` to the first J ≥ 0.9 (NaN if never)."""
    hit = value[:, start:] >= REACH
    return np.where(hit.any(1), hit.argmax(1).astype(float), np.nan)


def metrics(inst: Instance, value: np.ndarray, dist: np.ndarray) -> dict[str, np.ndarray]:
    t = value.shape[1]
    final = value[:, -t // 10 :].mean(1)
    out = {
        "evals_to_0.9": first_reach(value),
        "mean_J": value.mean(1),
        "final_J": final,
        "lost": (final < LOST).astype(float),
    }
    if inst.scenario == "drift":
        lo, hi = inst.drift_window
        out["rms_dist_drift"] = np.sqrt((dist[:, lo:hi] ** 2).mean(1))
        out["rms_dist_after"] = np.sqrt((dist[:, hi:] ** 2).mean(1))
    if inst.scenario == "jump":
        out["recovery_evals"] = first_reach(value, inst.jump_at)
    return out


def ci95(x: np.ndarray) -> tuple[float, float, int]:
    """Mean and half-width of the 95 % t-interval over seeds (:func:`esdrl.stats.mean_ci`; NaN seeds — never
    reached — are dropped and counted: the third value is how many seeds reached)."""
    n, mean, half = mean_ci(x)
    return mean, half, n


# --- tuning grids (the same size for the project's ES and cernml; Xopt's ask/tell costs ~ms a step) ----------

PLAIN_GRIDS = {
    "es plain": [dict(alpha=a, k=k, omega=1.0) for a, k in itertools.product((0.0002, 0.0008), (4.0, 12.0, 36.0))],
    "cernml plain": [dict(gain=g, osc=o, sampling=4) for o, g in itertools.product((0.01, 0.02), (4.0, 12.0, 36.0))],
}


def study_problem(description: str) -> tuple[Problem, list[int]]:
    """The tuned problem and the seeds of a study script built on this benchmark, from its command line
    (``--seeds``: seeds 0…; ``--evals``), with torch on one thread."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--evals", type=int, default=800)
    args = parser.parse_args()
    if args.seeds < 2:
        parser.error(f"--seeds must be at least 2 (a 95 % interval needs two seeds), got {args.seeds}")
    if args.evals < 30:
        parser.error(f"--evals must be at least 30 (the drift and the jump take thirds of the run), got {args.evals}")
    torch.set_num_threads(1)
    return Problem(evals=args.evals), list(range(args.seeds))


def xopt_params(cernml_plain: dict) -> dict:
    """Xopt's update is cernml's plain rule (in half-ranges, cos/sin pairs sharing a frequency) at a fixed 10
    samples per period; at ~ms per ask/tell it is not grid-searched but given cernml's tuned gain and size."""
    return dict(k=cernml_plain["gain"], osc=cernml_plain["osc"])


def adaptive_grid(method: str, plain: dict, n_params: int) -> list[dict]:
    """Around the tuned plain rule: a smaller base amplitude and the adaptive range [amp_min, amp_max], each
    method with two knobs of its own — the project's ES its gain schedule (``amp_gain``) and the averaging rate
    of the cost that drives A (``amp_rate``), cernml the sigmoid's midpoint and sensitivity — 32 points each.
    The project's adaptive ES states α as the dither power of all parameters (``alpha_total``: α_i = α/n, the
    same α_i as the plain rule's on the tuned problem), so that its tuned α carries over to other n."""
    out = []
    for shrink, top, bottom, (a, b) in itertools.product((1.0, 0.5), (2.0, 4.0), (0.25, 0.5), OWN_KNOBS[method]):
        if method == "es adaptive":  # α scales the step's square: α/4 halves the amplitude; α_total = n·α
            out.append(
                {
                    **plain,
                    "alpha": plain["alpha"] * shrink**2 * n_params,
                    "alpha_total": True,
                    "amplitude": "adaptive",
                    "amp_target": 1.0,
                    "amp_min": bottom,
                    "amp_max": top,
                    "amp_gain": a,
                    "amp_rate": b,
                }
            )
        else:
            out.append(
                {
                    **plain,
                    "osc": plain["osc"] * shrink,
                    "adaptive": dict(amplitude_min=bottom, amplitude_max=top, midpoint=a, sensitivity=b),
                }
            )
    return out


OWN_KNOBS = {  # the two extra knobs of each adaptive method's grid, (first, second) pairs
    "es adaptive": list(itertools.product((0.0, 0.5), (0.1, 0.3))),  # amp_gain, amp_rate
    "cernml adaptive": list(itertools.product((0.3, 0.15), (7.0, 14.0))),  # midpoint, sensitivity (defaults first)
}


REFINE_GAIN = (2 / 3, 1.0, 1.5)  # factors on the phase gain (k, cernml's gain)
REFINE_STEP = (1 / math.sqrt(2), 1.0, math.sqrt(2))  # on the dither amplitude: α × s², cernml's oscillation × s


def refine_grid(method: str, best: dict) -> list[dict]:
    """The 9 neighbours of a grid's best point, the same factors for every method: its phase gain and its dither
    amplitude each scaled down, kept and scaled up — a grid's best point can lie on the grid's edge."""
    out = []
    for g, s in itertools.product(REFINE_GAIN, REFINE_STEP):
        if method.startswith("es "):
            out.append({**best, "k": best["k"] * g, "alpha": best["alpha"] * s**2})
        else:
            out.append({**best, "gain": best["gain"] * g, "osc": best["osc"] * s})
    return out


def refine(method: str, best: dict, problem: Problem, seeds: list[int], pool, rounds: int = 3) -> tuple:
    """:func:`refine_grid` around ``best`` until its centre wins (a local optimum at the refinement's resolution),
    at most ``rounds`` times: the refined point, its score and the number of rounds run."""
    done = 0
    while done < rounds:
        done += 1
        grid = refine_grid(method, best)
        best, found = tune(method, grid, problem, seeds, pool)
        if best is grid[len(grid) // 2]:  # the centre: factors 1 and 1
            break
    return best, found, done


PER_PARAMETER = "es adaptive, α each"
PINNED = "es adaptive, A = amp_max"  # on a faster drift: the adaptive ES with its amplitude held at amp_max
HOLD = "hold"  # the do-nothing baseline: θ stays at the start point
OWN_GRID = "es own grid"  # the best of the project's adaptive grid and its refinement
FROM_CERNML = "es cernml's values"  # the project's ES given cernml adaptive's tuned values, not its own


def from_cernml(cernml_adaptive: dict, n_params: int) -> dict:
    """The project's adaptive ES with cernml adaptive's tuned values translated, none tuned for it: cernml's gain
    as k; its amplitude schedule (range, midpoint, sensitivity), driven by the measured cost as cernml's is
    (``amp_rate`` 1) and without a gain schedule (``amp_gain`` 0); its dither frequencies, ω_i Δt = r_i·2π /
    (sampling·1.75) with r_i spread linearly over [1, 1.75] as cernml's; and the paper's step √(α ω_i), whose
    mean over the ``n_params`` parameters is cernml's mean step ω_i Δt·oscillation_size (cernml's step grows
    with ω_i, the paper's with √ω_i), the same α for each parameter as cernml's size is. α is stated as the
    dither power of all parameters (``alpha_total``, as the adaptive ES's own grid states it): the returned
    ``alpha`` is ``n_params``·α, each of the ``n_params`` parameters gets α, and on another n the total carries
    over."""
    adaptive = cernml_adaptive["adaptive"]
    omega = 2 * math.pi / (cernml_adaptive["sampling"] * 1.75)  # ω_max Δt = 2π / sampling, at Δt = 1
    ratios = dither_ratios(n_params).numpy()  # cernml's linspace(1, 1.75, n), the project's default spread
    alpha = cernml_adaptive["osc"] ** 2 * omega * (ratios.mean() / np.sqrt(ratios).mean()) ** 2
    return dict(
        alpha=float(alpha) * n_params,
        alpha_total=True,
        k=cernml_adaptive["gain"],
        omega=omega,
        amplitude="adaptive",
        amp_target=1.0,
        amp_min=adaptive["amplitude_min"],
        amp_max=adaptive["amplitude_max"],
        amp_midpoint=adaptive["midpoint"],
        amp_sensitivity=adaptive["sensitivity"],
        amp_rate=1.0,
        amp_gain=0.0,
    )


def per_parameter(adaptive: dict, n_params: int) -> dict:
    """The tuned adaptive ES with its α_i fixed per parameter (what it is on the tuned problem) instead of split
    over the parameters: on another n it shows what ``alpha_total`` carries over."""
    return {**adaptive, "alpha": adaptive["alpha"] / n_params, "alpha_total": False}


def pinned(adaptive: dict) -> dict:
    """The tuned adaptive ES with A held at amp_max (amp_min = amp_max): every step as large as its bound
    Δt·amp_max·√(α_i ω_i) allows — what the amplitude schedule could give at most on a drift too fast for it."""
    return {**adaptive, "amp_min": adaptive["amp_max"]}


def variants(problem: Problem) -> dict[str, Problem]:
    """The problems not tuned for, by the name ``--variants`` takes."""
    return {
        "n10": replace(problem, n=10),
        "n40": replace(problem, n=40),
        "noise3": replace(problem, noise=0.03),
        "drift_half": replace(problem, drift=0.5),
        "drift2": replace(problem, drift=2.0),
    }


VARIANTS = tuple(variants(Problem()))


def mean_j(method: str, params: dict, problem: Problem, scenario: str, seeds: list[int]) -> float:
    """Mean J of one scenario over its evaluations and ``seeds``."""
    return float(trajectories(method, params, problem, scenario, seeds)[1].mean())


def score(method: str, params: dict, problem: Problem, seeds: list[int]) -> float:
    """Mean J averaged over the three scenarios (the tuning criterion)."""
    return float(np.mean([mean_j(method, params, problem, s, seeds) for s in SCENARIOS]))


def tune(method: str, grid: list[dict], problem: Problem, seeds: list[int], pool) -> tuple[dict, float]:
    """The grid point with the best score."""
    scores = list(
        progress(
            pool.map(score, [method] * len(grid), grid, [problem] * len(grid), [seeds] * len(grid)),
            len(grid),
            f"tune {method}",
        )
    )
    best = int(np.argmax(scores))
    return grid[best], scores[best]


# --- speed ----------------------------------------------------------------------------------------------------


def speed_calls(tuned: dict[str, dict], n: int) -> dict[str, tuple]:
    """Per method: one call at batch 1 and, for the project's ES, one at batch 1024 (``None`` for the libraries,
    which step one instance per env)."""
    import cernml.extremum_seeking as ces
    import pandas as pd
    from xopt.generators.sequential.extremumseeking import ExtremumSeekingGenerator
    from xopt.vocs import VOCS

    calls = {}
    for method in ("es plain", "es adaptive"):
        cfg = ESConfig(n_params=n, form="parameter", dt=1.0, normalize=True, low=-1.0, high=1.0, **tuned[method])
        es = BoundedES(cfg)
        # bench_es's primed state without its supervisor and warm start: this benchmark's ES runs without them
        tds = [es_state(batch, n, es).exclude(keys.BETA, keys.ACTION_RL) for batch in (1, 1024)]
        calls[method] = (lambda es=es, td=tds[0]: es(td)), (lambda es=es, td=tds[1]: es(td))
    for method in ("cernml plain", "cernml adaptive"):
        p = dict(tuned[method])
        adaptive = p.pop("adaptive", None)
        seeker = ces.ExtremumSeeker(
            gain=-p["gain"],
            oscillation_size=p["osc"],
            oscillation_sampling=p["sampling"],
            adaptive_amplitude=None if adaptive is None else ces.AdaptiveAmplitude(cost_target=1.0, **adaptive),
        )
        step = ces.Step(np.zeros(n), bounds=(-np.ones(n), np.ones(n)))
        calls[method] = (lambda seeker=seeker, step=step: seeker.calc_next_step(step, cost=0.5)), None
    names = [f"x{i}" for i in range(n)]
    vocs = VOCS(variables={k: [-1.0, 1.0] for k in names}, objectives={"f": "MAXIMIZE"})
    gen = ExtremumSeekingGenerator(vocs=vocs, k=tuned["xopt"]["k"], oscillation_size=tuned["xopt"]["osc"])
    gen.add_data(pd.DataFrame([{**{k: 0.0 for k in names}, "f": 0.5}]))

    def ask_tell():
        candidate = gen.generate(1)[0]
        gen.add_data(pd.DataFrame([{**candidate, "f": 0.5}]))

    calls["xopt"] = ask_tell, None
    return calls


def speed(tuned: dict[str, dict], n: int, repeats: int, outer: int = 5) -> dict[str, dict[str, float]]:
    """Medians over ``outer`` repeats of µs per call at batch 1, µs per env-step at batch 1024 (the libraries:
    their batch-1 call, one instance per env) and the batch-1 ratio to cernml plain's call timed right before it;
    each figure is the best of several short rounds (:func:`bench_es.best_of`)."""
    calls = speed_calls(tuned, n)
    samples = {method: [] for method in calls}
    for _ in range(outer):
        for method, (one, many) in calls.items():
            slow = method == "xopt"  # ~ms per ask/tell
            base = best_of(calls["cernml plain"][0], repeats, rounds=8)  # right before: the machine's speed drifts
            b1 = (
                base
                if method == "cernml plain"
                else best_of(one, max(3, repeats // 100) if slow else repeats, rounds=3 if slow else 8)
            )
            b1024 = b1 if many is None else best_of(many, max(3, repeats // 100), rounds=8) / 1024
            samples[method].append((b1 * 1e6, b1024 * 1e6, b1 / base))
    names = ("us_per_call_b1", "us_per_env_step_b1024", "b1_ratio_to_cernml_plain")
    return {
        method: {name: statistics.median(column) for name, column in zip(names, zip(*rows))}
        for method, rows in samples.items()
    }


# --- report ---------------------------------------------------------------------------------------------------

CURVES = "J"  # evaluate_one's key of the per-seed J curves (for the figure; left out of the JSON report)


def evaluate_one(method: str, params: dict, problem: Problem, scenario: str, seeds: list[int]) -> dict:
    """``{"summary": {metric: (mean, half-width, seeds)}, "per_seed": {metric: [value per seed]}, CURVES: J}``,
    J the noise-free value of every evaluated point (seeds × evaluations, for the figure; not in the report)."""
    inst, value, dist = trajectories(method, params, problem, scenario, seeds)
    found = metrics(inst, value, dist)
    return {
        "summary": {m: ci95(v) for m, v in found.items()},
        "per_seed": {m: v.tolist() for m, v in found.items()},
        CURVES: value,
    }


def progress(results, total: int, desc: str):
    """``results`` (an iterator) with a progress bar on a terminal."""
    from tqdm.auto import tqdm

    return tqdm(results, total=total, desc=desc, leave=False, disable=None)


def reported(table: dict) -> dict:
    """``table`` for the JSON report: keys ``"scenario/method"``, without the curves."""
    return {f"{s}/{m}": {k: v for k, v in r.items() if k != CURVES} for (s, m), r in table.items()}


def plot(table: dict, problem: Problem, path: Path) -> None:
    """Noise-free J against evaluations per method, one panel per scenario (mean over seeds, band min..max), the
    drift's window shaded and the jump marked."""
    from esdrl.harness.figures import mean_with_band, plt, save

    scenarios = list(dict.fromkeys(s for s, _ in table))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(5 * len(scenarios), 4), sharey=True, squeeze=False)
    t = torch.arange(problem.evals)
    for ax, scenario in zip(axes[0], scenarios):
        for (s, method), row in table.items():
            if s == scenario:
                mean_with_band(ax, t, torch.from_numpy(row[CURVES]), method)
        inst = problem.instance(scenario, 0)
        if scenario == "drift":
            ax.axvspan(*inst.drift_window, color="0.9", zorder=0, label="drift")
        if scenario == "jump":
            ax.axvline(inst.jump_at, color="k", lw=0.8, ls="--", label="jump")
        ax.axhline(REACH, color="0.5", lw=0.6, ls=":")
        ax.set_title(f"{scenario} (n = {problem.n}, noise {problem.noise})")
        ax.set_xlabel("evaluations")
        ax.set_ylim(0, 1.02)
    axes[0, 0].set_ylabel("J of the evaluated point (noise-free)")
    axes[0, -1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    save(fig, path)


def evaluate(
    tuned: dict, problem: Problem, seeds: list[int], xopt_seeds: list[int], pool, scenarios: tuple = SCENARIOS
) -> dict:
    tasks = [(scenario, method) for scenario in scenarios for method in tuned]
    rows = pool.map(
        evaluate_one,
        [m for _, m in tasks],
        [tuned[m] for _, m in tasks],
        [problem] * len(tasks),
        [s for s, _ in tasks],
        [xopt_seeds if m == "xopt" else seeds for _, m in tasks],
    )
    return dict(
        zip(tasks, progress(rows, len(tasks), f"evaluate n={problem.n}, noise={problem.noise}, drift={problem.drift}"))
    )


PAIRED = {
    "static": ("evals_to_0.9", "final_J"),
    "drift": ("final_J", "rms_dist_drift"),  # the targets
    "jump": ("final_J", "recovery_evals"),
}


def print_paired(table: dict, ours: str = "es adaptive") -> None:
    """``ours`` − each library, seed by seed on the same instances (mean ± 95 % CI over the seeds where both
    are finite; fewer evaluations and distance are better, a higher final J is)."""
    print(f"\npaired over seeds, {ours} − library:")
    for (scenario, method), row in table.items():
        if not method.startswith(("cernml", "xopt")):
            continue
        mine = table[(scenario, ours)]["per_seed"]
        cells = []
        for metric in PAIRED[scenario]:
            n, mean, half = paired_mean_ci(mine[metric], row["per_seed"][metric])  # common seeds
            cells.append(f"{metric} {mean:+.3f} ± {half:.3f} [{n}]")
        print(f"{scenario:>8} vs {method:<16} " + "; ".join(cells))


def print_table(title: str, table: dict) -> None:
    print(f"\n## {title}")
    for scenario in dict.fromkeys(s for s, _ in table):
        rows = {m: r["summary"] for (s, m), r in table.items() if s == scenario}
        columns = list(next(iter(rows.values())))
        print(f"\n{scenario:>12} | " + " | ".join(f"{c:>22}" for c in columns))
        for method, row in rows.items():
            cells = []
            for c in columns:
                mean, half, count = row[c]
                seeds = "" if c not in ("evals_to_0.9", "recovery_evals") else f" [{count}]"
                cells.append(f"{mean:9.3f} ± {half:7.3f}{seeds:>4}" if not math.isnan(mean) else f"{'never':>22}")
            print(f"{method:>20} | " + " | ".join(cells))


def print_speed(speeds: dict) -> None:
    print("\n## speed (same run; libraries: one instance per env; medians of 5 repeats, each the best of short rounds)")
    for method, row in speeds.items():
        print(f"{method:>16}: " + ", ".join(f"{k} {v:.2f}" for k, v in row.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--xopt-seeds", type=int, default=5, help="Xopt's ask/tell costs ~ms per step")
    parser.add_argument("--tune-seeds", type=int, default=3)
    parser.add_argument("--variant-seeds", type=int, default=5, help="seeds 0… of the problems not tuned for")
    parser.add_argument("--evals", type=int, default=800)
    parser.add_argument(
        "--variants",
        nargs="*",
        choices=VARIANTS,
        default=None,
        metavar="NAME",
        help=f"also the problems not tuned for: all, or those named ({', '.join(VARIANTS)})",
    )
    parser.add_argument(
        "--variant-evals",
        type=int,
        default=None,
        help="their evaluations (default: --evals); the drift window and the jump keep their place "
        "as fractions of the run, so a longer run drifts slower per evaluation",
    )
    parser.add_argument("--repeats", type=int, default=200, help="calls per timing round (speed)")
    parser.add_argument(
        "--speed-only",
        default=None,
        metavar="JSON",
        help="only the speed, with the tuned parameters of an earlier --json report",
    )
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--json", default=None, help="write all numbers here")
    parser.add_argument(
        "--figure", type=Path, default=None, metavar="PNG", help="draw the tuned problem's J against evaluations here"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    problem = Problem(evals=args.evals)
    print(f"CPU: {cpu_model()}; torch threads 1; {problem}")
    if args.speed_only:
        with open(args.speed_only) as f:
            print_speed(speed(json.load(f)["tuned"], problem.n, args.repeats))
        return
    tune_seeds = list(range(1000, 1000 + args.tune_seeds))
    with ProcessPoolExecutor(args.jobs) as pool:
        tuned, scores = {}, {}
        for method, grid in PLAIN_GRIDS.items():
            tuned[method], scores[method] = tune(method, grid, problem, tune_seeds, pool)
        for method, plain in (("es adaptive", "es plain"), ("cernml adaptive", "cernml plain")):
            grid = adaptive_grid(method, tuned[plain], problem.n)
            tuned[method], scores[method] = tune(method, grid, problem, tune_seeds, pool)
        for method in list(tuned):  # every grid's best, refined the same way
            tuned[method], scores[method], rounds = refine(method, tuned[method], problem, tune_seeds, pool)
            print(f"refined {method}: {rounds} round(s) of {len(REFINE_GAIN) * len(REFINE_STEP)} points", flush=True)
        # the adaptive ES: the better scoring of its own tuned values and cernml adaptive's, translated
        candidates = {OWN_GRID: tuned["es adaptive"], FROM_CERNML: from_cernml(tuned["cernml adaptive"], problem.n)}
        candidate_scores = {
            OWN_GRID: scores["es adaptive"],
            FROM_CERNML: score("es adaptive", candidates[FROM_CERNML], problem, tune_seeds),
        }
        chosen = max(candidate_scores, key=candidate_scores.get)
        runner_up = next(name for name in candidates if name != chosen)
        tuned["es adaptive"], scores["es adaptive"] = candidates[chosen], candidate_scores[chosen]
        tuned["xopt"], scores["xopt"] = xopt_params(tuned["cernml plain"]), math.nan
        tuned[HOLD], scores[HOLD] = {}, math.nan
        for method in tuned:
            print(f"tuned {method:>16}: {tuned[method]} (mean J over scenarios {scores[method]:.4f})", flush=True)
        print(
            f"es adaptive = {chosen} (mean J {candidate_scores[chosen]:.4f}); row {runner_up!r}: "
            f"{candidates[runner_up]} (mean J {candidate_scores[runner_up]:.4f})",
            flush=True,
        )
        seeds, xopt_seeds = list(range(args.seeds)), list(range(args.xopt_seeds))
        report = {
            "problem": problem.__dict__,
            "tuned": tuned,
            "es_adaptive_from": chosen,
            "runner_up": {runner_up: candidates[runner_up]},
            "tables": {},
        }
        ablation = {runner_up: candidates[runner_up]}
        table = evaluate({**tuned, **ablation}, problem, seeds, xopt_seeds, pool)
        print_table(
            f"tuned problem: n={problem.n}, noise={problem.noise}, drift={problem.drift} "
            f"(seeds: {len(seeds)}, xopt {len(xopt_seeds)}; [k] = seeds that reached 0.9)",
            table,
        )
        print_paired(table)
        print_paired(table, runner_up)
        report["tables"]["tuned"] = reported(table)
        if args.figure:
            plot(table, problem, args.figure)
            print(f"\nfigure: {args.figure}")
        if args.variants is not None:
            horizon = replace(problem, evals=args.variant_evals or problem.evals)
            named = variants(horizon)
            for variant in (named[name] for name in args.variants or VARIANTS):
                methods = {**{m: p for m, p in tuned.items() if m != "xopt"}, **ablation}  # Xopt: ~ms per ask/tell
                if variant.n != problem.n:
                    methods[PER_PARAMETER] = per_parameter(tuned["es adaptive"], problem.n)
                if variant.drift > problem.drift:
                    methods[PINNED] = pinned(tuned["es adaptive"])
                # a drift speed changes the drift scenario only
                scenarios = ("drift",) if replace(variant, drift=problem.drift) == horizon else SCENARIOS
                table = evaluate(methods, variant, list(range(args.variant_seeds)), xopt_seeds, pool, scenarios)
                title = f"n={variant.n}, noise={variant.noise}, drift={variant.drift}" + (
                    "" if variant.evals == problem.evals else f", evals={variant.evals}"
                )
                print_table(f"not tuned for: {title} (seeds {args.variant_seeds}; Xopt not run)", table)
                print_paired(table)
                print_paired(table, runner_up)
                report["tables"][title] = reported(table)
    report["speed"] = speeds = speed(tuned, problem.n, args.repeats)
    print_speed(speeds)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1, default=str)


if __name__ == "__main__":
    main()
