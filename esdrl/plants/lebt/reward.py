"""The paper's LEBT reward ("Reward Structure"), in SI units (metres, radians), batched over envs.

    <a>_+   = max(0, a),  r_band = r_max / 2,  r_tt^2 = r_max^2 / 2
    P_env    = w_e (<Xbar - r_band>_+ + <Ybar - r_band>_+)                       (Xbar, Ybar: grid means, eq. avg)
    P_smooth = w_s (mean X'^2 + mean Y'^2)
    P_term   = w_r |X - Y| + w_w (|X'| + |Y'|) + w_t |X^2 + Y^2 - r_tt^2|        (at z = z_max)
    R        = 1 / (1 + P_env + P_smooth + P_term)  in (0, 1]

Inputs are the per-env diagnostics the kernel computes in its pass (``KVResult``); an env that failed has NaN
diagnostics and gets R = NaN here: what a failure costs (the paper's "large penalty") is the env layer's decision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from esdrl.errors import ConfigError
from esdrl.plants.lebt.kernel import KVResult


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the penalty terms, for inputs in metres and radians (w_e in 1/m, w_s in 1/rad^2, w_r in 1/m,
    w_w in 1/rad, w_t in 1/m^2).

    Defaults, measured with scripts/lebt_reward_calibration.py. Each weight prices a typical deviation of its
    term at ~0.1-0.3 of R's denominator, so that no single term dominates:

    - w_e = 1e3 /m: 1 mm of mean envelope above r_band = 12.7 mm costs 1 (a beam inside the band costs 0; the
      nominal beam averages 5.2 / 5.5 mm).
    - w_s = 2e3 /rad^2: the nominal beam has mean X'^2 + Y'^2 = 8.2e-5 rad^2 (rms slope ~6 mrad), costing 0.16.
      Every focusing channel pays this term, so it sets the best reachable R.
    - w_r = 100 /m: 1 mm of exit asymmetry |X - Y| costs 0.1.
    - w_w = 10 /rad: 10 mrad of exit slope |X'| + |Y'| costs 0.1.
    - w_t = 1e3 /m^2: the nominal beam leaves at X^2 + Y^2 = 3.7e-5 m^2 against r_tt^2 = 3.2e-4 m^2, costing 0.29:
      the main room for improvement over the nominal setting.

    Measured: the nominal setting scores R = 0.615 (P_smooth 0.16, P_term 0.46); the best of 1000 random +-10 %
    perturbations 0.69; a batched (1+256) evolution strategy from nominal (2e5 kernel solves, ~10 s) reaches
    R = 0.81-0.83 (seed-dependent) with P_term < 0.01 and P_smooth ~0.22 (exit X = Y = 12.7 mm, nearly parallel):
    a good tune lands in R ~ 0.8-0.9 and the nominal setting is clearly improvable.
    """

    w_e: float = 1.0e3
    w_s: float = 2.0e3
    w_r: float = 100.0
    w_w: float = 10.0
    w_t: float = 1.0e3

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v < 0:
                raise ConfigError(owner="RewardWeights", field=f.name, value=v, allowed="a finite number ≥ 0")


@dataclass(frozen=True)
class Penalty:
    """The three penalty terms per env, (B,) each; ``total`` = P and ``reward`` = 1/(1+P)."""

    env: np.ndarray
    smooth: np.ndarray
    term: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.env + self.smooth + self.term

    @property
    def reward(self) -> np.ndarray:
        return 1.0 / (1.0 + self.total)


def penalty(
    x_mean, y_mean, xp2_mean, yp2_mean, exit, r_max: float, weights: RewardWeights = RewardWeights()
) -> Penalty:
    """Penalty terms from the diagnostics: grid means of X, Y, X'^2, Y'^2 (B,) and ``exit`` (B, 4) =
    (X, Y, X', Y') at z_max, all in m / rad (numpy arrays, or anything ``np.asarray`` takes)."""
    exit = np.asarray(exit, dtype=np.float64)
    if exit.shape[-1] != 4:
        raise ValueError(f"exit: last axis must be (X, Y, X', Y') at z_max, got shape {exit.shape}")
    x, y, xp, yp = exit[..., 0], exit[..., 1], exit[..., 2], exit[..., 3]
    r_band = 0.5 * r_max
    r_tt2 = 0.5 * r_max**2
    w = weights
    return Penalty(
        env=w.w_e * (np.maximum(np.asarray(x_mean) - r_band, 0.0) + np.maximum(np.asarray(y_mean) - r_band, 0.0)),
        smooth=w.w_s * (np.asarray(xp2_mean) + np.asarray(yp2_mean)),
        term=w.w_r * np.abs(x - y) + w.w_w * (np.abs(xp) + np.abs(yp)) + w.w_t * np.abs(x * x + y * y - r_tt2),
    )


def trajectory_diagnostics(traj) -> tuple[np.ndarray, ...]:
    """(x_mean, y_mean, xp2_mean, yp2_mean, exit) of trajectories ``traj`` (B, 4, N) = X, Y, X', Y' on the grid:
    the grid means of eq. avg and the state at z_max, in float64; ``penalty(*trajectory_diagnostics(t), ...)``.
    The kernel computes the same numbers in its pass (``KVResult``); this is for trajectories from elsewhere."""
    t = np.asarray(traj, dtype=np.float64)
    if t.ndim != 3 or t.shape[1] != 4:
        raise ValueError(f"traj: must have shape (B, 4, N) [X, Y, X', Y'], got {t.shape}")
    return t[:, 0].mean(-1), t[:, 1].mean(-1), (t[:, 2] ** 2).mean(-1), (t[:, 3] ** 2).mean(-1), t[:, :, -1]


def reward(result: KVResult, r_max: float, weights: RewardWeights = RewardWeights()) -> np.ndarray:
    """R = 1/(1+P) per env (B,) from a ``KVResult``; NaN for envs whose solve failed."""
    return penalty(result.x_mean, result.y_mean, result.xp2_mean, result.yp2_mean, result.exit, r_max, weights).reward
