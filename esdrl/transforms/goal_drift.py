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
from esdrl.plants.fetch.env import BLOCK_KEY, D2_KEY, GOAL_KEY, GOAL_SLICE, GRIP_KEY, SUCCESS_KEY, table_top_bounds
from esdrl.plants.fetch.reward import push_terms


def circle_goal_xy(step: torch.Tensor, centre: tuple[float, float], radius: float, period: float) -> torch.Tensor:
    """(g_x(t), g_y(t)) of the paper's formula for integer steps of shape (..., 1); returns (..., 2) float64."""
    phase = 2 * math.pi * step.to(torch.float64) / period
    return torch.cat([centre[0] + radius * torch.sin(phase), centre[1] + radius * torch.cos(phase)], dim=-1)


class GoalDrift(Transform):
    """Moves ``("plant", "goal")`` around a circle of ``radius`` (m) and ``period`` (steps) about ``centre`` (x, y).

    The default centre is the middle of the table top read from the MuJoCo model, (1.30, 0.75) m: the table
    spans x ∈ [1.05, 1.55], y ∈ [0.40, 1.10], so circles of radius up to 0.25 m about it stay on the table. A
    circle that would leave the table raises ``ValueError``.
    """

    def __init__(self, radius: float = 0.10, period: float = 200, centre: tuple[float, float] | None = None):
        super().__init__(in_keys=[], out_keys=[])
        _require(radius > 0 and math.isfinite(radius), "radius", "a finite number > 0 [m]", radius)
        _require(period > 0 and math.isfinite(period), "period", "a finite number > 0 [steps]", period)
        x_min, x_max, y_min, y_max = table_top_bounds()
        if centre is None:
            centre = ((x_min + x_max) / 2, (y_min + y_max) / 2)
        cx, cy = (float(c) for c in centre)
        on_table = x_min <= cx - radius and cx + radius <= x_max and y_min <= cy - radius and cy + radius <= y_max
        _require(
            on_table, "centre", f"a centre whose circle of radius={radius} stays on the table top "
            f"x ∈ [{x_min:.3f}, {x_max:.3f}], y ∈ [{y_min:.3f}, {y_max:.3f}] m", (cx, cy),
        )
        self.centre, self.radius, self.period = (cx, cy), float(radius), float(period)

    def goal_at(self, step: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """``goal`` (..., 3) with its x, y replaced by the circle at ``step`` (..., 1); z kept."""
        xy = circle_goal_xy(step, self.centre, self.radius, self.period).to(goal.dtype)
        return torch.cat([xy, goal[..., 2:]], dim=-1)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict.set(GOAL_KEY, self.goal_at(tensordict.get(keys.PLANT_STEP) + 1, tensordict.get(GOAL_KEY)))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        goal = self.goal_at(tensordict_reset.get(keys.PLANT_STEP), tensordict_reset.get(GOAL_KEY))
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
        raise ValueError(f"GoalDrift: {field}={value!r} is invalid; allowed: {allowed}")
