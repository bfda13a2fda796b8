"""The paper's claims, each judged on the metrics its study wrote: the measured value as a mean ± 95 % t-interval
over seeds (or episodes), and a verdict.

A claim *holds* when the whole interval lies on the side the paper states (a paired difference for "A beats B",
on the same seeds or episodes); it *does not hold* when the interval reaches the other side or includes the bound;
it is *not comparable* when its study did not run or the metric is undefined (fewer than two finite values, a
missing window). Every judgement reads only the study's ``metrics.json`` (its ``per_seed``/``per_episode`` values),
so a report can be rebuilt, and checked, from the files alone.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

from esdrl.stats import format_interval, mean_ci, paired_mean_ci

HOLDS, FAILS, NOT_COMPARABLE = "holds", "does not hold", "not comparable"


@dataclass(frozen=True)
class Finding:
    """One claim's measured value (text), verdict and the sentence saying why."""

    value: str
    verdict: str
    why: str


@dataclass(frozen=True)
class Claim:
    """A claim of the paper: where it is made, what it says (quoted briefly), and how its study's metrics judge it."""

    id: str
    study: str
    section: str
    quote: str
    paper: str  # what the paper gives for it: a value, or the statement its figure makes
    judge: Callable[[dict], Finding]

    def finding(self, studies: dict) -> dict:
        """The claim and its finding as a row of the report (``studies``: experiment name → its metrics.json)."""
        row = {"id": self.id, "study": self.study, "section": self.section, "claim": self.quote, "paper": self.paper}
        if self.study not in studies:
            found = Finding("—", NOT_COMPARABLE, f"the {self.study} study did not run")
        else:
            try:
                found = self.judge(studies[self.study])
            except MissingMetric as missing:
                found = Finding("—", NOT_COMPARABLE, str(missing))
        return {**row, **asdict(found)}


class MissingMetric(LookupError):
    """A metric a claim needs is not in its study's results (a controller or window that was not run)."""


def _values(raw: Sequence) -> list[float]:
    return [math.nan if v is None else float(v) for v in raw]


def _format(n: int, mean: float, half: float, unit: str = "", signed: bool = False) -> str:
    if n == 0:
        return "undefined"
    return f"{format_interval(mean, half, unit, signed)} (n={n})"


def bound_finding(values: Sequence[float], bound: float, above: bool, what: str, unit: str = "") -> Finding:
    """``what`` (per seed or episode) lies above (``above``) or below ``bound``: the whole 95 % interval must."""
    n, mean, half = mean_ci(_values(values))
    value = _format(n, mean, half, unit)
    if n < 2:
        return Finding(value, NOT_COMPARABLE, f"{what}: fewer than two finite values give no interval")
    low, high = mean - half, mean + half
    side = "above" if above else "below"
    if (low > bound) if above else (high < bound):
        return Finding(value, HOLDS, f"{what}: the whole 95 % interval lies {side} {bound:g}{unit}")
    return Finding(
        value, FAILS, f"{what}: the 95 % interval [{low:.3g}, {high:.3g}] does not lie {side} {bound:g}{unit}"
    )


def paired_finding(
    a: Sequence[float], b: Sequence[float], a_name: str, b_name: str, what: str, higher_is_claimed: bool, unit: str = ""
) -> Finding:
    """``a − b`` on the same seeds or episodes (pairs where both are finite): the paper claims it is positive
    (``higher_is_claimed``) or negative; the whole interval must say so."""
    n, mean, half = paired_mean_ci(_values(a), _values(b))
    value = f"{a_name} − {b_name} {what}: {_format(n, mean, half, unit, signed=True)}"
    if n < 2:
        return Finding(value, NOT_COMPARABLE, f"fewer than two {what} pairs give no interval")
    low, high = mean - half, mean + half
    sign = ">" if higher_is_claimed else "<"
    if (low > 0) if higher_is_claimed else (high < 0):
        return Finding(value, HOLDS, f"paired over {n}: the whole 95 % interval is {sign} 0")
    where = "includes 0" if low <= 0 <= high else f"is {'<' if higher_is_claimed else '>'} 0"
    return Finding(value, FAILS, f"paired over {n}: the 95 % interval [{low:.3g}, {high:.3g}] {where}")


