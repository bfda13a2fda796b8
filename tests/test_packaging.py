"""A plain (non-editable) install is self-contained: in a fresh venv, run from another folder, the package finds
its configs, lattice and shipped actors as package data and runs a study (slow: it installs the dependencies)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_a_non_editable_install_runs_a_study_from_another_folder(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    pip = subprocess.run(
        [str(venv / "bin" / "pip"), "install", "-q", str(ROOT)], capture_output=True, text=True, timeout=1800
    )
    assert pip.returncode == 0, pip.stderr[-2000:]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path)}
    run = subprocess.run(
        [str(venv / "bin" / "esdrl"), "experiment=lebt_kv", "hydra.run.dir=out", "progress=false"],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    metrics = json.loads((elsewhere / "out" / "metrics.json").read_text())
    assert metrics["status"] == "OK" and metrics["r_max_mm"] == 25.4
    code = (
        "from esdrl.training.policies import shipped_path; from esdrl.resources import CONF_DIR; "
        "print(shipped_path('checkpoints/lebt/actor.pt').is_file(), (CONF_DIR / 'lebt' / 'lattice.yaml').is_file(), "
        "'site-packages' in str(CONF_DIR))"
    )
    found = subprocess.run(
        [str(venv / "bin" / "python"), "-c", code], cwd=elsewhere, env=env, capture_output=True, text=True
    )
    assert found.stdout.split() == ["True", "True", "True"], found.stderr
    assert not os.path.islink(venv / "lib")  # a real copy, not a link into the checkout
