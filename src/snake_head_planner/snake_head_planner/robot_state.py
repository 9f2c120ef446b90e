"""The robot's measured state as the planner may use it: fresh, from one time base, or not at all.

Issue 13 found the planner planning from states it should not have: from an assumed rest pose
when no joint state had arrived (or the sim was dead), and on a trajectory timed on the old
clock of a sim that had restarted, which flung the robot. :class:`RobotStateMonitor` keeps
the newest joint state with its stamp, its arrival time and the publisher's sequence number,
and answers the two questions of the planner node:

* :meth:`RobotStateMonitor.update`: does this state start a new time base (its stamp earlier
  than the last one's, or the publication sequence number restarting: a restarted sim)?
  Then the active trajectory, timed on the old clock, must be dropped.
* :meth:`RobotStateMonitor.fresh`: the state to plan from, or why there is none ("no joint
  state from the robot for 3.2 s"), judged by its arrival time on a steady clock: with
  ``use_sim_time`` the node's clock stops with a dead sim, so a sim-time age would never grow.

:func:`splice_or_measured` guards the splice itself: a new trajectory starts on the running (or
held) one only while that one agrees with the measured state.

No ROS here: stamps are integer ns (the message header), arrival times steady-clock seconds.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from .replan import ActiveTrajectory
from .robot import Robot
from .timing import MotionState
from .tolerances import MEASURED_JOINT_TOL

# rad. A running trajectory whose state now differs from the measured one by more than this is
# not where the robot is (a sim reset it, another node moved it): a new plan starts from the
# measured state instead of splicing. The sim tracks within ~0.01 rad (README, Simulation).
SPLICE_TOLERANCE = 0.1


@dataclass(frozen=True)
class StateSample:
    """One measured joint state: ``state`` (rad, rad/s), ``stamp_ns`` (header stamp, ns on
    the sender's clock), ``received`` (s, steady clock of the receiver), ``sequence`` (the
    publication sequence number, None if unknown)."""

    state: MotionState
    stamp_ns: int
    received: float
    sequence: int | None = None

    def age(self, now: float) -> float:
        """s since it arrived (steady clock)."""
        return max(now - self.received, 0.0)


class RobotStateMonitor:
    """Newest joint state, its freshness and time-base changes (module docstring).

    Args:
        max_state_age: s (steady clock), the oldest state a plan may start from (> 0).
        started: s, steady-clock time the monitor started (for "no joint state for X s").
    Thread-safe: the node's callbacks update it while its worker reads it.
    """

    def __init__(self, max_state_age: float, started: float) -> None:
        self.set_max_state_age(max_state_age)
        self._started = float(started)
        self._last: StateSample | None = None
        self._clock: float | None = None
        self._lock = threading.Lock()

    def set_max_state_age(self, max_state_age: float) -> None:
        if not (np.isfinite(max_state_age) and max_state_age > 0.0):
            raise ValueError(f"max_state_age must be a positive number of seconds, got {max_state_age!r}")
        self.max_state_age = float(max_state_age)

    @property
    def last(self) -> StateSample | None:
        return self._last

    def update(self, sample: StateSample) -> str:
        """Keep ``sample`` as the newest state; "" or why it starts a new time base."""
        with self._lock:
            last, self._last = self._last, sample
        if last is None:
            return ""
        if sample.stamp_ns < last.stamp_ns:
            return (f"joint state stamps went back {(last.stamp_ns - sample.stamp_ns) * 1e-9:.3f} s "
                    f"(a restarted sim or a clock jump)")
        if sample.sequence is not None and last.sequence is not None and sample.sequence < last.sequence:
            return f"the joint state publisher restarted (sequence {sample.sequence} after {last.sequence})"
        return ""

    def note_clock(self, now: float) -> str:
        """Record the node clock ``now`` (s); "" or why it is a new time base (it went back)."""
        with self._lock:
            last, self._clock = self._clock, now
        if last is not None and now < last:
            return f"the clock went back {last - now:.3f} s"
        return ""

    def fresh(self, now: float) -> tuple[StateSample | None, str]:
        """(the newest state, "") when it arrived at most ``max_state_age`` s before ``now``
        (steady clock); (None, why) otherwise."""
        last = self._last
        if last is None:
            return None, f"no joint state from the robot for {max(now - self._started, 0.0):.1f} s (none yet)"
        age = last.age(now)
        if age > self.max_state_age:
            return None, (f"no joint state from the robot for {age:.1f} s "
                          f"(max_state_age {self.max_state_age:g} s)")
        return last, ""


def clip_measured(robot: Robot, state: MotionState, tol: float = MEASURED_JOINT_TOL) -> MotionState:
    """``state`` with angles at most ``tol`` rad beyond a joint limit put on it (tracking
    overshoot of a joint held on its limit); angles farther out are left for the planner to
    refuse."""
    q = np.asarray(state.q, dtype=float)
    clipped = np.clip(q, robot.lower_limits, robot.upper_limits)
    near = np.abs(clipped - q) <= tol
    if np.array_equal(clipped, q) or not near.all():
        return state
    return MotionState(clipped, state.qd, state.qdd)


def splice_or_measured(active: ActiveTrajectory | None, measured: MotionState, now: float,
                       tolerance: float = SPLICE_TOLERANCE) -> ActiveTrajectory | None:
    """The active trajectory if a new one may start on it at clock time ``now`` (s): its state
    now (its last point once it has ended: the receiver's hold) is within ``tolerance`` rad of
    ``measured`` in every joint; None (plan from the measured state) otherwise."""
    if active is None:
        return None
    gap = float(np.abs(active.state_at_time(max(now, active.origin)).q - measured.q).max())
    return active if gap <= tolerance else None
