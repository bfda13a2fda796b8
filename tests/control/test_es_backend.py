"""The numpy backend and the lean tensordict access agree with torch and the public tensordict API."""

import numpy as np
import torch
from tensordict import TensorDict

from esdrl.control.es_backend import NumpyIO, TorchIO, TorchOps


def test_numpy_io_reads_views_and_writes_new_leaves():
    td = TensorDict({("es", "theta"): torch.arange(3.0).reshape(1, 3), "cost": torch.ones(1, 1)}, [1])
    io = NumpyIO()
    view = io.get(td, ("es", "theta"))
    assert np.shares_memory(view, td["es", "theta"].numpy()) and io.opt(td, ("es", "missing")) is None
    io.set(td, ("es", "theta"), view + 1)
    io.set(td, ("new", "leaf"), np.zeros((1, 2)))  # a missing level goes through the public set
    assert td["es", "theta"].tolist() == [[1.0, 2.0, 3.0]] and td["new", "leaf"].shape == (1, 2)
    assert view.tolist() == [[0.0, 1.0, 2.0]]  # the old leaf is untouched (no in-place write)
    assert io.get(td, ("es", "missing")) is TorchIO.get(td, ("es", "missing"))  # as the public get answers
    assert TorchIO.opt(td, "absent") is None


def test_a_graph_carrying_input_is_read_detached():
    td = TensorDict({"x": torch.ones(1, 2, requires_grad=True)}, [1])
    assert NumpyIO().get(td, "x").tolist() == [[1.0, 1.0]]


def test_numpy_io_reuses_the_view_of_a_leaf_it_wrote_and_sees_in_place_changes():
    td = TensorDict({"x": torch.zeros(1, 2)}, [1])
    io = NumpyIO()
    written = np.array([[1.0, 2.0]], dtype=np.float32)
    io.set(td, "x", written)
    assert io.get(td, "x") is written  # the same leaf: no new view
    td["x"].mul_(3.0)  # an in-place change of the leaf is seen through the view
    assert io.get(td, "x").tolist() == [[3.0, 6.0]]
    td.set("x", torch.full((1, 2), 7.0))  # another tensor under the key: a fresh view of it
    assert io.get(td, "x") is not written and io.get(td, "x").tolist() == [[7.0, 7.0]]


def test_numpy_io_reuses_the_view_of_a_leaf_it_read_until_another_tensor_is_there():
    td = TensorDict({"x": torch.zeros(1, 2)}, [1])
    io = NumpyIO()
    first = io.get(td, "x")
    assert io.get(td, "x") is first  # read again, left in place: the same view
    td.set("x", torch.ones(1, 2))
    assert io.get(td, "x") is not first and io.get(td, "x").tolist() == [[1.0, 1.0]]


def test_state_flag_keeps_a_leaf_that_holds_the_value_and_replaces_one_that_does_not():
    td = TensorDict({("es", "on"): torch.ones(1, 1, dtype=torch.bool)}, [1])
    state, io, leaf = td.get("es"), NumpyIO(), td["es", "on"]
    io.state_flag(state, ("es", "on"), (1, 1), (0, 0), True)
    assert td["es", "on"] is leaf
    io.state_flag(state, ("es", "on"), (1, 1), (0, 0), False)
    assert td["es", "on"].tolist() == [[False]] and leaf.tolist() == [[True]]  # a new leaf; the old untouched
    state.set("on", torch.ones(1, 1))  # the right value in the wrong dtype: replaced by a bool leaf
    io.state_flag(state, ("es", "on"), (1, 1), (0, 0), True)
    assert td["es", "on"].dtype == torch.bool and td["es", "on"].tolist() == [[True]]
    io.state_flag(state, ("es", "new"), (1, 1), (0, 0), True)  # missing: created
    assert td["es", "new"].tolist() == [[True]]


def test_all_finite_survives_an_overflowing_sum_and_catches_nan_and_inf():
    big = torch.full((4, 3), torch.finfo(torch.float32).max)
    assert not torch.isfinite(big.sum()) and TorchOps.all_finite(big)
    for bad in (float("nan"), float("inf"), -float("inf")):
        x, y = torch.zeros(4, 3), big.clone()
        x[2, 1] = y[1, 0] = bad
        assert not TorchOps.all_finite(x) and not TorchOps.all_finite(y)
    assert TorchOps.uniform(torch.full((3, 1), 5)) and not TorchOps.uniform(torch.tensor([[5], [6]]))
