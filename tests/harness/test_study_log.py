"""A finished study as an offline wandb run: config, summary, figures and (main job) the claims table in the run
folder, and no connection attempted beyond this machine."""

import socket

import pytest
from hydra import compose, initialize_config_dir

from esdrl.cli import run_experiment
from esdrl.config import CONF_DIR
from esdrl.harness.study_log import summary_numbers

pytest.importorskip("wandb")


def test_summary_numbers_flatten_the_finite_numbers_and_leave_lists_out():
    result = {"a": {"b": 1, "c": [1, 2], "d": float("nan"), "e": True}, "f": 2.5, "g": "text"}
    assert summary_numbers(result) == {"a/b": 1.0, "f": 2.5}


@pytest.fixture
def no_network(monkeypatch):
    """Any connection beyond this machine (loopback and unix sockets: wandb's own service) fails the test."""
    attempts, connect = [], socket.socket.connect

    def guarded(sock, address):
        local = isinstance(address, (str, bytes)) or str(address[0]) in ("127.0.0.1", "::1", "localhost")
        if not local:
            attempts.append(address)
            raise OSError(f"network blocked in this test: {address}")
        return connect(sock, address)

    monkeypatch.setattr(socket.socket, "connect", guarded)
    monkeypatch.delenv("WANDB_MODE", raising=False)
    yield attempts


def test_a_study_logged_to_wandb_writes_an_offline_run_with_config_summary_and_figures(tmp_path, no_network, written):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["experiment=lebt_kv", "logging=wandb", "progress=false"])
    run_experiment(cfg, tmp_path)
    runs = sorted((tmp_path / "wandb").glob("offline-run-*"))
    assert len(runs) == 1 and no_network == []
    record = next(runs[0].glob("run-*.wandb"))
    assert written(record, b"lebt_kv") and written(record, b"x_peak_mm")  # the run's name, its summary's numbers
    images = list((runs[0] / "files" / "media" / "images" / "figures").glob("*.png"))
    assert {p.name.split("_0_")[0] for p in images} == {p.stem for p in (tmp_path / "figures").glob("*.png")}