def all_hold(findings: Sequence[Finding]) -> Finding:
    """Several findings that together make one claim: it holds only if each does (the values joined)."""
    value = "; ".join(f.value for f in findings)
    for verdict in (NOT_COMPARABLE, FAILS):
        failing = [f.why for f in findings if f.verdict == verdict]
        if failing:
            return Finding(value, verdict, "; ".join(failing))
    return Finding(value, HOLDS, "; ".join(f.why for f in findings))


# --- reading the studies' metrics.json ------------------------------------------------------------------------


def scalar_values(result: dict, controller: str, f: float, metric: str) -> list[float]:
    """Per-seed ``metric`` of ``controller`` at frequency ``f`` (scalar_tv's metrics.json)."""
    try:
        return _values(result["metrics"][controller][f"f={f:g}"][metric]["per_seed"])
    except KeyError as err:
        raise MissingMetric(f"scalar_tv has no {controller} at f={f:g} ({metric})") from err


def f_low_high(result: dict) -> tuple[float, float]:
    fs = [float(f) for f in result["f_values"]]
    if len(fs) < 2:
        raise MissingMetric(f"scalar_tv ran one frequency ({fs}); the claims compare a low and a high f")
    return min(fs), max(fs)


def lebt_values(result: dict, controller: str, metric: str) -> list[float]:
    """Per-seed ``metric`` of ``controller`` (lebt_robustness's metrics.json)."""
    try:
        return _values(result["metrics"][controller][metric]["per_seed"])
    except KeyError as err:
        raise MissingMetric(f"lebt_robustness has no {metric} of {controller}") from err


def lebt_window(result: dict, controller: str, kind: str, first: int, last: int) -> list[float]:
    """Per-seed mean (``kind="mean"``) or minimum reward of ``controller`` over steps [first, last): the study's
    window [first, last) itself, else its windows (``experiment.windows``) that tile it."""
    exact = f"{kind}_reward_steps_{first}_{last}"
    if exact in result["metrics"].get(controller, {}):
        return lebt_values(result, controller, exact)
    windows = sorted(
        (int(a), int(b))
        for a, b in (
            k.removeprefix(f"{kind}_reward_steps_").split("_")
            for k in result["metrics"].get(controller, {})
            if k.startswith(f"{kind}_reward_steps_")
        )
    )
    tiles = [(a, b) for a, b in windows if first <= a and b <= last]
    if sum(b - a for a, b in tiles) != last - first:
        raise MissingMetric(f"experiment.windows of lebt_robustness do not tile steps [{first}, {last})")
    per_tile = [(b - a, lebt_values(result, controller, f"{kind}_reward_steps_{a}_{b}")) for a, b in tiles]
    seeds = range(len(per_tile[0][1]))
    if kind == "mean":
        return [sum(w * v[i] for w, v in per_tile) / (last - first) for i in seeds]
    return [min(v[i] for _, v in per_tile) for i in seeds]


def lebt_window_share(result: dict, controller: str, first: int, last: int) -> list[float]:
    """Per-seed share of steps in ES mode of ``controller`` over the study's window [first, last)."""
    return lebt_values(result, controller, f"es_share_steps_{first}_{last}")


def fetch_values(result: dict, controller: str, metric: str) -> list[float]:
    """Per-episode ``metric`` of ``controller`` (fetch_moving_goal's metrics.json)."""
    try:
        return _values(result["per_episode"][controller][metric])
    except KeyError as err:
        raise MissingMetric(f"fetch_moving_goal has no {metric} of {controller}") from err


NAMES = {"drl": "DRL", "rl": "RL", "es": "ES", "es_warm": "ES warm", "esdrl": "ES-DRL", "zero_action": "zero action"}
"""How the claims name each controller of the studies' results."""


def versus_each(
    result: dict,
    values: Callable,
    subject: str,
    metric: str,
    others: Sequence[str],
    what: str,
    higher_is_claimed: bool,
    unit: str = "",
) -> Finding:
    """``subject`` beats each of ``others`` on ``metric`` (``values(result, controller, metric)``, paired)."""
    return all_hold(
        [
            paired_finding(
                values(result, subject, metric),
                values(result, other, metric),
                NAMES[subject],
                NAMES[other],
                what,
                higher_is_claimed,
                unit,
            )
            for other in others
        ]
    )


