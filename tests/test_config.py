"""Every config group option composes; bad values fail at start with a message naming the field."""

import dataclasses
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf.errors import ConfigKeyError, ValidationError

import esdrl.cli  # noqa: F401  (registers schemas and resolvers)
from esdrl.config import SUPERVISORS, ConfigError, validate

CONF = Path(__file__).resolve().parents[1] / "conf"


def load(overrides=()):
    """The composed config; Fig. 1's study unless ``overrides`` name an experiment (the default is the main job)."""
    study = [] if any(o.startswith("experiment=") for o in overrides) else ["experiment=scalar_tv"]
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=[*study, *overrides])


def options(group):
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


@pytest.mark.parametrize(
    "group, option",
    [
        (g, o)
        for g in ("plant", "perturbation", "controller", "agent", "buffer", "logging", "experiment")
        for o in options(g)
    ],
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
    assert (acc.gamma, acc.actor_lr, acc.critic_lr, acc.batch_size, acc.tau, acc.noise_sigma) == (
        0.99,
        1e-5,
        1e-4,
        128,
        0.005,
        0.1,
    )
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
    [
        ("agent.gamma=1.5", "gamma"),
        ("agent.tau=0", "tau"),
        ("controller.es.omega=-1", "omega"),
        ("buffer.storage=cloud", "storage"),
        ("experiment.train.total_frames=0", "total_frames"),
        ("logging.backend=tensorboard", "logging.backend"),
        ("controller.supervisors.esdrl.kind=magic", "kind"),
        ("experiment.controllers=[drl,nope]", "experiment.controllers"),
    ],
)
def test_out_of_range_values_fail_with_the_field_name(override, field):
    cfg = load([override])
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        validate(cfg)


@pytest.mark.parametrize(
    "override, message",
    [
        ("+experiment.seedz=3", "experiment.seedz=3 is invalid: no such key"),
        ("+seedz=1", "seedz=1 is invalid: no such key"),
        ("+controller.supervisors.esdrl.foo=1", "controller.supervisors.esdrl.foo=1 is invalid: no such key"),
        ("threads=-3", "threads=-3 is invalid; allowed: an integer ≥ 1"),
        ("agent.actor_lr=inf", "agent.actor_lr=inf is invalid; allowed: a finite number"),
        ("controller.es.k=nan", "controller.es.k=nan is invalid; allowed: a finite number"),
        (
            "controller.supervisors.esdrl.hysteresis=1",
            r"controller.supervisors.esdrl.hysteresis=1.0 is invalid; allowed: 0 ≤ hysteresis ≤ \|threshold\| = 0.99",
        ),
        ("experiment.train_f=-1", "experiment.train_f=-1.0 is invalid; allowed: ≥ 0"),
        ("experiment.seeds=[]", r"experiment.seeds=\[\] is invalid"),
        ("experiment.seeds=[1,1]", r"experiment.seeds=\[1, 1\] is invalid; allowed: one or more distinct integers"),
        ("experiment.f_values=[]", r"experiment.f_values=\[\] is invalid"),
        ("experiment.f_values=[0.05,-1]", r"experiment.f_values=\[0.05, -1.0\] is invalid"),
        ("experiment.horizon_s=0", "experiment.horizon_s=0.0 is invalid; allowed: > 0"),
        ("experiment.horizon_s=0.0001", r"experiment.horizon_s=0.0001 is invalid; allowed: ≥ plant.dt = 0.001"),
        ("experiment.v_threshold=2", r"experiment.v_threshold=2.0 is invalid; allowed: \[0, 1\)"),
        ("agent.network.width=0", "agent.network.width=0 is invalid"),
        ("experiment.train.total_frames=0", "experiment.train.total_frames=0 is invalid"),
        (
            "experiment.train.init_random_frames=6000",
            "experiment.train.init_random_frames=6000 is invalid; allowed: fewer than total_frames = 6000",
        ),
        (
            "experiment.f_values=[0.05,1000]",
            r"experiment.f_values=\[0.05, 1000.0\] is invalid; allowed: frequencies "
            r"below the Nyquist limit 1/\(2·plant.dt\) = 500 Hz",
        ),
        ("experiment.train_f=500", r"experiment.train_f=500.0 is invalid; allowed: frequencies below the Nyquist"),
        (
            "plant=lebt",
            "plant=lebt is invalid with experiment=scalar_tv, which runs on plant=scalar; allowed: plant=scalar, "
            "or an experiment for plant=lebt: .*lebt_robustness",
        ),
    ],
)
def test_bad_values_and_unknown_keys_are_config_errors_naming_the_key(override, message):
    with pytest.raises(ConfigError, match=f"^{message}"):
        validate(load([override]))


