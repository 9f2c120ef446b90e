"""The planner node's two clocks and the one conversion between them.

The node clock (``Node.get_clock()``; the sim's ``/clock`` under ``use_sim_time``) times
trajectories: their stamps, splice points, a motion's end. The steady clock
(``time.monotonic()``) times the node's own waits and the age of a joint state: with
``use_sim_time`` the node clock stops with a dead sim, and a wait on it would never end. Where a
node-clock interval must become a steady wait (how long until a splice point passes) or a steady
duration a node-clock interval (how much sim time a plan's wall-clock planning takes),
:class:`ClockRate` converts, at the rate the node clock was seen to run: a sim at real-time
factor 0.25 makes 0.3 s of sim time last 1.2 s of steady time.

No ROS here: both clocks come in as float seconds.
"""

from __future__ import annotations

import threading
from collections import deque

_MIN_SPAN_S = 0.2  # s of steady time the rate is measured over before it is trusted (1.0 until then)
RATE_RANGE = (1e-3, 1e3)  # node seconds per steady second the estimate is kept within


class ClockRate:
    """Node-clock seconds per steady second, from pairs of readings over the last ``window_s``
    steady seconds (1.0 until ``_MIN_SPAN_S`` of readings; a node clock going back restarts it).

    Thread-safe: the node's callbacks update it while its worker converts.
    """

    def __init__(self, window_s: float = 2.0) -> None:
        if not window_s > _MIN_SPAN_S:
            raise ValueError(f"window_s must exceed {_MIN_SPAN_S} s, got {window_s!r}")
        self.window_s = float(window_s)
        self._readings: deque[tuple[float, float]] = deque()  # (steady s, node s)
        self._lock = threading.Lock()

    def update(self, node_s: float, steady_s: float) -> None:
        """One reading of both clocks at (about) the same instant."""
        with self._lock:
            if self._readings and (node_s < self._readings[-1][1] or steady_s < self._readings[-1][0]):
                self._readings.clear()
            self._readings.append((float(steady_s), float(node_s)))
            while self._readings[-1][0] - self._readings[0][0] > self.window_s:
                self._readings.popleft()

    @property
    def rate(self) -> float:
        """Node seconds per steady second (1.0 while unknown)."""
        with self._lock:
            if len(self._readings) < 2:
                return 1.0
            (s0, n0), (s1, n1) = self._readings[0], self._readings[-1]
        if s1 - s0 < _MIN_SPAN_S:
            return 1.0
        return min(max((n1 - n0) / (s1 - s0), RATE_RANGE[0]), RATE_RANGE[1])

    def node_to_steady(self, node_interval: float) -> float:
        """Steady seconds a node-clock interval (s) lasts at the measured rate."""
        return node_interval / self.rate

    def steady_to_node(self, steady_interval: float) -> float:
        """Node-clock seconds that pass in a steady interval (s) at the measured rate."""
        return steady_interval * self.rate
