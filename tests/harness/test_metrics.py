import json
import math

import pytest
import torch

from esdrl.harness.metrics import failed, mean_std, strict_json, tracking_metrics, write_metrics


def strict_load(text):
    def reject(constant):
        raise ValueError(f"not strict JSON: {constant}")

    return json.loads(text, parse_constant=reject)


def test_mean_std_of_nothing_finite_is_null_with_the_reason():
    assert mean_std(torch.tensor([math.nan, math.nan]), "never above 2") == {
        "mean": None,
        "std": None,
        "n": 0,
        "why": "never above 2",
    }
    one = mean_std(torch.tensor([math.nan, 0.5]))
    assert one["mean"] == 0.5 and one["std"] is None and one["n"] == 1 and "one finite value" in one["why"]
    two = mean_std(torch.tensor([1.0, 3.0]))
    assert two == {"mean": 2.0, "std": pytest.approx(math.sqrt(2)), "n": 2}


def test_metrics_json_is_strict_and_says_why_a_value_is_undefined(tmp_path):
    v = torch.full((2, 10), 0.5)  # never above a threshold of 0.9
    per_env = tracking_metrics(v, 0.1, 0.9)
    result = {"metrics": {m: mean_std(x) for m, x in per_env.items()}, "stray": [1.0, math.inf], "x": math.nan}
    written = write_metrics(tmp_path / "metrics.json", result)
    back = strict_load((tmp_path / "metrics.json").read_text())
    assert back == written
    assert back["metrics"]["time_to_v_above"]["mean"] is None and back["metrics"]["time_to_v_above"]["why"]
    assert back["stray"] == [1.0, None] and back["x"] is None
    assert back["undefined"] == {"stray[1]": "inf is not a JSON number", "x": "nan is not a JSON number"}


def test_strict_json_leaves_finite_results_alone():
    result = {"a": {"b": [1, 2.5, "s", None, True]}}
    assert strict_json(result) == result


def test_an_env_failed_if_its_status_was_ever_not_ok():
    status = torch.tensor([[0, 0, 0], [0, 1, 1], [0, 0, 2]])
    assert failed(status).tolist() == [False, True, True]
