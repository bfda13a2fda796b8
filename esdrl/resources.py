"""The files the package ships beside its code: the Hydra configs (``conf/``, with the LEBT lattice and the soft
IOC's PV map) and the trained actors (``checkpoints/``). They are package data, so a plain ``pip install .`` runs
from any folder; in a checkout, ``conf`` and ``checkpoints`` at the top level point here."""

from __future__ import annotations

from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent
"""The installed package's folder (``esdrl/``)."""

CONF_DIR = PACKAGE_ROOT / "conf"
"""The project's Hydra configs, by absolute path (Hydra would otherwise look for a Python package ``conf``)."""


def package_path(path: str | Path) -> Path:
    """``path`` as an absolute path: as given if absolute, from the current folder if it exists there, else the
    shipped file of that relative name (``checkpoints/fetch/actor.pt``, ``conf/ioc/lebt.yaml``)."""
    given = Path(path).expanduser()
    if given.is_absolute():
        return given
    return Path.cwd() / given if given.exists() else PACKAGE_ROOT / given
