"""Progress bars for long runs: tqdm on a terminal, one plain line every 10 s in a log."""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import Any

from tqdm import tqdm

LOG_INTERVAL = 10.0  # s between lines when stderr is not a terminal


class _LineStream:
    """File-like object turning tqdm's carriage-return refreshes into whole lines (for logs)."""

    def __init__(self, stream: Any) -> None:
        self.stream = stream

    def write(self, text: str) -> int:
        for piece in text.replace("\r", "\n").split("\n"):
            if piece.strip():
                self.stream.write(piece.rstrip() + "\n")
        return len(text)

    def flush(self) -> None:
        self.stream.flush()


def progress_bar(iterable: Iterable | None = None, *, desc: str, total: int | None = None,
                 enabled: bool = True, unit: str = "it", initial: int = 0,
                 min_interval: float | None = None) -> tqdm:
    """A tqdm bar on stderr; on a non-terminal, one plain line every 10 s instead of redraws
    (every ``min_interval`` s when given: 0 for a line per step)."""
    stream = sys.stderr
    tty = bool(getattr(stream, "isatty", lambda: False)())
    if min_interval is None:
        min_interval = 0.2 if tty else LOG_INTERVAL
    return tqdm(iterable, desc=desc, total=total, disable=not enabled, unit=unit,
                initial=initial, file=stream if tty else _LineStream(stream),
                mininterval=min_interval, ncols=None if tty else 100, dynamic_ncols=tty)


def progress(total: int, desc: str, unit: str = "it", initial: int = 0,
             enabled: bool = True, min_interval: float | None = None) -> tqdm:
    """A counter to ``update(n)`` (a context manager): the same bar without an iterable."""
    return progress_bar(desc=desc, total=total, enabled=enabled, unit=unit, initial=initial,
                        min_interval=min_interval)
