"""Which sample stamps a node takes: the admission rules of the sample inputs (no rclpy needed).

A sample is used only when its stamp fits the node's clock mode:

- **wall**: stamps increase, and none lies more than ``future_tol_ns`` ahead
  of the node's own clock (a stamp years ahead would otherwise become the
  newest one and make every genuine sample "not increasing"). With
  ``max_offset_ns`` the sender's clock may differ from this node's by up to
  that much (another host): the gate estimates the offset from the stamps
  against the receive times (the 90th percentile of ``stamp - now`` over the
  last :data:`OFFSET_WINDOW` samples: late samples do not lower it, a few wild
  stamps ahead do not raise it, and a clock step is followed within a window), judges "ahead" against the
  sender's estimated clock, and :meth:`StampGate.local_ns` gives a stamp on
  this node's clock (for staleness);
- **sim**: the stamp is on the sample grid's index ``i`` with
  ``k <= i <= k + window`` (``k`` the next sample to step), and no sample of
  that index has been taken yet.

A refused sample never changes the gate's state, so good samples are taken
again as soon as they come.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

#: Wall mode: how far ahead of the node's clock a stamp may be (nodes of a run share one machine's clock).
FUTURE_TOLERANCE_NS = 50_000_000
#: Wall mode, clocks of other hosts: how many samples' ``stamp - now`` the offset is estimated from.
OFFSET_WINDOW = 64


@dataclass
class StampGate:
    """Admission of the stamps of one input (one topic) of a node.

    Parameters
    ----------
    h_ns : int
        Sample period (ns).
    sim : bool
        Lock-step sim mode (stamps are ``index * h_ns``) or wall mode.
    window : int
        Sim: how many samples ahead of the next step an input may be.
    future_tol_ns : int
        Wall: how far ahead of the node's clock (or of the sender's estimated clock) a stamp may be.
    max_offset_ns : int
        Wall: how far the sender's clock may be from this node's (0: the same clock, no estimate).
    """

    h_ns: int
    sim: bool
    window: int = 5000
    future_tol_ns: int = FUTURE_TOLERANCE_NS
    max_offset_ns: int = 0
    last_ns: int | None = None
    taken: set[int] = field(default_factory=set)
    offsets: deque = field(default_factory=lambda: deque(maxlen=OFFSET_WINDOW))
    offset_ns: int = 0      # the sender's clock minus this node's, less the one-way delay (estimated)

    def _estimate(self, apparent_ns: int) -> None:
        # A high quantile, not the median: samples that come late (a stalled link or CPU, then a burst)
        # lower ``stamp - now`` and must not make the next on-time ones look early; the top tenth is
        # left out so that a few stamps ahead do not move it either.
        self.offsets.append(apparent_ns)
        ordered = sorted(self.offsets)
        self.offset_ns = ordered[(9 * (len(ordered) - 1)) // 10]

    def local_ns(self, ts_ns: int) -> int:
        """A sender's stamp on this node's clock (wall mode with ``max_offset_ns``; else the stamp)."""
        return ts_ns - self.offset_ns

    def admit(self, ts_ns: int, now_ns: int = 0, k: int = 0) -> str:
        """``""`` when the sample is taken (and remembered), else the reason it is refused.

        ``now_ns`` is the node's clock (wall mode), ``k`` the index of its next step (sim mode).
        """
        if self.sim:
            i = round(ts_ns / self.h_ns)
            if i < k or i in self.taken:
                return "stamp of a sample already taken"
            if i > k + self.window:
                return f"stamp {i - k} samples ahead of this node (window {self.window})"
            self.taken.add(i)
            if len(self.taken) > 4 * self.window:     # forget indices long stepped past
                self.taken = {j for j in self.taken if j >= k}
        elif self.max_offset_ns:
            apparent = ts_ns - now_ns
            if abs(apparent) > self.max_offset_ns + self.future_tol_ns:
                return (f"stamp {apparent / 1e9:.3g} s from this node's clock, beyond the {self.max_offset_ns / 1e9:g} s "
                        f"a sender's clock may differ (max_clock_offset)")
            self._estimate(apparent)      # also a refused sample: a clock that stepped is followed
            if apparent > self.offset_ns + self.future_tol_ns:
                return f"stamp {(apparent - self.offset_ns) / 1e9:.3g} s ahead of the sender's estimated clock"
            if self.last_ns is not None and ts_ns <= self.last_ns:
                return "stamp not increasing"
        else:
            if ts_ns > now_ns + self.future_tol_ns:
                return f"stamp {(ts_ns - now_ns) / 1e9:.3g} s ahead of this node's clock"
            if self.last_ns is not None and ts_ns <= self.last_ns:
                return "stamp not increasing"
        if self.last_ns is None or ts_ns > self.last_ns:
            self.last_ns = ts_ns
        return ""
