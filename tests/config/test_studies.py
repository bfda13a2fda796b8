"""The table of studies: every study is a row, composes to its schema, validates and preflights from its defaults;
an unknown name is refused before any study module is imported; the plants named are plant options."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import esdrl.cli  # noqa: F401  (registers the schemas with Hydra)
from esdrl.config import CONF_DIR, PLANTS, ConfigError, validate
from esdrl.config.studies import EXPERIMENT_PLANT, STUDIES, study


def compose_study(name: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=[f"experiment={name}", "progress=false"])


def test_every_experiment_file_is_a_row_and_every_row_a_module():
    files = {p.stem for p in (CONF_DIR / "experiment").glob("*.yaml")} - {"fetch_train_paper"}  # a second recipe
    assert set(STUDIES) == files
    for name, row in STUDIES.items():
        assert Path(row.load().__file__).stem == name
        assert callable(row.run)


@pytest.mark.parametrize("name", sorted(STUDIES))
def test_every_study_composes_to_its_schema_validates_and_preflights(name):
    cfg = compose_study(name)
    assert OmegaConf.get_type(cfg.experiment) is STUDIES[name].schema
    settings = validate(cfg)
    assert isinstance(settings.experiment, STUDIES[name].schema)
    if name != "paper":  # the main job's preflight is every study's (tests/experiments/test_paper.py)
        STUDIES[name].preflight(cfg, settings)


def test_every_study_names_a_plant_option():
    assert set(EXPERIMENT_PLANT) == set(STUDIES) - {"paper"}  # the main job runs the others
    assert set(EXPERIMENT_PLANT.values()) <= set(PLANTS.values())


def test_an_unknown_study_is_refused_before_any_study_module_is_imported():
    code = (
        "import sys\n"
        "from esdrl.config.studies import study\n"
        "try:\n    study('nope')\nexcept Exception as err:\n    print(type(err).__name__, err)\n"
        "print(sorted(m for m in sys.modules if m.startswith('esdrl.experiments.')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    lines = out.stdout.strip().splitlines()
    assert lines[0].startswith("ConfigError experiment.name='nope' is invalid; allowed: fetch_eval, fetch_goal_map")
    assert lines[-1] == "[]"
    with pytest.raises(ConfigError):
        study("nope")


def test_a_study_reads_its_settings_not_the_raw_config():
    """``cfg`` reaches a study only as the run's record (manifests, checkpoints, the main job's composition):
    no study module reads a value from it (``cfg.x`` or ``cfg[...]``); everything comes from ``settings``."""
    import ast

    for name, row in STUDIES.items():
        tree = ast.parse(Path(row.load().__file__).read_text())
        reads = [
            node.lineno
            for node in ast.walk(tree)
            if isinstance(node, (ast.Attribute, ast.Subscript))
            and isinstance(node.value, ast.Name)
            and node.value.id == "cfg"
        ]
        assert not reads, f"{name} reads the raw config on lines {reads}"