@pytest.mark.parametrize("override", ["resume=ture", "threads=many", "progress=maybe"])
def test_root_keys_are_typed(override):
    with pytest.raises(ConfigCompositionException) as err:
        load([override])
    assert override.split("=")[0] in str(err.value)


def test_the_unused_root_seed_is_gone():
    assert "seed" not in load()
    with pytest.raises(ConfigCompositionException):
        load(["seed=3"])


@pytest.mark.parametrize(
    "override, message",
    [
        ("experiment.plateau=[300,200]", r"experiment.plateau=\[300, 200\] is invalid"),
        ("experiment.beams=0", r"experiment.beams=0 is invalid"),
    ],
)
def test_lebt_robustness_ranges_name_the_key(override, message):
    with pytest.raises(ConfigError, match=f"^{message}"):
        validate(load(["experiment=lebt_robustness", override]))


def test_a_fetch_training_check_names_the_nested_key():
    with pytest.raises(ConfigError, match=r"^experiment\.training\.eval\.episodes=0 is invalid"):
        validate(load(["experiment=fetch_moving_goal", "experiment.training.eval.episodes=0"]))


def _defaults(fn):
    import inspect

    signature = inspect.signature(fn.__init__ if isinstance(fn, type) else fn)  # a class: its __init__, not a metaclass
    return {n: p.default for n, p in signature.parameters.items() if p.default is not inspect.Parameter.empty}


def _schema_defaults(schema):
    """A schema's field defaults; a nested schema of unset (null) fields counts as None: "the documented defaults",
    as the constructor's None says (``plant.weights``)."""

    def unset_as_none(value):
        unset = dataclasses.is_dataclass(value) and all(
            getattr(value, f.name) is None for f in dataclasses.fields(value)
        )
        return None if unset else value

    return {
        f.name: unset_as_none(f.default if f.default is not dataclasses.MISSING else f.default_factory())
        for f in dataclasses.fields(schema)
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
    }


@pytest.mark.parametrize("schema", ["ScalarPlantConf", "LEBTPlantConf", "FetchPlantConf"])
def test_each_plant_default_lives_in_one_place(schema):
    """A plant's schema and its constructor agree on every default they both state (the YAML presets then choose)."""
    import importlib

    from esdrl import config

    node = _schema_defaults(getattr(config, schema))
    module, _, name = node["_target_"].rpartition(".")
    ctor = _defaults(getattr(importlib.import_module(module), name))
    shared = set(node) & set(ctor)
    assert shared
    assert {k: node[k] for k in shared} == {k: ctor[k] for k in shared}


@pytest.mark.parametrize("kind", SUPERVISORS)
def test_the_supervisor_schema_and_classes_agree_on_their_defaults(kind):
    """Each row of config.SUPERVISORS: every constructor argument with a default has the schema field's default."""
    from hydra.utils import get_class

    from esdrl.config import SupervisorConf

    node, row = _schema_defaults(SupervisorConf), SUPERVISORS[kind]
    ctor = _defaults(get_class(row.target))
    assert set(row.arguments) <= set(ctor) | {"keys_", "threshold"}  # the two a threshold must be given
    assert {arg: ctor[arg] for arg in row.arguments if arg in ctor} == {
        arg: node[name] for arg, name in row.arguments.items() if arg in ctor
    }


def test_the_threshold_schema_accepts_what_the_supervisor_accepts():
    from esdrl.control import Threshold
    from esdrl.hparams import ES_WHEN

    for es_when in ES_WHEN:
        assert (
            validate(load([f"controller.supervisors.esdrl.es_when={es_when}"])).controller.supervisors["esdrl"].es_when
            == es_when
        )
        Threshold([("diag", "x")], 1.0, es_when=es_when)


