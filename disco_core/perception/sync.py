"""Approximate time synchronisation of several streams (like message_filters' approximate policy).

Each stream (e.g. ``front/color``, ``front/depth``, ``left/color``, ...) pushes (stamp, item). A set
is complete when every stream has an item and the spread of the chosen stamps is within ``slop``.
``latest()`` returns the newest complete set. Pure logic: no ROS, no clocks of its own.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass


@dataclass
class SyncedSet:
    stamp: float            # the newest stamp of the set (seconds)
    spread: float           # max - min stamp of the set
    items: dict             # stream -> item
    stamps: dict            # stream -> stamp


class ApproximateSync:
    def __init__(self, streams, slop: float = 0.05, queue_size: int = 10):
        if slop < 0:
            raise ValueError("slop must be >= 0")
        self.streams = list(streams)
        if not self.streams:
            raise ValueError("ApproximateSync needs at least one stream")
        self.slop = float(slop)
        self.queues = {s: deque(maxlen=int(queue_size)) for s in self.streams}

    def push(self, stream: str, stamp: float, item) -> None:
        if stream not in self.queues:
            raise KeyError(f"unknown stream {stream!r}; known: {self.streams}")
        q = self.queues[stream]
        q.append((float(stamp), item))
        if len(q) > 1 and q[-2][0] > q[-1][0]:  # keep sorted if a late message arrives
            items = sorted(q, key=lambda e: e[0])
            q.clear()
            q.extend(items)

    def missing(self) -> list[str]:
        return [s for s, q in self.queues.items() if not q]

    def latest(self) -> SyncedSet | None:
        """Newest set within slop: pivot on each candidate stamp of the slowest stream, newest first."""
        if self.missing():
            return None
        # the stream whose newest message is oldest bounds how recent a set can be
        slowest = min(self.streams, key=lambda s: self.queues[s][-1][0])
        for pivot, _ in reversed(self.queues[slowest]):
            chosen, stamps = {}, {}
            for s in self.streams:
                st, it = min(self.queues[s], key=lambda e: abs(e[0] - pivot))
                chosen[s], stamps[s] = it, st
            spread = max(stamps.values()) - min(stamps.values())
            if spread <= self.slop:
                return SyncedSet(max(stamps.values()), spread, chosen, stamps)
        return None
