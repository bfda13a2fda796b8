import pytest
import torch
from tensordict import TensorDict

from esdrl import keys
from esdrl.training.curriculum import Curriculum, SaturationTest, Stage, paper_stages

BUDGETS = {
    "I": {"min_episodes": 2, "max_episodes": 6},
    "II": {"min_episodes": 2, "max_episodes": 6},
    "III": {"min_episodes": 4, "max_episodes": None},
}


class FakeTrainer:
    def __init__(self):
        self.frames, self.wall_time, self.logger, self.stop_requested = 0, 0.0, None, False


def batch(reward, done, status=None, envs=2, t=3):
    """A collector batch [envs, t] with constant reward and the given done/status pattern."""
    shape = (envs, t, 1)
    done_t = torch.zeros(shape, dtype=torch.bool)
    done_t[:, done] = True
    status_t = torch.zeros(shape, dtype=torch.int64) if status is None else status
    return TensorDict(
        {
            ("next", keys.REWARD): torch.as_tensor(reward, dtype=torch.float32).expand(shape).clone(),
            ("next", "done"): done_t,
            ("next", keys.STATUS): status_t,
        },
        batch_size=(envs, t),
    )


def recorder():
    applied = []
    return applied, applied.append


def test_saturation_test_compares_two_windows():
    sat = SaturationTest(window=2, epsilon=0.01)
    assert sat.improvement([0.5, 0.5, 0.5]) is None and not sat.fired([0.5, 0.5, 0.5])
    assert sat.improvement([0.1, 0.3, 0.5, 0.7]) == pytest.approx(0.4)
    assert not sat.fired([0.1, 0.3, 0.5, 0.7])
    assert sat.fired([0.5, 0.6, 0.55, 0.56])  # +0.005 < 0.01
    assert sat.fired([0.56, 0.55, 0.6, 0.5])  # -0.005: a plateau either way
    assert not sat.fired([0.7, 0.5, 0.3, 0.1])  # a collapse is not saturation


def test_paper_stages_one_per_group_then_all_fixed_then_all_random():
    stages = paper_stages([[0, 1], [2, 3], [4]], BUDGETS)
    assert [s.label for s in stages] == ["I.g0", "I.g1", "I.g2", "II", "III"]
    assert [s.initial_condition for s in stages] == ["fixed"] * 4 + ["random"]
    with pytest.raises(ValueError, match="budgets for every phase"):
        paper_stages([[0]], {"I": BUDGETS["I"]})
    with pytest.raises(ValueError, match="max_episodes=1 is invalid"):
        Stage("I", 0, "fixed", min_episodes=2, max_episodes=1)


def test_saturated_stage_advances_only_after_its_minimum_budget():
    applied, apply = recorder()
    cur = Curriculum(paper_stages([[0], [1]], BUDGETS), SaturationTest(1, 0.01), apply)
    trainer = FakeTrainer()
    cur.on_batch(trainer, batch(0.5, done=[2]))  # 2 episodes, flat scores: saturated and min spent
    assert cur.stage.label == "I.g1" and cur.transitions[-1]["reason"] == "saturated"
    assert [s.label for s in applied] == ["I.g0", "I.g1"]
    # improving scores (env 1 above env 0, each batch above the last) do not saturate: the stage ends on its
    # maximum budget (6 episodes = 3 batches)
    for k in range(3):
        cur.on_batch(trainer, batch(torch.tensor([0.1, 0.2]).reshape(2, 1, 1) + 0.2 * k, done=[2]))
        assert (cur.stage.label == "I.g1") == (k < 2)
    assert cur.transitions[-1]["reason"] == "budget" and cur.stage.label == "II"


def test_episode_scores_span_batches_and_failures_are_counted_per_phase():
    cur = Curriculum(paper_stages([[0]], BUDGETS), SaturationTest(10, 0.0), lambda s: None)
    trainer = FakeTrainer()
    cur.on_batch(trainer, batch(0.2, done=[]))  # an episode in flight across the batch boundary
    status = torch.zeros(2, 3, 1, dtype=torch.int64)
    status[0, 1] = 1
    cur.on_batch(trainer, batch(0.8, done=[1], status=status))
    assert cur.scores == pytest.approx([(3 * 0.2 + 2 * 0.8) / 5] * 2)
    assert cur.per_phase["I"] == {"episodes": 2, "frames": 12, "failures": 1}


def test_last_stage_stops_the_run_and_wall_budget_stops_any_stage():
    cur = Curriculum([Stage("III", None, "random", 1, 2)], SaturationTest(5, 0.0), lambda s: None)
    trainer = FakeTrainer()
    cur.on_batch(trainer, batch(0.5, done=[2]))
    assert trainer.stop_requested and cur.finished and cur.transitions[-1]["next"] is None
    cur = Curriculum(paper_stages([[0]], BUDGETS), SaturationTest(5, 0.0), lambda s: None, max_wall_s=10.0)
    trainer = FakeTrainer()
    trainer.wall_time = 11.0
    cur.on_batch(trainer, batch(0.5, done=[]))
    assert trainer.stop_requested and cur.transitions[-1]["reason"] == "wall" and cur.stage.label == "I.g0"


def test_state_round_trip_reapplies_the_stage_and_refuses_other_stages():
    cur = Curriculum(paper_stages([[0], [1]], BUDGETS), SaturationTest(1, 0.01), lambda s: None)
    cur.on_batch(FakeTrainer(), batch(0.5, done=[2]))
    applied, apply = recorder()
    other = Curriculum(paper_stages([[0], [1]], BUDGETS), SaturationTest(1, 0.01), apply)
    other.load_state_dict(cur.state_dict())
    assert other.stage.label == "I.g1" and applied[-1].label == "I.g1"
    assert other.state_dict()["transitions"] == cur.state_dict()["transitions"]
    with pytest.raises(ValueError, match="stages"):
        Curriculum(paper_stages([[0]], BUDGETS), SaturationTest(1, 0.01), lambda s: None).load_state_dict(
            cur.state_dict()
        )
