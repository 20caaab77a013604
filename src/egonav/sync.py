"""Approximate-time matching of sensor streams: each message of a reference stream (the colour camera) with
the message nearest in time of every other stream (depth, odometry), within a slop.

Messages of each stream arrive in time order. A reference message at time t is matched once every other
stream has a message at or after t (no later message can be nearer), or once any stream has moved on more
than ``patience_s`` past t (that stream stopped or lags; what it has is used). A reference without a partner
within the slop on some stream is dropped and counted against that stream (``dropped``). Used live by the ROS 2 node and
on recordings by the bag reader (which calls :meth:`NearestSync.flush` at the end).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Match", "NearestSync"]


@dataclass(frozen=True, eq=False)
class Match:
    """A reference message (stamp s, message) and its partner on every other stream."""

    stamp_s: float
    message: object
    partners: dict[str, object]


@dataclass
class NearestSync:
    """Matches a reference stream against ``streams`` (names) within ``slop_s`` seconds."""

    streams: Sequence[str]
    slop_s: float
    patience_s: float = 1.0
    max_pending: int = 100  # reference messages waiting at most; older ones are dropped (counted in overflow)
    dropped: dict[str, int] = field(default_factory=dict)
    overflow: int = 0
    _pending: deque = field(default_factory=deque, repr=False)
    _queues: dict[str, deque] = field(default_factory=dict, repr=False)
    _newest: float = -math.inf

    def __post_init__(self) -> None:
        if not self.slop_s >= 0:
            raise ValueError(f"slop must be ≥ 0 s, got {self.slop_s}")
        self.dropped = {name: 0 for name in self.streams}
        self._queues = {name: deque() for name in self.streams}

    def add_reference(self, stamp_s: float, message: object) -> list[Match]:
        """A reference message; returns the matches it completes (in time order)."""
        self._pending.append((stamp_s, message))
        while len(self._pending) > self.max_pending:
            self._pending.popleft()
            self.overflow += 1
        return self._add_time(stamp_s)

    def add(self, stream: str, stamp_s: float, message: object) -> list[Match]:
        """A message of another stream; returns the matches it completes."""
        if stream not in self._queues:
            raise KeyError(f"unknown stream {stream!r}; streams: {list(self.streams)}")
        self._queues[stream].append((stamp_s, message))
        return self._add_time(stamp_s)

    def flush(self) -> list[Match]:
        """Match every waiting reference with what the streams hold (the end of a recording)."""
        return self._resolve(final=True)

    def _add_time(self, stamp_s: float) -> list[Match]:
        self._newest = max(self._newest, stamp_s)
        return self._resolve(final=False)

    def _settled(self, stamp_s: float) -> bool:
        if self._newest > stamp_s + self.slop_s + self.patience_s:
            return True
        return all(queue and queue[-1][0] >= stamp_s for queue in self._queues.values())

    def _resolve(self, *, final: bool) -> list[Match]:
        matches = []
        while self._pending and (final or self._settled(self._pending[0][0])):
            stamp, message = self._pending.popleft()
            partners = {}
            for name, queue in self._queues.items():
                partner = _nearest(queue, stamp, self.slop_s)
                while queue and queue[0][0] < stamp - self.slop_s:  # too old for any later reference
                    queue.popleft()
                if partner is None:
                    self.dropped[name] += 1
                    break
                partners[name] = partner
            else:
                matches.append(Match(stamp, message, partners))
        return matches


def _nearest(queue: deque, stamp: float, slop: float):
    """The message of ``queue`` ((stamp, message) in time order) nearest ``stamp`` within ``slop``, else None."""
    if not queue:
        return None
    stamps = np.fromiter((s for s, _ in queue), float, len(queue))
    best = int(np.argmin(np.abs(stamps - stamp)))
    return queue[best][1] if abs(stamps[best] - stamp) <= slop else None