# --- the claims -----------------------------------------------------------------------------------------------

FIG1 = "Motivating Example (Fig. 1)"
LEBT = "Simulation Results (Fig. combined)"
ROBOT = "Robot task with time-varying goal"


def _v_threshold(result: dict) -> float:
    return float(result.get("v_threshold", 0.9))


def es_maximises_low_f(r: dict) -> Finding:
    low, _ = f_low_high(r)
    return bound_finding(
        scalar_values(r, "es", low, "mean_v_last_half"),
        _v_threshold(r),
        True,
        f"ES mean V over the last half at f={low:g} Hz",
    )


def rl_reaches_but_leaves_low_f(r: dict) -> Finding:
    low, _ = f_low_high(r)
    first = scalar_values(r, "drl", low, "time_to_v_above")
    reached = sum(math.isfinite(v) for v in first)
    reach = Finding(
        f"DRL reached V > {_v_threshold(r):g} in {reached}/{len(first)} seeds",
        HOLDS if reached == len(first) else FAILS,
        f"DRL reached V > {_v_threshold(r):g} in {reached} of {len(first)} seeds",
    )
    stays = paired_finding(
        scalar_values(r, "drl", low, "mean_v_last_half"),
        scalar_values(r, "es", low, "mean_v_last_half"),
        "DRL",
        "ES",
        "mean V, last half",
        False,
    )
    return all_hold([reach, stays])


def rl_degrades_high_f(r: dict) -> Finding:
    _, high = f_low_high(r)
    return paired_finding(
        scalar_values(r, "drl", high, "mean_v_last_half"),
        scalar_values(r, "es", high, "mean_v_last_half"),
        "DRL",
        "ES",
        f"mean V, last half, f={high:g} Hz",
        False,
    )


def es_ascends_high_f(r: dict) -> Finding:
    _, high = f_low_high(r)
    return bound_finding(
        scalar_values(r, "es", high, "mean_v_last_half"),
        _v_threshold(r),
        True,
        f"ES mean V over the last half at f={high:g} Hz",
    )


def kv_within_aperture(r: dict) -> Finding:
    r_max = float(r.get("r_max_mm", 25.4))
    peak = max(float(r["x_peak_mm"]), float(r["y_peak_mm"]))
    ok = r["status"] == "OK" and peak < r_max
    return Finding(
        f"peak envelope {peak:.3g} mm (solve {r['status']})",
        HOLDS if ok else FAILS,
        f"one deterministic solve: the peak of max(X, Y) is {'below' if ok else 'not below'} r_max = {r_max:g} mm",
    )


def drl_high_until_160(r: dict) -> Finding:
    return bound_finding(
        lebt_window(r, "drl", "mean", 0, 160), 0.7, True, "DRL mean reward, steps 0–160 (≈ 0.8 read as ≥ 0.7)"
    )


def drl_degrades_on_plateau(r: dict) -> Finding:
    return paired_finding(
        lebt_values(r, "drl", "plateau_mean_reward"),
        lebt_window(r, "drl", "mean", 0, 160),
        "DRL plateau",
        "DRL steps 0–160",
        "mean reward",
        False,
    )


HANDOFF_STEPS = (140, 180)
"""Where the paper's first hand-off lies: DRL is good "up to ~step 160" and the supervisor hands off as it degrades."""


def supervisor_hands_off(r: dict) -> Finding:
    handoffs = lebt_values(r, "esdrl", "handoffs_to_es")
    seeds = sum(v > 0 for v in handoffs if math.isfinite(v))
    first = sorted(v for v in lebt_values(r, "esdrl", "first_es_step") if math.isfinite(v))
    median = statistics.median(first) if first else math.nan
    lo, hi = HANDOFF_STEPS
    ok = seeds == len(handoffs) and lo <= median <= hi
    return Finding(
        f"hand-offs to ES in {seeds}/{len(handoffs)} beams; median first hand-off at step {median:g}",
        HOLDS if ok else FAILS,
        f"the supervisor (eq. beta) handed off in {seeds} of {len(handoffs)} beams, the median first time "
        f"at step {median:g} ({'inside' if lo <= median <= hi else 'outside'} [{lo}, {hi}], where DRL "
        "degrades)",
    )


