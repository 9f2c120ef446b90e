"""The robot's measured state as the planner may use it: fresh, from one source and one time
base, or not at all.

:class:`RobotStateMonitor` keeps the newest joint state with its stamp, its arrival time and the
publisher's sequence number, and answers the planner node's questions:

* :meth:`RobotStateMonitor.update`: is this state the robot's, and does it start a new time
  base? The monitor follows one stream: states whose stamps and sequence numbers continue it.
  A state that does not (a stamp earlier than the last one's, a sequence number going back) is
  a stray (a replayed bag, a test tool: another publisher) and is ignored, unless
  :data:`CONFIRM_SAMPLES` of them in a row continue each other with none of the followed stream
  between: then the robot itself restarted (a restarted sim: clock and sequence from 0), the
  monitor follows the new stream and the active trajectory, timed on the old clock, must be
  dropped.
* :meth:`RobotStateMonitor.fresh`: the state to plan from, or why there is none ("no joint
  state from the robot for 3.2 s"), judged by its arrival time on a steady clock: with
  ``use_sim_time`` the node's clock stops with a dead sim, so a sim-time age would never grow.

:func:`splice_or_measured` guards the splice itself: a new trajectory starts on the running (or
held) one only while that one agrees with the measured state.

No ROS here: stamps are integer ns (the message header), arrival times steady-clock seconds.
rclpy's message info carries no publisher id, hence the rule by stamps and sequence numbers.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import MEASURED_JOINT_TOL
from snake_head_planner.motion.replan import ActiveTrajectory, stands
from snake_head_planner.motion.timing import MotionState

# rad. A running trajectory whose state now differs from the measured one by more than this is
# not where the robot is (a sim reset it, another node moved it): a new plan starts from the
# measured state instead of splicing. The sim tracks within ~0.01 rad (doc/figures.md, Simulation).
SPLICE_TOLERANCE = 0.1
# States of another stream in a row that make the monitor follow it (50 ms of a 100 Hz sim): one
# stray message never does, a restarted robot does within a few of its messages.
CONFIRM_SAMPLES = 5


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
        self._candidates: list[StateSample] = []  # states of another stream, in a row
        self._moving_at = -np.inf  # steady s of the newest state with a joint faster than STANDING_SPEED
        self.ignored = 0  # states ignored as strays since the start
        self._clock: float | None = None
        self._lock = threading.Lock()

    def set_max_state_age(self, max_state_age: float) -> None:
        if not (np.isfinite(max_state_age) and max_state_age > 0.0):
            raise ValueError(f"max_state_age must be a positive number of seconds, got {max_state_age!r}")
        self.max_state_age = float(max_state_age)

    @property
    def last(self) -> StateSample | None:
        return self._last

    def update(self, sample: StateSample) -> tuple[str, str]:
        """Take ``sample``: ``(reset, ignored)``, each "" or why. ``reset``: it starts a new time
        base (it is now the newest state); ``ignored``: it is a stray and was not taken."""
        with self._lock:
            last = self._last
            if last is None or _continues(last, sample):
                self._last, self._candidates = sample, []
                if not stands(sample.state):
                    self._moving_at = sample.received
                return "", ""
            if self._candidates and _continues(self._candidates[-1], sample):
                self._candidates.append(sample)
            else:
                self._candidates = [sample]
            if len(self._candidates) < CONFIRM_SAMPLES:
                self.ignored += 1
                return "", f"joint state {_break(last, sample)}: not the followed stream, ignored"
            self._last, self._candidates = sample, []
            self._moving_at = -np.inf if stands(sample.state) else sample.received
        return f"joint state {_break(last, sample)} for {CONFIRM_SAMPLES} states in a row (a restarted sim)", ""

    def still_for(self, now: float) -> float:
        """Steady s since a followed joint state last showed a joint faster than
        :data:`~snake_head_planner.motion.replan.STANDING_SPEED` (inf if none ever did)."""
        return max(now - self._moving_at, 0.0)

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


def _continues(last: StateSample, sample: StateSample) -> bool:
    """Whether ``sample`` can follow ``last`` in one stream: its stamp not earlier, its
    sequence number (when both are known) later."""
    if sample.stamp_ns < last.stamp_ns:
        return False
    return sample.sequence is None or last.sequence is None or sample.sequence > last.sequence


def _break(last: StateSample, sample: StateSample) -> str:
    """How ``sample`` breaks with ``last``, in words."""
    if sample.stamp_ns < last.stamp_ns:
        return f"stamps went back {(last.stamp_ns - sample.stamp_ns) * 1e-9:.3f} s"
    return f"sequence {sample.sequence} after {last.sequence}"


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
    gap = float(np.abs(active.state_at_time(now).q - measured.q).max())
    return active if gap <= tolerance else None