def test_validate_returns_the_typed_configs_the_study_builds_from():
    from esdrl.config import ControllerConf, ScalarTVExperimentConf, Settings
    from esdrl.hparams import DDPGConfig, ESConfig, ReplayConfig, TrainConfig

    settings = validate(load())
    assert isinstance(settings, Settings)
    assert isinstance(settings.agent, DDPGConfig) and isinstance(settings.buffer, ReplayConfig)
    assert isinstance(settings.controller, ControllerConf) and isinstance(settings.controller.es, ESConfig)
    assert isinstance(settings.experiment, ScalarTVExperimentConf) and isinstance(
        settings.experiment.train, TrainConfig
    )
    assert settings.controller.es.low == -20.0  # interpolations resolved (${neg:${plant.action_bound}})


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "controller.init_key=plant..applied",
            r"controller.init_key='plant..applied' is invalid; allowed: null or a "
            r"key, names joined by dots",
        ),
        (
            "controller.supervisors.esdrl.keys=[diag.]",
            r"controller.supervisors.esdrl.keys=\['diag.'\] is invalid; "
            r"allowed: a list of keys, names joined by dots",
        ),
        (
            "controller.supervisors.esdrl.keys=[[diag,objective]]",
            r"controller.supervisors.esdrl.keys=.* is invalid; "
            r"allowed: a list of keys, names joined by dots",
        ),
    ],
)
def test_a_malformed_nested_key_names_its_config_key(override, message):
    with pytest.raises(ConfigError, match=f"^{message}"):
        validate(load([override]))


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "controller.supervisors.esdrl.warm_start_scales=[1.5]",
            r"controller.supervisors.esdrl.warm_start_scales=\[1.5\] is invalid; allowed: a list of values in \[0, 1\]",
        ),
        (
            "controller.supervisors.esdrl.handback=never",
            "controller.supervisors.esdrl.handback='never' is invalid; allowed: one of",
        ),
        (
            "controller.supervisors.esdrl.threshold=-1",
            "controller.supervisors.esdrl.threshold=-1.0 is invalid; allowed: > 0 with keys",
        ),
        (
            "controller.supervisors.drl.warm_start_checked=true",
            "controller.supervisors.drl.warm_start_checked=True is invalid; "
            "allowed: false, or true with warm_start_scales",
        ),
        (
            "controller.supervisors.esdrl.cost_key=diag..x",
            r"controller.supervisors.esdrl.cost_key='diag..x' is invalid",
        ),
        ("experiment.beams=1", "experiment.beams=1 is invalid; allowed: an integer ≥ 2"),
    ],
)
def test_the_lebt_hybrid_options_are_checked_naming_the_key(override, message):
    with pytest.raises(ConfigError, match=f"^{message}"):
        validate(load(["experiment=lebt_robustness", override]))


def test_a_good_reward_the_lebt_cannot_reach_is_refused():
    cfg = load(["experiment=lebt_robustness", "experiment.good_reward=5"])
    with pytest.raises(ConfigError, match=r"^experiment.good_reward=5.0 is invalid; allowed: a reward in \(0, 1\)"):
        validate(cfg)


def test_one_lebt_reward_weight_is_set_from_the_command_line_and_the_others_keep_their_defaults():
    from esdrl.harness.build import make_plant
    from esdrl.plants.lebt.reward import RewardWeights

    cfg = load(["experiment=lebt_kv", "plant.weights.w_e=500"])
    validate(cfg)
    weights = make_plant(cfg.plant, batch_size=1, seed=0).weights
    assert weights == RewardWeights(w_e=500.0)
    cfg = load(["experiment=lebt_kv", "plant.weights.w_e=-1"])
    with pytest.raises(ConfigError, match=r"^plant.weights.w_e=-1.0 is invalid; allowed: a weight ≥ 0"):
        validate(cfg)


def test_a_plant_override_under_the_main_job_is_a_one_line_config_error_not_a_traceback():
    cfg = load(["experiment=paper", "plant=lebt"])
    with pytest.raises(ConfigError, match=r"cannot be resolved .*the main job's studies each choose their plant"):
        validate(cfg)


def test_a_ship_to_folder_under_a_file_is_refused_before_any_training(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    cfg = load(["experiment.retrain=true", f"experiment.ship_to={blocker}/actors"])
    ok = load([f"experiment.ship_to={tmp_path}/new/x"])
    with pytest.raises(ConfigError, match=r"^experiment.ship_to=.* is invalid: .*a_file is a file"):
        validate(cfg)
    validate(ok)  # a folder that does not exist yet is fine: it is created
