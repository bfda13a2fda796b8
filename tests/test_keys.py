"""Config keys name tensordict keys one way: names joined by dots."""

import pytest

from esdrl import keys


@pytest.mark.parametrize(
    "text, key",
    [
        ("diag.x_mean", ("diag", "x_mean")),
        ("observation", "observation"),
        ("plant.applied_action", ("plant", "applied_action")),
        ("_a.b1", ("_a", "b1")),
    ],
)
def test_dotted_keys_become_tensordict_keys(text, key):
    assert keys.is_dotted(text)
    assert keys.from_dotted(text) == key


@pytest.mark.parametrize("text", ["", "diag..x", ".x", "x.", "diag.1x", "diag x", ["diag", "x"], None])
def test_malformed_keys_are_refused_by_value(text):
    assert not keys.is_dotted(text)
    with pytest.raises(ValueError, match=r"key=.* is invalid; allowed: names joined by dots"):
        keys.from_dotted(text)
