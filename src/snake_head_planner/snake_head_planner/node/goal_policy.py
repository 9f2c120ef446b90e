"""When a goal becomes motion: the planner node's commit policy for goal streams.

Each plan takes 0.1-0.3 s, so under a 100 Hz goal stream a newer goal has always arrived by the
time a plan is done: a node that threw such plans away would mark every one "superseded while
planning" and the robot would not move until the stream stopped.

The policy (:class:`CommitPolicy`):

* **A finished plan is committed** (published) even if newer goals arrived while it was being
  planned: it was the newest goal when planning started, and the newest one is planned next,
  spliced onto it. So the robot always moves toward a goal at most one planning time old.
* **Goals waiting for the planner are superseded** by newer ones (only the newest waits).
* **A committed goal is held at least ``min_goal_hold`` s** before the next plan is started:
  a splice every planning time would bend the motion every 0.1-0.3 s toward a slightly
  different goal, so the robot would creep; holding lets each motion make way, and bounds
  the published trajectories to one per ``min_goal_hold`` whatever the goal rate.

Times are steady-clock seconds (a dead sim stops the ROS clock; the hold must still end).
"""

from __future__ import annotations

import math


class CommitPolicy:
    """Commit bookkeeping of the planner node (module docstring).

    Args:
        min_goal_hold: s, the shortest time a committed goal runs before the next plan starts.
    """

    def __init__(self, min_goal_hold: float) -> None:
        self.set_min_goal_hold(min_goal_hold)
        self._committed_at: float | None = None
        self.superseded = 0  # goals superseded so far (for rate-limited logging)

    def set_min_goal_hold(self, min_goal_hold: float) -> None:
        if not (math.isfinite(min_goal_hold) and min_goal_hold >= 0.0):
            raise ValueError(f"min_goal_hold must be >= 0 s, got {min_goal_hold!r}")
        self.min_goal_hold = float(min_goal_hold)

    def committed(self, now: float) -> None:
        """A plan was published (became motion) at ``now``."""
        self._committed_at = float(now)

    def released(self) -> None:
        """The committed motion was dropped (new time base): the next goal need not wait."""
        self._committed_at = None

    def wait(self, now: float) -> float:
        """s to wait before the next plan may start (0: now)."""
        if self._committed_at is None:
            return 0.0
        return max(self._committed_at + self.min_goal_hold - now, 0.0)
