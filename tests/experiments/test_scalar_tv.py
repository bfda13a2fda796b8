"""A tiny smoke of the Fig. 1 study through the same entry point as the CLI."""

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from esdrl.cli import run_experiment
from esdrl.config import ConfigError, validate
from esdrl.training.curves import shipped_curves

CONF = Path(__file__).resolve().parents[2] / "conf"


def reject_nan(constant):
    raise ValueError(f"metrics.json is not strict JSON: {constant}")


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=["experiment=scalar_tv", *overrides])


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "controller.supervisors.esdrl.hysteresis=0.5",
            r"controller.supervisors.esdrl.hysteresis=0.5 is invalid: "
            r"ES hands back to RL only once diag.objective > 1.49",
        ),
        ("controller.supervisors.esdrl.threshold=1.5", r"controller.supervisors.esdrl.threshold=1.5 is invalid"),
        ("plant.x0_high=20", r"plant.x_max=10.0 is invalid"),
    ],
)
def test_every_object_is_checked_before_any_training(tmp_path, override, message):
    cfg = compose_cfg([override, "progress=false"])
    validate(cfg)  # the config alone is fine: the plant and the supervisor's range are what fail
    with pytest.raises(ConfigError, match=message):
        run_experiment(cfg, tmp_path)
    assert not (tmp_path / "train").exists()


def test_fig1_smoke_writes_metrics_and_figure(tmp_path):
    overrides = [
        "experiment=scalar_tv",
        "experiment.retrain=true",
        f"experiment.ship_to={tmp_path / 'shipped'}",
        "experiment.seeds=[0,1]",
        "experiment.horizon_s=1.0",
        "experiment.controllers=[drl,es,es_warm,esdrl]",
        "experiment.train.total_frames=400",
        "experiment.train.init_random_frames=100",
        "experiment.train.updates_per_batch=5",
        "experiment.train.checkpoint_every=200",
        "progress=false",
        "logging=csv",
    ]
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    result = run_experiment(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text(), parse_constant=reject_nan)
    assert saved["metrics"] == json.loads(json.dumps(result["metrics"]))
    assert all(stats["failed_fraction"] == 0.0 for per_f in saved["metrics"].values() for stats in per_f.values())
    assert set(saved["metrics"]) == {"drl", "es", "es_warm", "esdrl"}
    for per_f in saved["metrics"].values():
        assert set(per_f) == {"f=0.05", "f=5"}
        for stats in per_f.values():
            assert stats["mean_v_last_half"]["n"] == 2
    # ES keeps V high at both frequencies even in one second
    for f in ("f=0.05", "f=5"):
        assert saved["metrics"]["es"][f]["mean_v_last_half"]["mean"] > 0.95
    for name in ("fig1_scalar_tv.png", "fig1_beta.png"):  # the figure and its hybrid's β(t)
        assert (tmp_path / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for seed in (0, 1):
        assert (tmp_path / "train" / f"seed{seed}" / "checkpoints" / "last.pt").exists()
        assert list((tmp_path / "train" / f"seed{seed}").glob("*/scalars/train_*.csv"))
    # the shipped actors act exactly as the trained ones did: a run from them gives the same DRL numbers
    again = compose_cfg(
        [
            "experiment.seeds=[0,1]",
            "experiment.horizon_s=1.0",
            "experiment.controllers=[drl]",
            f"experiment.actors={tmp_path / 'shipped'}",
            "progress=false",
        ]
    )
    from_shipped = run_experiment(again, tmp_path / "from_shipped")
    for f, stats in saved["metrics"]["drl"].items():  # equal up to the batch size's rounding in the matrix products
        again_f = from_shipped["metrics"]["drl"][f]
        assert again_f["mean_v_last_half"]["per_seed"] == pytest.approx(stats["mean_v_last_half"]["per_seed"], rel=1e-5)
        assert again_f["fraction_v_above"] == stats["fraction_v_above"]
    manifest = json.loads((tmp_path / "shipped" / "manifest.json").read_text())
    assert manifest["seeds"] == [0, 1] and manifest["config"]["experiment"]["train"]["total_frames"] == 400
    # one training curve per seed beside its actor, hashed in the manifest: 400 frames in batches of 100
    assert set(manifest["files"]) == {"seed0.pt", "seed1.pt", "curve_seed0.csv", "curve_seed1.csv"}
    curves = shipped_curves(tmp_path / "shipped")
    assert set(curves) == {"seed0", "seed1"}
    assert [f for f, _ in curves["seed0"]["train", "reward"]] == [100, 200, 300, 400]


def test_missing_shipped_actors_fail_before_any_work(tmp_path):
    cfg = compose_cfg([f"experiment.actors={tmp_path / 'none'}", "experiment.seeds=[0,7]", "progress=false"])
    with pytest.raises(
        ConfigError,
        match=r"experiment.actors=.* is invalid: .*seed0.pt does not exist \(2 files "
        r"missing\); allowed: .*experiment.retrain=true",
    ):
        run_experiment(cfg, tmp_path / "run")
    assert not (tmp_path / "run" / "metrics.json").exists()
