"""Progress of a batch run on stderr."""

from __future__ import annotations

import math
import sys
import time


class Progress:
    """A one-line progress bar on stderr (points done / total, failures, elapsed, ETA)."""

    def __init__(self, total: int, label: str = "sweep", stream=None, enabled: bool = True):
        self.total = total
        self.done = 0
        self.failed = 0
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self._tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = -1.0

    def update(self, n: int, failed: int = 0) -> None:
        self.done += n
        self.failed += failed
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        if not self._tty and self.done < self.total and el - self._last < 5.0:
            return  # in a log, one line every 5 s
        self._last = el
        frac = self.done / self.total if self.total else 1.0
        eta = el / frac - el if frac > 0 else math.nan
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        msg = (f"{self.label} [{bar}] {self.done}/{self.total} points"
               f"{f', {self.failed} failed' if self.failed else ''}, {el:.0f} s"
               f"{f', ~{eta:.0f} s left' if self.done < self.total else ''}")
        end = "\r" if self._tty and self.done < self.total else "\n"
        print(msg, end=end, file=self.stream, flush=True)
