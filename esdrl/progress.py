"""Progress bars that suit where the output goes: a live bar on a terminal, plain periodic lines otherwise.

On a terminal, tqdm redraws its bar in place. Redirected to a file or a pipe (a batch job, a sweep's log), that
in-place redraw would write every update — ~100 KB of carriage-return updates for a few minutes' run — so there a
bar prints one ordinary line at most every :data:`LOG_INTERVAL_S` seconds (and at its end). Log records go
through :func:`bars_and_logs`, which routes them around a live bar instead of gluing them onto its line.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

from tqdm.auto import tqdm as _tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

LOG_INTERVAL_S = 30.0
"""Seconds between a bar's lines when the output is not a terminal."""


class _Lines:
    """A text stream that turns tqdm's carriage-return redraws into whole lines (for files and pipes)."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text: str) -> int:
        for line in text.replace("\r", "\n").split("\n"):
            if line.strip():
                self.stream.write(line.rstrip() + "\n")
        return len(text)

    def flush(self) -> None:
        self.stream.flush()


def on_terminal(stream=None) -> bool:
    stream = stream or sys.stderr
    return bool(getattr(stream, "isatty", lambda: False)())


def tqdm(*args, **kwargs):
    """``tqdm.auto.tqdm`` with the defaults of :mod:`esdrl.progress` (keyword arguments given win)."""
    if not on_terminal():
        kwargs.setdefault("file", _Lines(sys.stderr))
        kwargs.setdefault("mininterval", LOG_INTERVAL_S)
        kwargs.setdefault("ascii", True)
    return _tqdm(*args, **kwargs)


def trange(n: int, **kwargs):
    """``range(n)`` behind :func:`tqdm`."""
    return tqdm(range(n), **kwargs)


@contextmanager
def bars_and_logs() -> Iterator[None]:
    """While inside, log records are written around the live bars (``tqdm.contrib.logging``), never onto them."""
    with logging_redirect_tqdm():
        yield
