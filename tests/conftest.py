"""Shared test setup: deterministic, single-threaded torch (2 shared cores; see README); derandomized hypothesis."""
import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("WANDB_MODE", "offline")

import torch  # noqa: E402

torch.set_num_threads(1)

from hypothesis import settings  # noqa: E402

# the same examples on every run, so a CI run is red only for a change, not for a lucky draw;
# HYPOTHESIS_PROFILE=explore draws fresh ones
settings.register_profile("deterministic", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))
