"""Objects are built from ``_target_`` nodes: the supervisor table and the logger table are the only lists."""

import pytest
import torch
from hydra import compose, initialize_config_dir

import esdrl.cli  # noqa: F401  (registers schemas and resolvers)
from esdrl.config import CONF_DIR, SUPERVISORS, SupervisorConf, validate
from esdrl.control import AlwaysES, HandoffOnce, Threshold
from esdrl.harness.build import make_controller, make_logger, make_supervisor, uses_rl


@pytest.mark.parametrize("kind", sorted(SUPERVISORS))
def test_every_supervisor_kind_builds_the_class_its_row_names(kind):
    predictor = (lambda td, action: td) if SUPERVISORS[kind].predictive else None
    supervisor = make_supervisor(SupervisorConf(kind=kind, keys=["diag.objective"], threshold=0.5), predictor)
    module, _, name = SUPERVISORS[kind].target.rpartition(".")
    assert type(supervisor).__module__ == module and type(supervisor).__name__ == name


def test_supervisor_arguments_and_dotted_keys_reach_the_object():
    threshold = make_supervisor(
        SupervisorConf(
            kind="threshold", keys=["diag.x_mean", "observation"], threshold=0.2, hysteresis=0.1, es_when="below"
        )
    )
    assert isinstance(threshold, Threshold)
    assert threshold.watch == [("diag", "x_mean"), "observation"]
    assert (threshold.threshold, threshold.hysteresis, threshold.sign) == (0.2, 0.1, -1.0)
    assert make_supervisor(SupervisorConf(kind="handoff_once", handoff_step=7)).handoff_step == 7
    assert isinstance(make_supervisor(SupervisorConf(kind="handoff_once")), HandoffOnce)


def test_a_predictive_kind_needs_a_plant_that_predicts():
    from esdrl.config import ConfigError

    with pytest.raises(ConfigError, match="kind='predictive'.*needs a plant that predicts"):
        make_supervisor(SupervisorConf(kind="predictive", keys=["diag.x_mean"], threshold=0.5), None)


def test_the_lebt_esdrl_chain_scales_its_warm_start_and_recovers_after_a_failed_step():
    from esdrl import keys
    from esdrl.control.feasibility import FeasibleScaling
    from esdrl.harness.build import plant_predictor
    from esdrl.plants.lebt.env import LEBTEnv

    settings = validate(load(["experiment=lebt_robustness"]))
    plant = LEBTEnv(batch_size=2)
    policy = make_controller("esdrl", settings.controller, actor=torch.nn.Identity(), predictor=plant_predictor(plant))
    warm, recovery = [m for m in policy.module if isinstance(m, FeasibleScaling)]
    assert (warm.rows, warm.out_key, warm.predictor) == ("handoff", keys.ES_START, None)  # a fixed blend of u_RL
    assert warm.scales.tolist() == [0.5]
    assert (recovery.rows, recovery.out_key, recovery.source_key) == (
        "failed",
        keys.ES_TRACK,
        ("plant", "applied_action"),
    )
    assert recovery.predictor is not None and recovery.limit.threshold == pytest.approx(0.01778)
    assert (policy.es.init_key, policy.es.track_key, policy.es.cost_key) == (
        keys.ES_START,
        keys.ES_TRACK,
        ("diag", "graded_cost"),
    )
    es_alone = make_controller("es", settings.controller, actor=None)
    assert es_alone.es.cost_key == keys.OBJECTIVE  # ES alone climbs the paper's objective


def load(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_the_lebt_controllers_build_from_the_validated_settings():
    settings = validate(load(["experiment=lebt_robustness"]))
    assert settings.controller.key("init_key") == ("plant", "applied_action")
    es_only = make_controller("es", settings.controller, actor=None)
    assert isinstance(es_only.supervisor, AlwaysES) and es_only.actor is None
    assert es_only.es.init_key == ("plant", "applied_action") and es_only.es.track_key == ("plant", "applied_action")
    assert not uses_rl(settings.controller, ["es"]) and uses_rl(settings.controller, ["es", "esdrl"])
    with pytest.raises(ValueError, match="controller.supervisors.drl .* needs a trained actor"):
        make_controller("drl", settings.controller, actor=None)


def test_loggers_come_from_the_backend_table(tmp_path):
    from torchrl.record.loggers import CSVLogger

    assert isinstance(make_logger(validate(load(["experiment=scalar_tv"])).logging, tmp_path, "x"), CSVLogger)
    assert make_logger(validate(load(["experiment=scalar_tv", "logging.backend=none"])).logging, tmp_path, "x") is None


def test_a_controllers_own_es_change_is_checked_before_any_work_naming_its_key():
    from esdrl.config import ConfigError
    from esdrl.harness.build import check_study
    from esdrl.harness.fetch_actor import make_fetch_plant

    cfg = load(["experiment=fetch_moving_goal", "controller.supervisors.esdrl_residual.es.alpha=-1"])
    settings = validate(cfg)
    with pytest.raises(
        ConfigError,
        match=r"^controller.supervisors.esdrl_residual.es.alpha=-1 is invalid; allowed: a finite number > 0",
    ):
        check_study(settings, lambda: make_fetch_plant(settings.plant, 1, 0, max_steps=10, num_workers=1))