def drl_recovers(r: dict) -> Finding:
    return bound_finding(
        lebt_window_share(r, "esdrl", 400, 500),
        0.5,
        False,
        "ES-DRL's share of steps in ES mode over steps 400–500 (β back toward 1)",
    )


def esdrl_above_06(r: dict) -> Finding:
    return bound_finding(
        lebt_window(r, "esdrl", "min", 200, 400),
        0.6,
        True,
        "ES-DRL minimum reward over the plateau and the return ramp (steps 200–400)",
    )


def warm_start_transient(r: dict) -> Finding:
    return paired_finding(
        lebt_window(r, "es_warm", "mean", 0, 100),
        lebt_window(r, "es", "mean", 0, 100),
        "ES warm",
        "ES",
        "mean reward, steps 0–100",
        True,
    )


def esdrl_highest(r: dict) -> Finding:
    return versus_each(r, lebt_values, "esdrl", "mean_reward", ("drl", "es", "es_warm"), "mean reward", True)


def esdrl_most_stable(r: dict) -> Finding:
    return versus_each(r, lebt_values, "esdrl", "min_reward", ("drl", "es", "es_warm"), "minimum reward", True)


def rl_stagnates_away(r: dict) -> Finding:
    return bound_finding(
        fetch_values(r, "rl", "final_d2_m"),
        float(r.get("success_distance_m", 0.05)),
        True,
        "RL final block-to-goal distance d2",
        " m",
    )


def es_finds_push(r: dict) -> Finding:
    return paired_finding(
        fetch_values(r, "es", "fraction_d2_below"),
        fetch_values(r, "zero_action", "fraction_d2_below"),
        "ES",
        "zero action",
        "share of steps with d2 < 5 cm",
        True,
    )


def es_longer_path(r: dict) -> Finding:
    return paired_finding(
        fetch_values(r, "es", "path_length_m"),
        fetch_values(r, "esdrl", "path_length_m"),
        "ES",
        "ES-DRL",
        "end-effector path length",
        True,
        " m",
    )


def esdrl_reaches_sooner(r: dict) -> Finding:
    return versus_each(
        r,
        fetch_values,
        "esdrl",
        "steps_to_pushed_d2_below",
        ("rl", "es"),
        "steps to the first pushed d2 < 5 cm (episodes where both got there)",
        False,
    )


def esdrl_beats_both(r: dict) -> Finding:
    return versus_each(r, fetch_values, "esdrl", "final_d2_m", ("rl", "es"), "final d2", False, " m")


