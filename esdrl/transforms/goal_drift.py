"""Time-varying FetchPush goal (paper Sec. "ES-DRL controller for Intermittent Contact robot task"):

    g_x(t) = g_x0 + R·sin(2πt/T),   g_y(t) = g_y0 + R·cos(2πt/T),   g_z fixed        (R = 0.10 m, T = 200 steps)

t is the plant's step counter ``("plant", "step")`` (steps since the env's reset). The state at step t carries g(t):
the reset output is rewritten to g(0), and before the step t → t+1 the input goal is set to g(t+1), the goal the
plant scores the resulting state against — so the plant's own outputs of that step (desired-goal slice of the
observation, d2, success, reward, objective) already use the moved goal and need no rewrite. (Unlike
:class:`esdrl.transforms.exogenous.ExogenousSchedule`, whose input holds over the coming interval: a goal acts
only where the state is scored, at the end of the step.) g_z is the plant's: the table-top height FetchPush gives
its goals.
"""

import math

import torch
from tensordict import TensorDictBase
from torchrl.envs import Transform

from esdrl import keys
from esdrl.errors import ConfigError
from esdrl.plants.fetch.env import BLOCK_KEY, D2_KEY, GOAL_KEY, GOAL_SLICE, GRIP_KEY, SUCCESS_KEY, table_top_bounds
from esdrl.plants.fetch.reward import push_terms

CENTRE_KEY = ("plant", "goal_centre")
"""The circle's centre (x, y) of each env's episode, with ``centre="episode"``."""
CENTRES = ("table", "episode")


def circle_goal_xy(step: torch.Tensor, centre, radius: float, period: float) -> torch.Tensor:
    """(g_x(t), g_y(t)) of the paper's formula for integer steps of shape (..., 1) about ``centre`` ((x, y), or a
    tensor (..., 2) per env); returns (..., 2) float64."""
    phase = 2 * math.pi * step.to(torch.float64) / period
    centre = torch.as_tensor(centre, dtype=torch.float64)
    return torch.cat(
        [centre[..., :1] + radius * torch.sin(phase), centre[..., 1:2] + radius * torch.cos(phase)], dim=-1
    )


class GoalDrift(Transform):
    """Moves ``("plant", "goal")`` around a circle of ``radius`` (m) and ``period`` (steps) about a centre.

    ``centre`` — the paper's "nominal center (g_x0, g_y0)", read two ways, or given:

    * ``"table"`` (default; also ``None``): the middle of the table top read from the MuJoCo model,
      (1.30, 0.75) m: the table spans x ∈ [1.05, 1.55], y ∈ [0.40, 1.10], so circles of radius up to 0.25 m about
      it stay on the table;
    * ``"episode"``: each episode's own initial goal, clipped so that the circle stays on the table top (kept per
      env under ``("plant", "goal_centre")``, written on reset);
    * ``(x, y)``: a fixed centre.

    A circle that would leave the table raises ``ValueError``.
    """

    def __init__(self, radius: float = 0.10, period: float = 200, centre="table"):
        super().__init__(in_keys=[], out_keys=[])
        _require(radius > 0 and math.isfinite(radius), "radius", "a finite number > 0 [m]", radius)
        _require(period > 0 and math.isfinite(period), "period", "a finite number > 0 [steps]", period)
        self.bounds = x_min, x_max, y_min, y_max = table_top_bounds()
        self.radius, self.period = float(radius), float(period)
        self.per_episode = centre == "episode"
        if self.per_episode:
            _require(
                2 * radius <= min(x_max - x_min, y_max - y_min),
                "radius",
                f"a circle that fits on the table top ({x_max - x_min:.3f} × {y_max - y_min:.3f} m)",
                radius,
            )
            self.centre = None
            return
        if centre is None or centre == "table":
            centre = ((x_min + x_max) / 2, (y_min + y_max) / 2)
        _require(not isinstance(centre, str), "centre", f"one of {CENTRES} or (x, y) [m]", centre)
        cx, cy = (float(c) for c in centre)
        on_table = x_min <= cx - radius and cx + radius <= x_max and y_min <= cy - radius and cy + radius <= y_max
        _require(
            on_table,
            "centre",
            f"a centre whose circle of radius={radius} stays on the table top "
            f"x ∈ [{x_min:.3f}, {x_max:.3f}], y ∈ [{y_min:.3f}, {y_max:.3f}] m",
            (cx, cy),
        )
        self.centre = (cx, cy)

    def episode_centre(self, goal: torch.Tensor) -> torch.Tensor:
        """The initial goals' (x, y) (..., 2), clipped so that the circle of ``radius`` stays on the table top."""
        x_min, x_max, y_min, y_max = self.bounds
        r = self.radius
        low = torch.tensor([x_min + r, y_min + r], dtype=torch.float64)
        high = torch.tensor([x_max - r, y_max - r], dtype=torch.float64)
        return torch.maximum(torch.minimum(goal[..., :2].to(torch.float64), high), low)

    def goal_at(self, step: torch.Tensor, goal: torch.Tensor, centre=None) -> torch.Tensor:
        """``goal`` (..., 3) with its x, y replaced by the circle at ``step`` (..., 1) about ``centre`` (default: the
        fixed one); z kept."""
        xy = circle_goal_xy(step, self.centre if centre is None else centre, self.radius, self.period).to(goal.dtype)
        return torch.cat([xy, goal[..., 2:]], dim=-1)

    def _centre_of(self, tensordict: TensorDictBase):
        return tensordict.get(CENTRE_KEY) if self.per_episode else None

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        goal = self.goal_at(tensordict.get(keys.PLANT_STEP) + 1, tensordict.get(GOAL_KEY), self._centre_of(tensordict))
        return tensordict.set(GOAL_KEY, goal)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        if self.per_episode:  # the centre stays the episode's
            next_tensordict.set(CENTRE_KEY, tensordict.get(CENTRE_KEY))
        return next_tensordict

    def transform_observation_spec(self, observation_spec):
        if self.per_episode:
            from torchrl.data import Unbounded

            goal = observation_spec[GOAL_KEY]
            observation_spec[CENTRE_KEY] = Unbounded(
                shape=(*goal.shape[:-1], 2), dtype=torch.float64, device=goal.device
            )
        return observation_spec

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        centre = None
        if self.per_episode:
            centre = self.episode_centre(tensordict_reset.get(GOAL_KEY))
            mask = None if tensordict is None else tensordict.get("_reset", None)
            old = None if tensordict is None else tensordict.get(CENTRE_KEY, None)
            if mask is not None and old is not None:  # a partial reset: the other envs keep their episode's centre
                centre = torch.where(mask.reshape(*centre.shape[:-1], 1), centre, old)
            tensordict_reset.set(CENTRE_KEY, centre)
        goal = self.goal_at(tensordict_reset.get(keys.PLANT_STEP), tensordict_reset.get(GOAL_KEY), centre)
        observation = tensordict_reset.get(keys.OBSERVATION).clone()
        observation[..., GOAL_SLICE] = goal
        terms = push_terms(tensordict_reset.get(GRIP_KEY), tensordict_reset.get(BLOCK_KEY), goal)
        return tensordict_reset.update(
            {
                GOAL_KEY: goal,
                keys.OBSERVATION: observation,
                D2_KEY: terms.d2,
                SUCCESS_KEY: terms.success,
                keys.OBJECTIVE: terms.reward,
            }
        )


def _require(condition: bool, field: str, allowed: str, value) -> None:
    if not condition:
        raise ConfigError(owner="GoalDrift", field=field, value=value, allowed=f"{allowed}")
