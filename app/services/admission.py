"""Admission of CPU work: at most ``PHEV_MAX_PENDING`` plans and simulations at once.

A request takes a slot *before its first await* (:meth:`Admission.try_acquire` is plain
synchronous code on the event loop, so no other request can run between the check and the
increment) and gives it back when its work is done, fails before it is queued, or is
cancelled. Checking a counter that is only increased after the preflight and the store write
(both awaited) let 100 concurrent requests past a limit of 32.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import Future


class Slot:
    """One admitted request; release it exactly once (extra calls do nothing)."""

    def __init__(self, release: Callable[[], None]) -> None:
        self._release: Callable[[], None] | None = release
        self._lock = threading.Lock()

    def release(self) -> None:
        with self._lock:
            fn, self._release = self._release, None
        if fn is not None:
            fn()

    def release_when_done(self, fut: Future) -> None:
        """Hand the slot to the queued work: released when ``fut`` finishes."""
        fut.add_done_callback(lambda _f: self.release())


class Admission:
    """A counter of admitted requests and the peak it reached."""

    def __init__(self) -> None:
        self.count = 0
        self.peak = 0
        self._lock = threading.Lock()  # futures finish in executor threads

    def try_acquire(self, limit: int) -> Slot | None:
        """A slot, or None when ``limit`` requests are already admitted (answer 503)."""
        with self._lock:
            if self.count >= limit:
                return None
            self.count += 1
            self.peak = max(self.peak, self.count)
        return Slot(self._release)

    def _release(self) -> None:
        with self._lock:
            self.count -= 1