CLAIMS: tuple[Claim, ...] = (
    Claim(
        "fig1-es-low",
        "scalar_tv",
        FIG1,
        "at low f, ES successfully maximizes V(x) by driving x → 0",
        "V → 1 (x → 0) at the low f (Fig. 1a); judged as mean V over the last half > 0.9",
        es_maximises_low_f,
    ),
    Claim(
        "fig1-rl-low",
        "scalar_tv",
        FIG1,
        "at low f, the RL policy can reach the maximizer but fails to remain there",
        "RL reaches V ≈ 1, then V falls as b(t) drifts (Fig. 1a); judged: reached V > 0.9, and below ES over "
        "the last half",
        rl_reaches_but_leaves_low_f,
    ),
    Claim(
        "fig1-rl-high",
        "scalar_tv",
        FIG1,
        "as the drift rate increases, the V that RL attains degrades (below ES)",
        "RL's V degrades at the high f, ES's does not (Fig. 1b); judged: RL − ES < 0",
        rl_degrades_high_f,
    ),
    Claim(
        "fig1-es-high",
        "scalar_tv",
        FIG1,
        "ES continues to ascend V even as the control direction flips (high f)",
        "ES keeps V high while b(t) flips sign (Fig. 1b); judged as mean V over the last half > 0.9",
        es_ascends_high_f,
    ),
    Claim(
        "kv-nominal",
        "lebt_kv",
        "Simulator (Fig. Beam_KV)",
        "the nominal setting transports the beam inside r_max",
        "the example solution stays inside r_max = 25.4 mm (Fig. Beam_KV)",
        kv_within_aperture,
    ),
    Claim(
        "lebt-drl-early",
        "lebt_robustness",
        LEBT,
        "standalone DRL maintains a high reward (≈ 0.8) up to ~step 160",
        "≈ 0.8 up to ~step 160 (judged as > 0.7)",
        drl_high_until_160,
    ),
    Claim(
        "lebt-drl-plateau",
        "lebt_robustness",
        LEBT,
        "as the spacing reaches 150 mm, the DRL reward degrades",
        "DRL's reward degrades once the spacing reaches 150 mm (plateau below steps 0–160)",
        drl_degrades_on_plateau,
    ),
    Claim(
        "lebt-handoff",
        "lebt_robustness",
        LEBT,
        "the supervisor hands control off to ES",
        "the supervisor hands off to ES as DRL degrades (~step 160): judged as every beam, median in [140, 180]",
        supervisor_hands_off,
    ),
    Claim(
        "lebt-handback",
        "lebt_robustness",
        LEBT,
        "when the spacing decreases and the perturbation weakens, the DRL policy recovers and β returns toward 1",
        "β returns toward 1 as the spacing falls to 100 mm: judged as ES share over 400–500 < 0.5",
        drl_recovers,
    ),
    Claim(
        "lebt-esdrl-06",
        "lebt_robustness",
        LEBT,
        "ES-DRL maintains rewards well above 0.6 throughout the plateau and the return ramp",
        "well above 0.6 over the plateau and the return ramp (judged: minimum > 0.6)",
        esdrl_above_06,
    ),
    Claim(
        "lebt-warm",
        "lebt_robustness",
        LEBT,
        "warm-starting ES with DRL actions improves transients over standalone ES",
        "warm-started ES has better transients than ES (judged: mean reward over 0–100 higher)",
        warm_start_transient,
    ),
    Claim(
        "lebt-esdrl-best",
        "lebt_robustness",
        LEBT,
        "ES-DRL achieves the highest reward over the full 500 steps",
        "ES-DRL highest over the 500 steps (above DRL, ES and ES warm)",
        esdrl_highest,
    ),
    Claim(
        "lebt-esdrl-stable",
        "lebt_robustness",
        LEBT,
        "ES-DRL's reward trajectory is the most stable (highest minimum)",
        "ES-DRL most stable (judged: highest minimum reward)",
        esdrl_most_stable,
    ),
    Claim(
        "robot-rl-stagnates",
        "fetch_moving_goal",
        ROBOT,
        "under the moving goal the RL policy's block stagnates away from the goal",
        "RL's block stagnates away from the moving goal (judged: final d2 > 5 cm)",
        rl_stagnates_away,
    ),
    Claim(
        "robot-es-pushes",
        "fetch_moving_goal",
        ROBOT,
        "ES eventually discovers a pushing direction",
        "ES eventually discovers a pushing direction (judged: more steps within 5 cm than doing nothing)",
        es_finds_push,
    ),
    Claim(
        "robot-es-path",
        "fetch_moving_goal",
        ROBOT,
        "ES needs a longer, more exploratory path than ES-DRL",
        "ES takes a longer, more exploratory path than ES-DRL (larger path length)",
        es_longer_path,
    ),
    Claim(
        "robot-esdrl-sooner",
        "fetch_moving_goal",
        ROBOT,
        "ES-DRL reaches the moving goal more quickly",
        "ES-DRL reaches the moving goal more quickly than RL and ES",
        esdrl_reaches_sooner,
    ),
    Claim(
        "robot-esdrl-best",
        "fetch_moving_goal",
        "Conclusions",
        "ES-DRL outperforms either method alone (final d2)",
        "ES-DRL outperforms either method alone (judged on the final d2)",
        esdrl_beats_both,
    ),
)


def judge_all(studies: dict, claims: Sequence[Claim] = CLAIMS) -> list[dict]:
    """Every claim's row (study, section, claim, value, verdict, why), given each study's metrics.json by name."""
    return [claim.finding(studies) for claim in claims]
