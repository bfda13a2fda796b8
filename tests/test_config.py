"""Every config group option composes; bad values fail at start with a message naming the field."""

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf.errors import ConfigKeyError, ValidationError

import esdrl.cli  # noqa: F401  (registers schemas and resolvers)
from esdrl.config import validate

CONF = Path(__file__).resolve().parents[1] / "conf"


def load(overrides=()):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def options(group):
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


@pytest.mark.parametrize(
    "group, option",
    [(g, o) for g in ("plant", "perturbation", "controller", "agent", "buffer", "logging", "experiment") for o in options(g)],
)
def test_every_group_option_composes(group, option):
    cfg = load([f"{group}={option}"])
    assert cfg[group] is not None


@pytest.mark.parametrize("experiment", options("experiment"))
def test_every_experiment_preset_validates(experiment):
    """An experiment preset selects the rest of the groups; together they must validate."""
    validate(load([f"experiment={experiment}"]))


def test_paper_ddpg_presets():
    acc = load(["agent=ddpg_accelerator"]).agent
    robot = load(["agent=ddpg_robot"]).agent
    assert (acc.gamma, acc.actor_lr, acc.critic_lr, acc.batch_size, acc.tau, acc.noise_sigma) == (0.99, 1e-5, 1e-4, 128, 0.005, 0.1)
    assert (robot.actor_lr, robot.critic_lr, robot.batch_size) == (1e-4, 1e-4, 256)
    assert acc.network.width == 512 and acc.network.depth == 3
    assert load().buffer.size == 1_000_000


def test_unknown_key_fails_at_compose():
    with pytest.raises((ConfigCompositionException, ConfigKeyError)) as err:
        load(["agent.gama=0.9"])
    assert "gama" in str(err.value) or "gama" in str(err.value.__cause__)


def test_wrong_type_fails_at_compose():
    with pytest.raises((ConfigCompositionException, ValidationError)):
        load(["agent.batch_size=lots"])


@pytest.mark.parametrize(
    "override, field",
    [("agent.gamma=1.5", "gamma"), ("agent.tau=0", "tau"), ("controller.es.omega=-1", "omega"),
     ("buffer.storage=cloud", "storage"), ("experiment.train.total_frames=0", "total_frames"),
     ("logging.backend=tensorboard", "logging.backend"), ("controller.supervisors.esdrl.kind=magic", "kind"),
     ("experiment.controllers=[drl,nope]", "experiment.controllers")],
)
def test_out_of_range_values_fail_with_the_field_name(override, field):
    cfg = load([override])
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        validate(cfg)
