"""Where a result came from: the commit, the CPU that measured it, and the manifest written beside a shipped actor."""

from __future__ import annotations

import hashlib
import json
import platform
import subprocess
import sys
from pathlib import Path


def git_commit() -> str:
    """``git rev-parse HEAD`` of the package's checkout (``"unknown"`` outside a git checkout)."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def git_dirty() -> bool:
    """Whether the package's checkout has uncommitted changes to tracked files (False outside a git checkout)."""
    try:
        out = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        )
        return bool(out.stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        return False


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; ``platform.processor()`` elsewhere). Evaluations are bit-exact on
    one CPU model, but another one's matrix kernels round differently and chaotic dynamics (contacts) amplify it."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


MANIFEST = "manifest.json"


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def file_hashes(out_dir: Path) -> dict[str, str]:
    """``{name: sha256}`` of the actor files (``*.pt``) and training curves (``*.csv``) in ``out_dir``: a
    manifest's record of what it describes."""
    return {p.name: file_sha256(p) for p in sorted([*Path(out_dir).glob("*.pt"), *Path(out_dir).glob("*.csv")])}


def write_manifest(out_dir: Path, fields: dict) -> Path:
    """``manifest.json`` in ``out_dir``: the command that ran, the commit, the CPU, then ``fields``, and the SHA-256
    of every actor and curve file there (``files``: an actor's is checked when it is loaded)."""
    manifest = {
        "command": " ".join(["python -m esdrl.cli", *sys.argv[1:]]),
        "git_commit": git_commit(),
        "cpu": cpu_model(),
        **fields,
        "files": file_hashes(out_dir),
    }
    path = Path(out_dir) / MANIFEST
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(manifest, indent=2, allow_nan=False))
    return path
