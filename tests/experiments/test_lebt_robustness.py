"""A tiny smoke of the LEBT robustness run (ES alone under the perturbation schedules) through the CLI entry point."""

import json
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from esdrl.cli import run_experiment

CONF = Path(__file__).resolve().parents[2] / "conf"


def compose_cfg(overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_es_alone_under_schedules_writes_metrics_and_figure(tmp_path):
    cfg = compose_cfg(
        [
            "experiment=lebt_robustness",
            "experiment.beams=2",
            "experiment.steps=130",
            "experiment.plateau=[100,130]",
            "experiment.windows=[[0,100]]",
            "experiment.controllers=[es]",
            "progress=false",
        ]
    )
    result = run_experiment(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    es = saved["metrics"]["es"]
    assert es["mean_reward"]["n"] == 2
    assert es["steps_in_es_mode"]["mean"] == 130
    assert saved["metrics"]["hold"]["steps_in_es_mode"]["mean"] == 0  # the no-control baseline ran too
    assert es["solver_failures"]["mean"] == 0
    assert 0.4 < es["mean_reward"]["mean"] <= 1.0
    assert result["metrics"]["es"]["final_reward"]["mean"] == es["final_reward"]["mean"]
    assert (tmp_path / "figures" / "lebt_robustness.png").read_bytes()[:4] == b"\x89PNG"


def test_kv_figure_of_the_nominal_setting(tmp_path):
    result = run_experiment(compose_cfg(["experiment=lebt_kv"]), tmp_path)
    assert result["status"] == "OK"
    assert 10.0 < result["y_peak_mm"] < 11.5  # the lattice's nominal peak is 10.85 mm
    assert (tmp_path / "figures" / "kv_solution.png").exists()


def tiny_actor(path):
    """An untrained 1 x 8 actor on a 4 x 10 profile, saved as lebt_train ships one."""
    from esdrl.harness.lebt_actor import ProfilePreprocess, save_actor
    from esdrl.hparams import NetworkConfig
    from esdrl.training.networks import FlatMLP

    torch.manual_seed(0)
    net = FlatMLP([torch.Size([4, 10])], 22, NetworkConfig(8, 1))
    pre = ProfilePreprocess(400, torch.zeros(4, 10), torch.full((4, 10), 1e-2))
    return save_actor(net, NetworkConfig(8, 1), pre, 0.05, path)


def test_every_controller_with_an_untrained_actor_writes_the_study_metrics(tmp_path):
    actor = tiny_actor(tmp_path / "actor.pt")
    steps = 40
    cfg = compose_cfg(
        [
            "experiment=lebt_robustness",
            "experiment.beams=2",
            f"experiment.steps={steps}",
            "experiment.plateau=[10,20]",
            "experiment.windows=[[0,10],[10,40],[0,40]]",
            f"experiment.actor={actor}",
            "progress=false",
        ]
    )
    result = run_experiment(cfg, tmp_path / "run")
    m = result["metrics"]
    assert set(m) == {"hold", "drl", "es", "es_warm", "esdrl", "esdrl_reward", "esdrl_reactive"}
    assert result["beams"] == 2 and result["seed"] == 0 and result["tuning_seed"] == 1
    assert m["drl"]["steps_in_es_mode"]["mean"] == 0
    assert m["es"]["steps_in_es_mode"]["mean"] == steps and m["es"]["es_share_steps_0_40"]["mean"] == 1
    assert m["es_warm"]["steps_in_es_mode"]["mean"] == steps - 1  # RL at step 0, then ES for good
    assert m["es_warm"]["handoffs_to_es"]["mean"] == 1 and m["es_warm"]["first_es_step"]["median"] == 2
    # the untrained actor's actions are ±0.05 T/m around Q(0), predicted safe before the drift: RL mode throughout
    assert m["esdrl"]["steps_in_es_mode"]["mean"] == 0 and m["esdrl"]["first_es_step"]["mean"] is None
    for name, metrics in m.items():  # every failed step belongs to one mode
        split = [
            a + b
            for a, b in zip(metrics["failed_steps_rl_mode"]["per_seed"], metrics["failed_steps_es_mode"]["per_seed"])
        ]
        assert split == metrics["solver_failures"]["per_seed"], name
    r = m["drl"]["mean_reward_steps_0_10"]
    assert r["n"] == 2 and r["ci95"] > 0 and 0 < r["mean"] <= 1 and r["minimum"] <= r["median"]
    assert (tmp_path / "run" / "figures" / "lebt_robustness.png").read_bytes()[:4] == b"\x89PNG"


def test_the_predictive_supervisor_hands_off_where_the_shipped_actor_degrades_and_beats_it(tmp_path):
    cfg = compose_cfg(
        [
            "experiment=lebt_robustness",
            "experiment.beams=2",
            "experiment.controllers=[drl,esdrl]",
            "experiment.hold_baseline=false",
            "progress=false",
        ]
    )
    m = run_experiment(cfg, tmp_path)["metrics"]
    first = m["esdrl"]["first_es_step"]["per_seed"]
    assert all(120 <= f <= 200 for f in first)  # as the drift grows (the paper: ~step 160)
    assert max(m["esdrl"]["failed_steps_rl_mode"]["per_seed"]) <= 2  # the prediction keeps RL's failed steps out
    assert min(m["drl"]["failed_steps_rl_mode"]["per_seed"]) > 100  # which DRL alone takes on the plateau
    gain = [
        e - d
        for e, d in zip(
            m["esdrl"]["mean_reward_steps_0_500"]["per_seed"], m["drl"]["mean_reward_steps_0_500"]["per_seed"]
        )
    ]
    assert min(gain) > 0.3
    assert m["esdrl"]["es_share_steps_400_500"]["mean"] < 0.5  # back to RL as the drift goes


def test_the_tuning_beams_are_refused_unless_tuning(tmp_path):
    from esdrl.config import ConfigError, validate

    with pytest.raises(ConfigError, match="experiment.seed=1 is invalid.*tuning_seed"):
        validate(compose_cfg(["experiment=lebt_robustness", "experiment.seed=1"]))
    with pytest.raises(ConfigError, match="experiment.tuning=True is invalid"):
        validate(compose_cfg(["experiment=lebt_robustness", "experiment.seed=3", "experiment.tuning=true"]))
    validate(compose_cfg(["experiment=lebt_robustness", "experiment.seed=1", "experiment.tuning=true"]))


@pytest.mark.slow
def test_shipped_actor_reproduces_its_manifest_on_the_first_beams():
    from esdrl.harness.lebt_actor import load_actor
    from esdrl.harness.lebt_actor_eval import evaluate_actor
    from esdrl.resources import PACKAGE_ROOT as REPO_ROOT

    manifest = json.loads((REPO_ROOT / "checkpoints" / "lebt" / "manifest.json").read_text())
    cfg = compose_cfg(["experiment=lebt_eval"])
    ev = manifest["config"]["experiment"]["eval"]
    beams = 8
    m = evaluate_actor(
        cfg.plant,
        load_actor("checkpoints/lebt/actor.pt", out_key="action"),
        beams,
        ev["seed"],
        generations=1,
        lam=2,
        optimiser_seed=0,
        closed_loop_steps=1,
    )
    # 1e-4: the float32 matrix products round differently with the thread count (1.2e-5 seen between a lone run and
    # the suite); a different actor or a different beam moves R by > 1e-2
    assert m["per_beam"]["actor_reward"] == pytest.approx(manifest["per_beam_actor_reward"][:beams], abs=1e-4)
    assert manifest["wall_time_s"] <= 3600


def _wire_overrides(port, controllers, beams=2, steps=12):
    study = [
        "experiment=lebt_robustness",
        f"experiment.beams={beams}",
        f"experiment.steps={steps}",
        "experiment.plateau=[4,6]",
        "experiment.windows=[[0,3],[3,6]]",
        f"experiment.controllers={controllers}",
        "progress=false",
    ]
    wire = [
        "plant=epics",
        f"plant.address_list=[127.0.0.1:{port}]",
        f"plant.server_port={port}",
        "plant.reconnect_timeout=0.5",
    ]
    return study, wire


@pytest.fixture
def ioc():
    """One soft IOC (the shipped conf/ioc/lebt.yaml) on a free port, served from a thread of this process."""
    from esdrl.plants.epics.ioc import SoftIOC, ThreadedIOC
    from tests.plants.epics.conftest import free_port, ioc_conf

    port = free_port()
    served = ThreadedIOC(SoftIOC(ioc_conf()), port).start()
    yield served, port
    served.stop()


def test_the_wire_study_equals_the_in_process_study_beam_by_beam(ioc, tmp_path):
    """plant=epics against the soft IOC: every metric equals the in-process study run with the same per-beam
    seeding (beam i: LEBTEnv(batch_size=1, seed=seed + i) under the same drift, client-side), bit for bit."""
    from esdrl.config import validate
    from esdrl.experiments import lebt_robustness as study
    from esdrl.harness.metrics import strict_json

    _, port = ioc
    overrides, wire = _wire_overrides(port, "[es,es_warm,esdrl_reactive]")
    result = run_experiment(compose_cfg(overrides + wire), tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["protocol"] == "per_beam_wire" and saved["wire_latency_ms"]["steps"] == 4 * 2 * 12
    assert set(saved["metrics"]) == {"hold", "es", "es_warm", "esdrl_reactive"}
    local = compose_cfg(overrides)  # plant=lebt, the study's perturbation applied in the client
    settings = validate(local)
    actor = study.rl_actor(local, tmp_path, settings)  # the shipped one, as the wire study loaded it
    uses_rl = {name: name != "hold" and settings.controller.supervisors[name].uses_rl for name in saved["metrics"]}
    expected = {
        name: study.controller_metrics(
            study.run_controller_per_beam(local, settings, name, actor if uses_rl[name] else None), local.experiment
        )
        for name in saved["metrics"]
    }
    assert saved["metrics"] == strict_json({"metrics": expected})["metrics"]
    assert result["metrics"]["es"]["steps_in_es_mode"]["per_seed"] == [12, 12]
    assert saved["metrics"]["es"]["mean_reward"]["per_seed"] != saved["metrics"]["hold"]["mean_reward"]["per_seed"]


def test_the_wire_study_refuses_predictive_controllers_in_one_line(ioc):
    from esdrl.config import ConfigError, validate
    from esdrl.experiments import lebt_robustness as study

    _, port = ioc
    overrides, wire = _wire_overrides(port, "[es,esdrl]")
    cfg = compose_cfg(overrides + wire)
    with pytest.raises(ConfigError, match="'esdrl', which cannot run on plant=epics: kind=predictive") as err:
        study.preflight(cfg, validate(cfg))
    assert "\n" not in str(err.value)


def test_a_lost_machine_stops_the_wire_study_with_the_beams_done_saved(ioc, tmp_path, monkeypatch):
    from esdrl.experiments import lebt_robustness as study
    from esdrl.plants.epics.env import MachineLost

    served, port = ioc
    overrides, wire = _wire_overrides(port, "[es]", beams=3, steps=6)
    real, calls = study.run_closed_loop, []

    def lose_the_machine_at_the_fifth_run(*args, **kwargs):  # hold's 3 beams, es's first, then the IOC stops
        calls.append(1)
        if len(calls) == 5:
            served.stop()
        return real(*args, **kwargs)

    monkeypatch.setattr(study, "run_closed_loop", lose_the_machine_at_the_fifth_run)
    with pytest.raises(MachineLost):
        run_experiment(compose_cfg(overrides + wire), tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["stopped"]["controller"] == "es" and saved["stopped"]["beams_done"] == 1
    assert saved["stopped"]["pv"].startswith("LEBT:") and saved["stopped"]["pv"] in saved["stopped"]["message"]
    assert saved["metrics"]["hold"]["mean_reward"]["n"] == 3 and saved["metrics"]["es"]["mean_reward"]["n"] == 1
    assert set(torch.load(tmp_path / "traces.pt")) == {"hold", "es"}


def test_a_retrained_actor_comes_from_the_studys_own_training_settings(tmp_path):
    from esdrl.config import validate
    from esdrl.experiments import lebt_robustness as study

    tiny = [
        "experiment.training.train_envs=2",
        "experiment.training.episode_steps=2",
        "experiment.training.stats_beams=8",
        "experiment.training.train.frames_per_batch=4",
        "experiment.training.train.updates_per_batch=1",
        "experiment.training.train.total_frames=8",
        "experiment.training.curriculum.groups=[[0,1,2,3,4,5,6,7,8,9,10],[11,12,13,14,15,16,17,18,19,20,21]]",
        "experiment.training.curriculum.budgets.I={min_episodes:2,max_episodes:4}",
        "experiment.training.curriculum.budgets.II={min_episodes:2,max_episodes:4}",
        "agent.batch_size=4",
        "agent.network.width=8",
        "buffer.size=200",
    ]
    cfg = compose_cfg(["experiment=lebt_robustness", "experiment.retrain=true", "logging.backend=none", *tiny])
    actor = study.rl_actor(cfg, tmp_path, validate(cfg))
    assert (tmp_path / "train" / "checkpoints").is_dir()
    td = study.make_plant(validate(cfg).plant, batch_size=1, seed=0).reset()
    assert torch.isfinite(actor(td).get("action_rl")).all()
