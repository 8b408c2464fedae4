"""Bounds on what the console forwards: a slow client never slows the cell, so messages over the
rate or the size are dropped at once, never queued.
"""
from __future__ import annotations

import threading
import time


class RateGate:
    """pass_(key) is true at most `max_hz` times a second per key (0 or less: never limited)."""

    def __init__(self, max_hz: float, clock=time.monotonic):
        self.period = 1.0 / max_hz if max_hz > 0 else 0.0
        self.clock = clock
        self._last: dict = {}
        self._lock = threading.Lock()

    def pass_(self, key="") -> bool:
        if self.period <= 0:
            return True
        now = self.clock()
        with self._lock:
            last = self._last.get(key)
            if last is not None and now - last < self.period:
                return False
            self._last[key] = now
            return True


class DropCounter:
    """Counts what was dropped and why, for a rate-limited log line."""

    def __init__(self):
        self.counts: dict = {}
        self._lock = threading.Lock()

    def add(self, topic: str, why: str) -> None:
        with self._lock:
            self.counts[(topic, why)] = self.counts.get((topic, why), 0) + 1

    def take(self) -> dict:
        with self._lock:
            out, self.counts = self.counts, {}
        return out


def bounded_text(text, max_chars: int) -> str:
    """`text` as a str of at most max_chars characters (the rest cut), for user input."""
    s = text if isinstance(text, str) else str(text)
    return s[:max_chars]
