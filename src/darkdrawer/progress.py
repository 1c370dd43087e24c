"""Progress reporting for long runs: a tqdm bar on a terminal, plain log lines elsewhere."""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

LOG_INTERVAL = 15.0  # s between log lines when not on a terminal


class LineProgress:
    """A tqdm-like counter that prints one readable line every LOG_INTERVAL seconds."""

    def __init__(self, total: int, desc: str, unit: str, initial: int = 0, file=None):
        self.total, self.desc, self.unit, self.n = total, desc, unit, initial
        self._file = file or sys.stderr
        self._start_n, self._start = initial, time.monotonic()
        self._last = self._start

    def update(self, n: int = 1) -> None:
        """Count ``n`` more items; print a line when the interval has passed or at the end."""
        self.n += n
        now = time.monotonic()
        if now - self._last >= LOG_INTERVAL or self.n >= self.total:
            self._last = now
            self._print(now)

    def _print(self, now: float) -> None:
        rate = (self.n - self._start_n) / max(now - self._start, 1e-9)
        eta = (self.total - self.n) / rate if rate > 0 else float("inf")
        pct = 100.0 * self.n / max(self.total, 1)
        print(f"{self.desc}: {self.n}/{self.total} {self.unit}s ({pct:.1f}%), "
              f"{rate:.1f} {self.unit}/s, ETA {_duration(eta)}", file=self._file, flush=True)

    def close(self) -> None:
        """Finish (nothing to clean up)."""

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _duration(seconds: float) -> str:
    if seconds == float("inf"):
        return "?"
    m, s = divmod(int(seconds), 60)
    return f"{m}m{s:02d}s" if m else f"{s}s"


def progress(total: int, desc: str, unit: str = "it", initial: int = 0, enabled: bool = True):
    """A progress counter (``update(n)``, context manager): tqdm on a TTY, log lines otherwise."""
    if not enabled:
        return tqdm(total=total, disable=True)
    if sys.stderr.isatty():
        return tqdm(total=total, desc=desc, unit=unit, initial=initial, dynamic_ncols=True)
    return LineProgress(total, desc, unit, initial)
