"""plant=epics and plant=gym are plant options: each composes to its schema, and a bad value is one line naming
its config key."""

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import esdrl.cli  # noqa: F401  (registers the schemas with Hydra)
from esdrl.config import CONF_DIR, ConfigError, validate
from esdrl.config.plant import PLANT_SCHEMAS, GymPlantConf
from esdrl.plants.epics.conf import EPICSConfigError, EPICSPlantConf


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_both_plants_are_options_with_their_schemas():
    assert PLANT_SCHEMAS["epics"] is EPICSPlantConf and PLANT_SCHEMAS["gym"] is GymPlantConf
    assert OmegaConf.get_type(compose_cfg(["experiment=lebt_kv", "plant=epics"]).plant) is EPICSPlantConf
    assert OmegaConf.get_type(compose_cfg(["experiment=lebt_kv", "plant=gym"]).plant) is GymPlantConf


def test_the_robustness_study_validates_on_the_machine_plant():
    validate(compose_cfg(["experiment=lebt_robustness", "plant=epics"]))


@pytest.mark.parametrize(
    "override, key",
    [
        ("plant.io_timeout=-1", "plant.io_timeout=-1.0 is invalid"),
        ("plant.on_disconnect=maybe", "plant.on_disconnect='maybe' is invalid"),
        ("plant.server_port=70000", "plant.server_port=70000 is invalid"),
    ],
)
def test_a_bad_machine_value_names_its_key(override, key):
    with pytest.raises(ConfigError, match=key) as err:
        validate(compose_cfg(["experiment=lebt_robustness", "plant=epics", override]))
    assert "\n" not in str(err.value)


def test_an_unknown_machine_key_fails_at_composition():
    with pytest.raises(Exception, match="io_timeut"):
        compose_cfg(["experiment=lebt_robustness", "plant=epics", "plant.io_timeut=1"])


def test_a_study_for_another_plant_is_refused_naming_the_allowed_plants():
    with pytest.raises(ConfigError, match="plant=epics is invalid with experiment=lebt_kv.*allowed: plant=lebt"):
        validate(compose_cfg(["experiment=lebt_kv", "plant=epics"]))
    with pytest.raises(
        ConfigError, match="plant=gym is invalid with experiment=lebt_robustness.*plant=lebt, plant=epics"
    ):
        validate(compose_cfg(["experiment=lebt_robustness", "plant=gym"]))


def test_schema_checks_run_on_construction():
    with pytest.raises(ConfigError, match="EPICSPlantConf: io_timeout=0 is invalid"):
        EPICSPlantConf(io_timeout=0)
    with pytest.raises(ConfigError, match="GymPlantConf: max_episode_steps=0"):
        GymPlantConf(max_episode_steps=0)
    assert issubclass(EPICSConfigError, ConfigError)
