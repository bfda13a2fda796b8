"""Client-side magnet limits: what the machine plant may write, checked before every write.

A requested setting is made safe in three steps, in this order: a non-finite request is refused whole (the last
good setting stays in force: nothing is written), every magnet is clipped into ``[low, high]``, and, with a ramp
limit, each change from the previous setting is clipped to ``±ramp`` (the previous setting is inside the limits,
so the result stays inside them). :meth:`SetpointGuard.check` then verifies the numbers about to go on the wire
once more, independently of how they were made, and raises :class:`UnsafeWrite` rather than send a value that
breaks any of the three rules.
"""

from __future__ import annotations

import numpy as np

from esdrl.plants.epics.pvmap import Limits


class UnsafeWrite(RuntimeError):
    """A write that would break a limit (a bug upstream of the wire: never sent)."""


class SetpointGuard:
    """Makes requested magnet settings safe (module docstring) against ``limits`` for ``names`` (the setpoint
    PVs, for messages)."""

    def __init__(self, limits: Limits, names: tuple[str, ...]):
        self.low = np.asarray(limits.low, dtype=np.float64)
        self.high = np.asarray(limits.high, dtype=np.float64)
        self.ramp = None if limits.ramp is None else np.asarray(limits.ramp, dtype=np.float64)
        self.names = names

    def safe(self, request: np.ndarray, previous: np.ndarray) -> tuple[np.ndarray | None, int]:
        """The setting to write for ``request`` given the ``previous`` setting (inside the limits), and how many
        magnets were clipped (to a bound or the ramp); ``None`` if the request is not finite (write nothing)."""
        request = np.asarray(request, dtype=np.float64)
        if not np.isfinite(request).all():
            return None, 0
        bounded = np.clip(request, self.low, self.high)
        if self.ramp is not None:
            previous = np.clip(np.asarray(previous, dtype=np.float64), self.low, self.high)
            bounded = np.clip(bounded, previous - self.ramp, previous + self.ramp)
        clipped = int(np.count_nonzero(bounded != request))
        return bounded, clipped

    def check(self, setting: np.ndarray, previous: np.ndarray, rows=None) -> None:
        """Raise :class:`UnsafeWrite` unless ``setting`` (at magnet indices ``rows``, default all) is finite,
        inside the limits and, with a ramp, within ``ramp`` of ``previous``."""
        rows = np.arange(len(self.low)) if rows is None else np.asarray(rows)
        value, prev = np.asarray(setting, dtype=np.float64)[rows], np.asarray(previous, dtype=np.float64)[rows]
        bad = ~np.isfinite(value) | (value < self.low[rows]) | (value > self.high[rows])
        if self.ramp is not None:
            bad |= np.abs(value - prev) > self.ramp[rows] * (1 + 1e-9)
        if bad.any():
            i = int(rows[np.flatnonzero(bad)[0]])
            ramp = "" if self.ramp is None else f", ramp ±{self.ramp[i]:g} from {float(previous[i]):g}"
            raise UnsafeWrite(
                f"refused to write {self.names[i]!r} = {float(setting[i])!r}: outside its limits "
                f"[{self.low[i]:g}, {self.high[i]:g}]{ramp}"
            )
