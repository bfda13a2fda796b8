"""What the hybrid-tuning scripts (tune_lebt_hybrid.py, tune_fetch_hybrid.py) print and save after their table."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path


def rank(names: Sequence[str], gain: Callable[[str], float], what: str, top: int = 5) -> list[str]:
    """``names`` by ``gain`` (a candidate's mean paired margin), best first; prints the first ``top`` with it."""
    ranked = sorted(names, key=lambda n: -gain(n))
    for place, name in enumerate(ranked[:top], 1):
        print(f"{place}. {name}: {what} {gain(name):+.4f}")
    return ranked


def save(path: Path | None, table: dict, ranked: list[str], **run) -> None:
    """The table, the ranking and the run's description (seed, tuning, size) as JSON, if ``path`` is given."""
    if path is not None:
        path.write_text(json.dumps({**run, "table": table, "ranked": ranked}, indent=1))
