import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from esdrl.training import buffer_state


def buffer(size=1000):
    return TensorDictReplayBuffer(storage=LazyTensorStorage(size), batch_size=4)


def data(n, start=0):
    return TensorDict(
        {"a": torch.arange(start, start + n, dtype=torch.float32)[:, None], "next": {"b": torch.randn(n, 3)}}, [n]
    )


def test_compact_state_holds_only_the_written_rows_and_loads_to_the_same_buffer():
    rb = buffer()
    rb.extend(data(10))
    state = buffer_state.compact(rb.state_dict(), 1000)
    assert state["_storage"]["_storage"]["a"].shape == (10, 1)
    other = buffer()
    other.load_state_dict(buffer_state.expand(state))
    assert len(other) == 10
    assert torch.equal(other[:]["a"], rb[:]["a"]) and torch.equal(other[:]["next", "b"], rb[:]["next", "b"])
    other.extend(data(5, start=10))  # writing on continues where the saved buffer stopped
    assert other[:]["a"].flatten().tolist() == list(range(15))


def test_a_full_buffer_is_stored_as_it_is():
    rb = buffer(size=8)
    rb.extend(data(12))
    state = rb.state_dict()
    assert buffer_state.compact(state, 8) is state and buffer_state.expand(state) is state
