"""Tensordict keys shared by plants, transforms and controllers (ARCHITECTURE.md, "One control step").

A plant writes its observation, its objective and diagnostics; transforms write exogenous inputs under
``("plant", ...)``; controllers read and write only these keys.
"""

OBSERVATION = "observation"
ACTION = "action"
REWARD = "reward"

# Written by every plant on reset and step: the objective of the *current* state (the ES cost y = V(o(t))),
# and a per-env status code (0 = ok).
OBJECTIVE = ("diag", "objective")
STATUS = ("diag", "status")

# The plant's step counter (int64); exogenous-input transforms derive time from it.
PLANT_STEP = ("plant", "step")

# Hybrid controller.
ACTION_RL = "action_rl"
ACTION_ES = "action_es"
BETA = "beta"
ES_THETA = ("es", "theta")
ES_STEP = ("es", "step")
ES_ENGAGED = ("es", "engaged")
SUPERVISOR_STEP = ("supervisor", "step")
SUPERVISOR_ES_MODE = ("supervisor", "es_mode")

SEGMENT_END = ("next", "segment_end")
"""Set by the trainer on the last stored step of each env's piece of a collected batch (or at an episode end):
stored pieces of one env are not adjacent in the buffer, so whatever walks along episodes (HER) stops there."""
