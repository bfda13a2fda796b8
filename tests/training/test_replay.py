import pytest
import torch
from tensordict import TensorDict
from torchrl.data import HERReplayBuffer, TensorDictReplayBuffer

from esdrl.training.replay import GoalRelabelling, ReplayConfig, make_replay_buffer


def segments(lengths):
    """Stored transitions of consecutive pieces; ``idx`` is the storage index, the achieved goal equals it."""
    n = sum(lengths)
    seg_end = torch.zeros(n, 1, dtype=torch.bool)
    seg_end[torch.tensor(lengths).cumsum(0) - 1] = True
    idx = torch.arange(n, dtype=torch.float32)[:, None]
    return TensorDict(
        {
            "idx": idx,
            "goal": torch.full((n, 1), -1.0),
            "next": {
                "achieved": idx.clone(),
                "goal": torch.full((n, 1), -1.0),
                "reward": torch.zeros(n, 1),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
                "segment_end": seg_end,
            },
        },
        [n],
    )


RELABEL_TO_GOAL = GoalRelabelling(
    goal_key="goal", achieved_goal_key=("next", "achieved"), relabel=lambda td: td["goal"]
)


def test_plain_buffer_is_uniform_replay():
    buffer = make_replay_buffer(ReplayConfig(size=10), batch_size=4)
    assert type(buffer) is TensorDictReplayBuffer


def test_her_samples_future_goals_of_the_same_piece_only():
    torch.manual_seed(0)
    buffer = make_replay_buffer(ReplayConfig(size=100, her_ratio=0.5), batch_size=64, relabelling=RELABEL_TO_GOAL)
    assert isinstance(buffer, HERReplayBuffer)
    buffer.extend(segments([10, 7, 13]))
    piece = lambda i: torch.bucketize(i, torch.tensor([9.5, 16.5]))
    for _ in range(20):
        batch = buffer.sample()
        relabelled, kept = batch[:32], batch[32:]
        own, goal = relabelled["idx"], relabelled["goal"]
        assert torch.equal(relabelled["next", "reward"], goal)  # the relabel function's reward was stored
        assert (goal >= own).all() and torch.equal(piece(goal), piece(own))
        assert (kept["goal"] == -1).all() and (kept["next", "reward"] == 0).all()


def test_her_without_a_relabelling_plant_is_refused():
    with pytest.raises(ValueError, match="buffer.her_ratio"):
        make_replay_buffer(ReplayConfig(her_ratio=0.8), batch_size=4)


@pytest.mark.parametrize(
    "field,value", [("size", 0), ("storage", "disk"), ("her_ratio", 1.5), ("her_strategy", "past")]
)
def test_bad_replay_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ReplayConfig(**{field: value})
