"""The LEBT training curriculum (paper, "DRL Training Procedure") as a trainer hook.

Phase I trains one longitudinally contiguous group of quadrupoles at a time, the others held (fixed initial
beam); Phase II trains all 22 together on the fixed beam; Phase III all 22 on a random initial beam each episode.
One actor–critic carries through. A stage ends when the reward-saturation test fires AND its minimum episode
budget is spent ("Curriculum transitions are triggered by the reward saturation test and a minimum-episode budget
per phase"), or when its maximum episode budget is spent (a cap the paper does not state, so that the whole run
has a known cost); the last stage's end stops training.

An episode's score is its mean per-step reward (episodes end early on a solver failure, so the sum would mix
length and quality). The test compares the moving average of the last ``window`` scores with the ``window``
before: it fires when the change is below ``epsilon`` in size (a plateau; a collapse is not saturation).

The state — stage, episodes and frames in it, the scores window, the per-env running episode sums, failures
per phase, the transitions so far — goes into every checkpoint, so a run killed mid-stage resumes exactly.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import torch
from tensordict import TensorDictBase

from esdrl import keys
from esdrl.errors import ConfigError

log = logging.getLogger(__name__)

PHASES = ("I", "II", "III")
INITIAL_CONDITIONS = ("fixed", "random")


@dataclass(frozen=True)
class Stage:
    """One curriculum stage: ``phase`` I/II/III, the trained ``group`` (None = all actuators), the beam
    (``initial_condition`` fixed/random) and the episode budgets (``max_episodes`` None = no cap)."""

    phase: str
    group: int | None
    initial_condition: str
    min_episodes: int
    max_episodes: int | None = None

    def __post_init__(self):
        if self.phase not in PHASES:
            raise ConfigError(owner="Stage", field="phase", value=self.phase, allowed=f"{PHASES}")
        if self.initial_condition not in INITIAL_CONDITIONS:
            raise ConfigError(
                owner="Stage", field="initial_condition", value=self.initial_condition, allowed=f"{INITIAL_CONDITIONS}"
            )
        if int(self.min_episodes) < 0:
            raise ConfigError(owner="Stage", field="min_episodes", value=self.min_episodes, allowed="an integer ≥ 0")
        if self.max_episodes is not None and int(self.max_episodes) < max(1, int(self.min_episodes)):
            raise ConfigError(
                owner="Stage",
                field="max_episodes",
                value=self.max_episodes,
                allowed=f"None or ≥ min_episodes ({self.min_episodes}) and ≥ 1",
            )

    @property
    def label(self) -> str:
        return self.phase if self.group is None else f"{self.phase}.g{self.group}"


@dataclass(frozen=True)
class SaturationTest:
    """Fires when |mean(last ``window`` scores) − mean(the ``window`` before)| < ``epsilon``."""

    window: int
    epsilon: float

    def __post_init__(self):
        if int(self.window) < 1:
            raise ConfigError(owner="SaturationTest", field="window", value=self.window, allowed="an integer ≥ 1")
        if not self.epsilon == self.epsilon:
            raise ConfigError(owner="SaturationTest", field="epsilon", value=self.epsilon, allowed="a number")

    def improvement(self, scores: Sequence[float]) -> float | None:
        """The moving-average improvement, or None while fewer than 2·window scores exist."""
        w = int(self.window)
        if len(scores) < 2 * w:
            return None
        recent, before = scores[-w:], scores[-2 * w : -w]
        return sum(recent) / w - sum(before) / w

    def fired(self, scores: Sequence[float]) -> bool:
        """A plateau: |improvement| < ``epsilon``. A falling reward (improvement ≤ −epsilon) is not saturation —
        the stage goes on (to its ``max_episodes`` cap at worst) instead of handing a collapse to the next stage."""
        gain = self.improvement(scores)
        return gain is not None and abs(gain) < self.epsilon


def paper_stages(groups: Sequence[Sequence[int]], budgets: dict) -> list[Stage]:
    """The paper's three phases: one Phase I stage per group (fixed beam), Phase II (all, fixed beam), Phase III
    (all, random beam). ``budgets[phase]`` = ``{"min_episodes": ..., "max_episodes": ...}`` for "I", "II", "III"."""
    missing = [p for p in PHASES if p not in budgets]
    if missing:
        raise ConfigError(
            owner="Curriculum", field="budgets", value=sorted(budgets), allowed=f"budgets for every phase {PHASES}"
        )
    stages = [Stage("I", g, "fixed", **budgets["I"]) for g in range(len(groups))]
    return stages + [Stage("II", None, "fixed", **budgets["II"]), Stage("III", None, "random", **budgets["III"])]


class Curriculum:
    """A :class:`~esdrl.training.trainer.TrainerHook` stepping through ``stages``.

    ``apply(stage)`` configures the training env for a stage (the action-group mask, the initial beam); it is
    called at construction, at every transition and on resume. ``max_wall_s`` (optional) stops the run once the
    trainer's wall time reaches it, whatever the stage (reason ``"wall"`` in the transition log).
    """

    name = "curriculum"

    def __init__(
        self,
        stages: Sequence[Stage],
        saturation: SaturationTest,
        apply: Callable[[Stage], None],
        max_wall_s: float | None = None,
    ):
        if not stages:
            raise ConfigError(owner="Curriculum", field="stages", value=[], allowed="one or more stages")
        self.stages, self.saturation, self.apply = list(stages), saturation, apply
        self.max_wall_s = None if max_wall_s is None else float(max_wall_s)
        self.index = 0
        self.episodes = 0  # finished in the current stage
        self.frames = 0  # collected in the current stage
        self.scores: list[float] = []  # the last 2·window episode scores of the current stage
        self.running_sum: torch.Tensor | None = None  # per env, the episode in flight
        self.running_len: torch.Tensor | None = None
        self.per_phase = {p: {"episodes": 0, "frames": 0, "failures": 0} for p in PHASES}
        self.transitions: list[dict] = []
        self.finished = False
        self.apply(self.stage)

    @property
    def stage(self) -> Stage:
        return self.stages[self.index]

    # --- TrainerHook ----------------------------------------------------------------------------------------
    def on_batch(self, trainer, data: TensorDictBase) -> None:
        if self.finished:
            trainer.stop_requested = True
            return
        reward = data.get(("next", keys.REWARD))[..., 0].double()  # [*envs, time]
        done = data.get(("next", "done"))[..., 0]
        failed = data.get(("next", keys.STATUS))[..., 0] != 0
        reward, done, failed = (x.reshape(-1, x.shape[-1]) for x in (reward, done, failed))
        if self.running_sum is None:
            self.running_sum = torch.zeros(reward.shape[0], dtype=torch.float64)
            self.running_len = torch.zeros(reward.shape[0], dtype=torch.int64)
        for t in range(reward.shape[-1]):
            self.running_sum += reward[:, t]
            self.running_len += 1
            ended = done[:, t]
            if bool(ended.any()):
                scores = (self.running_sum[ended] / self.running_len[ended]).tolist()
                self.scores = (self.scores + scores)[-2 * int(self.saturation.window) :]
                self.episodes += len(scores)
                self.per_phase[self.stage.phase]["episodes"] += len(scores)
                self.running_sum[ended], self.running_len[ended] = 0.0, 0
        self.frames += data.numel()
        self.per_phase[self.stage.phase]["frames"] += data.numel()
        self.per_phase[self.stage.phase]["failures"] += int(failed.sum())
        reason = self._end_reason(trainer)
        if trainer.logger is not None:
            trainer.logger.log_scalar("curriculum_stage", self.index, step=trainer.frames)
        if reason is not None:
            self._advance(trainer, reason)

    def _end_reason(self, trainer) -> str | None:
        stage = self.stage
        if self.max_wall_s is not None and trainer.wall_time >= self.max_wall_s:
            return "wall"
        if self.episodes >= stage.min_episodes and self.saturation.fired(self.scores):
            return "saturated"
        if stage.max_episodes is not None and self.episodes >= stage.max_episodes:
            return "budget"
        return None

    def _advance(self, trainer, reason: str) -> None:
        gain = self.saturation.improvement(self.scores)
        w = min(len(self.scores), int(self.saturation.window))
        record = {
            "stage": self.stage.label,
            "reason": reason,
            "frames_total": int(trainer.frames),
            "frames_in_stage": self.frames,
            "episodes_in_stage": self.episodes,
            "moving_average": sum(self.scores[-w:]) / w if w else None,
            "improvement": gain,
            "failures_in_phase": self.per_phase[self.stage.phase]["failures"],
        }
        last = self.index == len(self.stages) - 1 or reason == "wall"
        record["next"] = None if last else self.stages[self.index + 1].label
        self.transitions.append(record)
        log.info("curriculum: %s", record)
        if last:
            self.finished = True
            trainer.stop_requested = True
            return
        self.index += 1
        self.episodes, self.frames, self.scores = 0, 0, []
        self.apply(self.stage)

    def summary(self) -> dict:
        """Where the curriculum stands: stage, per-phase episodes/frames/failures, transitions."""
        return {
            "stage": self.stage.label,
            "finished": self.finished,
            "per_phase": self.per_phase,
            "transitions": self.transitions,
        }

    def state_dict(self) -> dict:
        return {
            "index": self.index,
            "episodes": self.episodes,
            "frames": self.frames,
            "scores": list(self.scores),
            "running_sum": self.running_sum,
            "running_len": self.running_len,
            "per_phase": {p: dict(v) for p, v in self.per_phase.items()},
            "transitions": [dict(t) for t in self.transitions],
            "finished": self.finished,
            "stages": [asdict(s) for s in self.stages],
        }

    def load_state_dict(self, state: dict) -> None:
        if state["stages"] != [asdict(s) for s in self.stages]:
            raise ValueError(
                f"Curriculum: cannot resume: the checkpoint's stages {state['stages']} differ from this "
                f"run's; allowed: resume with the curriculum config that wrote it"
            )
        self.index, self.episodes, self.frames = int(state["index"]), int(state["episodes"]), int(state["frames"])
        self.scores = list(state["scores"])
        self.running_sum, self.running_len = state["running_sum"], state["running_len"]
        self.per_phase = {p: dict(v) for p, v in state["per_phase"].items()}
        self.transitions = [dict(t) for t in state["transitions"]]
        self.finished = bool(state["finished"])
        self.apply(self.stage)
