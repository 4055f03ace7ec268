"""Progress of a batch run on stderr: a rich bar on a terminal, a plain line every 5 s in a log."""

from __future__ import annotations

import math
import sys
import time
from typing import Any, TextIO


class Progress:
    """Points done / total, failures, elapsed time and ETA on ``stream`` (default stderr).

    On a terminal this is a live :mod:`rich` progress bar; written to a file or a pipe (a CI
    log, ``docker logs``) it prints one plain line at most every 5 s and a last line at the
    end, so a log shows the run advancing without a carriage-return mess. Use as a context
    manager (or call :meth:`close`) so the terminal bar is finished.
    """

    LOG_EVERY_S = 5.0

    def __init__(
        self,
        total: int,
        label: str = "sweep",
        stream: TextIO | None = None,
        enabled: bool = True,
        unit: str = "points",
    ) -> None:
        self.total = total
        self.unit = unit
        self.done = 0
        self.failed = 0
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self._tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = -math.inf
        self._bar: Any = None
        if enabled and self._tty:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            from rich.progress import Progress as RichProgress

            self._bar = RichProgress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn(f"{unit}{{task.fields[failed]}}"),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=Console(file=self.stream),
                transient=False,
            )
            self._task = self._bar.add_task(label, total=total, failed="")
            self._bar.start()

    def update(self, n: int, failed: int = 0) -> None:
        """``n`` more points finished, ``failed`` of them with an error."""
        self.done += n
        self.failed += failed
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(
                self._task, advance=n, failed=f", {self.failed} failed" if self.failed else ""
            )
            return
        el = time.perf_counter() - self.t0
        if self.done < self.total and el - self._last < self.LOG_EVERY_S:
            return
        self._last = el
        frac = self.done / self.total if self.total else 1.0
        eta = el / frac - el if frac > 0 else math.nan
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        print(
            f"{self.label} [{bar}] {self.done}/{self.total} {self.unit}"
            f"{f', {self.failed} failed' if self.failed else ''}, {el:.0f} s"
            f"{f', ~{eta:.0f} s left' if self.done < self.total else ''}",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        """Finish the terminal bar (idempotent)."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
