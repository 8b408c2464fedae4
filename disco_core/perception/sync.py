"""Approximate time synchronisation of several streams (like message_filters' approximate policy).

Each stream (e.g. ``front/color``, ``front/depth``, ``left/color``, ...) pushes (stamp, item). A set
is complete when every stream has an item and the spread of the chosen stamps is within ``slop``.
``latest()`` returns the newest complete set. Pure logic: no ROS, no clocks of its own; the caller
passes its clock's reading (``now``) where freshness needs one.

Freshness (docs/faults.md): the buffers heal themselves instead of serving stale frames forever.

- A stamp more than ``jump_threshold`` older than the newest stamp of its own stream means that
  stream's clock jumped back (a simulator restart, a bag replay loop): every buffer is emptied and
  the new frame starts the new timeline.
- ``observe_clock(now)`` does the same when the consumer's clock jumps back by more than
  ``jump_threshold`` (the node clock follows /clock with use_sim_time).
- With ``max_future > 0`` and ``now`` given, a frame stamped more than ``max_future`` ahead of
  ``now`` is dropped and counted (``dropped_future``); it never enters a buffer.
- ``reset(since)`` (a scene reset) empties the buffers of frames stamped before ``since`` and
  refuses such frames afterwards (``dropped_before_reset``), until the next clock jump.
- With ``max_reset_lead > 0``, a frame stamped more than ``max_reset_lead`` before the reset's
  ``since`` shows that reset to be on no timeline of the cameras (a spoof stamped ahead, a clock
  the cameras do not share): the floor is dropped and the frame accepted, so no one reset message
  can hold every later frame back (``floors_dropped``).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

ACCEPTED = "accepted"
DROPPED_FUTURE = "future"
DROPPED_BEFORE_RESET = "before_reset"
DROPPED_INVALID = "invalid"


@dataclass
class SyncedSet:
    stamp: float            # the newest stamp of the set (seconds)
    spread: float           # max - min stamp of the set
    items: dict             # stream -> item
    stamps: dict            # stream -> stamp


class ApproximateSync:
    def __init__(self, streams, slop: float = 0.05, queue_size: int = 10, jump_threshold: float = 1.0,
                 max_future: float = 0.0, max_reset_lead: float = 0.0):
        if not slop >= 0:
            raise ValueError("slop must be >= 0")
        if not jump_threshold > 0:
            raise ValueError("jump_threshold must be > 0")
        if not (max_future >= 0 and math.isfinite(max_future)):
            raise ValueError("max_future must be finite and >= 0 (0: no check)")
        self.streams = list(streams)
        if not self.streams:
            raise ValueError("ApproximateSync needs at least one stream")
        self.slop = float(slop)
        self.jump_threshold = float(jump_threshold)
        self.max_future = float(max_future)
        if not (max_reset_lead >= 0 and math.isfinite(max_reset_lead)):
            raise ValueError("max_reset_lead must be finite and >= 0 (0: no check)")
        self.max_reset_lead = float(max_reset_lead)
        self.floors_dropped = 0
        self.queues = {s: deque(maxlen=int(queue_size)) for s in self.streams}
        self.floor = -math.inf            # stamps below this are refused (set by reset(since))
        self._newest: dict[str, float] = {}
        self._last_now: float | None = None
        # counters (cumulative) and the last reset, for log lines and error messages
        self.dropped_future = 0
        self.dropped_before_reset = 0
        self.dropped_invalid = 0
        self.resets = 0
        self.last_reset: str = ""

    # ------------------------------------------------------------------ resets
    def clear(self, reason: str) -> None:
        """Empty every buffer and forget the timeline (a clock jump)."""
        for q in self.queues.values():
            q.clear()
        self._newest.clear()
        self.floor = -math.inf
        self.resets += 1
        self.last_reset = reason

    def reset(self, since: float | None = None, reason: str = "scene reset") -> None:
        """A scene reset: frames stamped before ``since`` (all frames when None) are stale from now on."""
        if since is None or not math.isfinite(since):
            for q in self.queues.values():
                q.clear()
            self._newest.clear()
        else:
            since = float(since)
            self.floor = since
            for q in self.queues.values():
                keep = [e for e in q if e[0] >= since]
                q.clear()
                q.extend(keep)
        self.resets += 1
        self.last_reset = reason

    def observe_clock(self, now: float) -> bool:
        """The consumer's clock reading; True when it jumped back and the buffers were emptied."""
        now = float(now)
        last, self._last_now = self._last_now, now
        if last is not None and now < last - self.jump_threshold:
            self.clear(f"clock jumped back from {last:.3f} s to {now:.3f} s")
            return True
        return False

    # ------------------------------------------------------------------ input
    def push(self, stream: str, stamp: float, item, now: float | None = None) -> str:
        """Add one message; returns ACCEPTED or why it was dropped (DROPPED_*)."""
        if stream not in self.queues:
            raise KeyError(f"unknown stream {stream!r}; known: {self.streams}")
        stamp = float(stamp)
        if not math.isfinite(stamp):
            self.dropped_invalid += 1
            return DROPPED_INVALID
        if now is not None:
            self.observe_clock(now)
            if self.max_future > 0 and stamp > float(now) + self.max_future:
                self.dropped_future += 1
                return DROPPED_FUTURE
        newest = self._newest.get(stream)
        if newest is not None and stamp < newest - self.jump_threshold:
            self.clear(f"{stream} stamps jumped back from {newest:.3f} s to {stamp:.3f} s")
            newest = None
        if self.max_reset_lead > 0 and stamp < self.floor - self.max_reset_lead:
            self.floors_dropped += 1
            self.resets += 1
            self.last_reset = (f"reset stamped {self.floor:.3f} s dropped: {stream} is at {stamp:.3f} s, more than "
                               f"{self.max_reset_lead:g} s behind it")
            self.floor = -math.inf
        if stamp < self.floor:
            self.dropped_before_reset += 1
            return DROPPED_BEFORE_RESET
        q = self.queues[stream]
        q.append((stamp, item))
        if len(q) > 1 and q[-2][0] > q[-1][0]:  # keep sorted if a late message arrives
            items = sorted(q, key=lambda e: e[0])
            q.clear()
            q.extend(items)
        self._newest[stream] = stamp if newest is None else max(stamp, newest)
        return ACCEPTED

    # ------------------------------------------------------------------ output
    def missing(self) -> list[str]:
        return [s for s, q in self.queues.items() if not q]

    def dropped_summary(self) -> str:
        """'' or a short account of what was dropped / reset so far."""
        parts = []
        if self.dropped_future:
            parts.append(f"{self.dropped_future} future-stamped frame(s) dropped (> {self.max_future:g} s ahead)")
        if self.dropped_before_reset:
            parts.append(f"{self.dropped_before_reset} frame(s) older than the last reset dropped")
        if self.dropped_invalid:
            parts.append(f"{self.dropped_invalid} frame(s) with a non-finite stamp dropped")
        if self.resets:
            parts.append(f"{self.resets} buffer reset(s), last: {self.last_reset}")
        return "; ".join(parts)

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
