"""The one error type of a bad config value: its fields, its message made from them, and the key validation gives
it (no message text is parsed)."""

import pytest
from hydra import compose, initialize_config_dir

import esdrl.cli  # noqa: F401  (registers the schemas with Hydra)
from esdrl.config import CONF_DIR, validate
from esdrl.errors import ConfigError, UserError, require
from esdrl.plants.scalar import ScalarTVEnv


def test_a_structured_error_carries_its_fields_and_states_them():
    err = ConfigError(owner="ScalarTVEnv", field="x_max", value=-1.0, allowed="> 0")
    assert (err.owner, err.field, err.value, err.allowed, err.key) == ("ScalarTVEnv", "x_max", -1.0, "> 0", None)
    assert str(err) == "ScalarTVEnv: x_max=-1.0 is invalid; allowed: > 0"
    keyed = err.at("plant.x_max")
    assert str(keyed) == "plant.x_max=-1.0 is invalid; allowed: > 0" and keyed.owner == "ScalarTVEnv"
    assert isinstance(err, UserError) and isinstance(err, ValueError)


def test_require_raises_only_when_the_check_fails():
    require(True, "A", "b", 1, "anything")
    with pytest.raises(ConfigError) as caught:
        require(False, "A", "b", [1, 2], "one value")
    assert caught.value.field == "b" and caught.value.value == [1, 2]


def test_an_error_needs_a_message_or_its_fields():
    with pytest.raises(TypeError):
        ConfigError(owner="A", field="b")


def test_an_objects_own_check_reaches_the_user_named_by_its_config_key():
    with pytest.raises(ConfigError) as caught:
        ScalarTVEnv(x_max=-1.0)
    assert caught.value.owner == "ScalarTVEnv" and caught.value.key is None
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["experiment=scalar_tv", "agent.actor_lr=-1"])
    with pytest.raises(ConfigError) as caught:
        validate(cfg)
    assert caught.value.key == "agent.actor_lr" and caught.value.owner == "DDPGConfig"
    assert str(caught.value).startswith("agent.actor_lr=-1.0 is invalid; allowed:")
