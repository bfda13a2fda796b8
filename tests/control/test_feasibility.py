"""Predicted feasibility: the safety limit on a prediction, and settings scaled back until a prediction passes."""

import pytest
import torch
from tensordict import TensorDict

from esdrl import keys
from esdrl.control.feasibility import FeasibleScaling, SafetyLimit

X = ("diag", "x_mean")
SOURCE, OUT = ("plant", "applied_action"), ("hybrid", "es_track")


def prediction(status, x):
    return TensorDict(
        {keys.STATUS: torch.tensor(status).reshape(-1, 1), X: torch.tensor(x, dtype=torch.float32).reshape(-1, 1)},
        [len(status)],
    )


def test_safety_limit_needs_a_solve_and_every_value_below_the_threshold():
    limit = SafetyLimit([X], 1.0)
    safe = limit(prediction([0, 0, 3, 0], [0.5, 1.0, 0.2, float("nan")]))
    assert safe[:, 0].tolist() == [True, False, False, False]  # at the limit, failed, NaN: not safe
    with pytest.raises(ValueError, match="keys=\\[\\]"):
        SafetyLimit([], 1.0)


def norm_predictor(limit_norm):
    """A setting solves where its norm is below ``limit_norm``; x_mean is that norm (a made-up plant)."""
    calls = []

    def predict(td, action):
        calls.append(tuple(action.shape))
        norm = action.norm(dim=-1, keepdim=True)
        return TensorDict({keys.STATUS: (norm >= limit_norm).long(), X: norm}, action.shape[:-1])

    return predict, calls


def chain_td(source, beta, status=None, engaged=None):
    n = len(source)
    td = TensorDict(
        {SOURCE: torch.tensor(source, dtype=torch.float32), keys.BETA: torch.tensor(beta).reshape(n, 1)}, [n]
    )
    td[keys.STATUS] = torch.tensor(status if status is not None else [0] * n).reshape(n, 1)
    td[keys.ES_ENGAGED] = torch.tensor(engaged if engaged is not None else [False] * n).reshape(n, 1)
    return td


def test_recovery_moves_only_failed_es_rows_to_the_first_safe_scale():
    predict, calls = norm_predictor(limit_norm=2.5)
    module = FeasibleScaling(SOURCE, OUT, [1.0, 0.75, 0.5, 0.0], "failed", predict, SafetyLimit([X], 1.6))
    td = chain_td([[4.0, 0.0], [4.0, 0.0], [2.0, 0.0], [1.0, 0.0]], [0.0, 1.0, 0.0, 0.0], status=[1, 1, 1, 0])
    out = module(td)[OUT]
    # row 0: ES, failed: 4 → 3 (unsafe, norm ≥ 1.6) → 2 (unsafe) → 0 (the last); row 1: RL drives, untouched;
    # row 2: ES, failed: 2 → 1.5 (safe); row 3: ES, last step solved: untouched
    assert out[:, 0].tolist() == [0.0, 4.0, 1.5, 1.0]
    assert calls == [(4, 2, 2)]  # one batched call: 4 scales × the 2 selected envs


def test_handoff_rows_scale_the_warm_start_and_a_fixed_blend_needs_no_prediction():
    module = FeasibleScaling(SOURCE, OUT, [0.5], "handoff")
    td = chain_td([[2.0, 2.0], [2.0, 2.0], [2.0, 2.0]], [0.0, 0.0, 1.0], engaged=[False, True, False])
    out = module(td)[OUT]
    assert out.tolist() == [[1.0, 1.0], [2.0, 2.0], [2.0, 2.0]]  # only the env that engages ES now


def test_scaling_refuses_bad_arguments():
    with pytest.raises(ValueError, match="scales"):
        FeasibleScaling(SOURCE, OUT, [1.5], "failed")
    with pytest.raises(ValueError, match="rows"):
        FeasibleScaling(SOURCE, OUT, [1.0], "always")
    with pytest.raises(ValueError, match="together"):
        FeasibleScaling(SOURCE, OUT, [1.0], "failed", predictor=lambda td, a: td)
