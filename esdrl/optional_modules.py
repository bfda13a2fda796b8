"""Optional modules that are not installed, marked as such once, so the dependencies' hot paths stop looking.

tensordict's ``TensorDict.from_any`` — run on every output of every ``TensorDictModule``, five times per DDPG
update and on every collection step — asks ``importlib.util.find_spec("pandas")`` each time. Without pandas that
lookup walks every ``sys.path`` entry, a noticeable share of a small network's update
(``scripts/bench_ddpg_update.py`` prints the update's cost). A ``None`` entry in ``sys.modules`` is Python's own
mark for "not importable": ``find_spec`` then returns ``None`` at once and ``import pandas`` raises
``ImportError`` as before, so no behaviour changes.
"""

from __future__ import annotations

import importlib.util
import sys

LOOKED_UP_ON_HOT_PATHS = ("pandas",)


def mark_missing(names: tuple[str, ...] = LOOKED_UP_ON_HOT_PATHS) -> list[str]:
    """Mark each of ``names`` that cannot be imported as missing in ``sys.modules``; return those marked.
    Installed or already imported modules are left alone."""
    marked = []
    for name in names:
        if name not in sys.modules and importlib.util.find_spec(name) is None:
            sys.modules[name] = None
            marked.append(name)
    return marked
