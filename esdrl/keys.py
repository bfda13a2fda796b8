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
SUPERVISOR_HISTORY = ("supervisor", "history")  # the last values a progress supervisor watched
SUPERVISOR_PREDICTED = ("supervisor", "predicted_objective")  # the predicted reward of the RL action
ES_START = ("hybrid", "es_start")  # ES's warm start at a hand-off (the RL action, or a feasible scaling of it)
ES_TRACK = ("hybrid", "es_track")  # the setting ES steps from (the one in force, or a feasible scaling of it)

SEGMENT_END = ("next", "segment_end")
"""Set by the trainer on the last stored step of each env's piece of a collected batch (or at an episode end):
stored pieces of one env are not adjacent in the buffer, so whatever walks along episodes (HER) stops there."""


DOTTED = "names joined by dots, each a letter or _ then letters, digits or _ (diag.x_mean, observation)"
"""How a config writes a tensordict key (what :func:`from_dotted` reads)."""


def is_dotted(text) -> bool:
    """Whether ``text`` is a key as a config writes it (:data:`DOTTED`)."""
    names = text.split(".") if isinstance(text, str) else [""]
    return all(n and (n[0].isalpha() or n[0] == "_") and all(c.isalnum() or c == "_" for c in n) for n in names)


def from_dotted(text: str):
    """The tensordict key a config writes as ``text``: ``"diag.x_mean"`` → ``("diag", "x_mean")``, a single name
    stays a string (``"observation"``). Every config key of the project is written this way."""
    if not is_dotted(text):
        raise ValueError(f"key={text!r} is invalid; allowed: {DOTTED}")
    names = tuple(text.split("."))
    return names[0] if len(names) == 1 else names
