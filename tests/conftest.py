"""Shared test setup: deterministic, single-threaded torch (2 shared cores; see README); derandomized hypothesis."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("WANDB_MODE", "offline")

import torch  # noqa: E402

torch.set_num_threads(1)

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

# the same examples on every run, so a CI run is red only for a change, not for a lucky draw;
# HYPOTHESIS_PROFILE=explore draws fresh ones
settings.register_profile("deterministic", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))


@pytest.fixture
def written():
    """``written(path, text, within_s=20)``: whether ``text`` appears in the file ``path`` within ``within_s`` —
    wandb's service process writes an offline run's record file on its own, and may still be flushing it when
    ``finish`` has returned."""
    import time

    def appears(path, text: bytes, within_s: float = 20.0) -> bool:
        deadline = time.monotonic() + within_s
        while time.monotonic() < deadline:
            if text in path.read_bytes():
                return True
            time.sleep(0.2)
        return False

    return appears
