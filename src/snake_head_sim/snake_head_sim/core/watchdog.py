"""The physics watchdog of the simulation: a state no robot can be in is caught and undone.

One trajectory point at 0.99 x the joint limits 0.01 s away asks for 100 rad/s: executed, it
flings the robot 300 m and puts the ZMP 242 m away. The trajectory gate refuses such
commands; this watchdog catches whatever still blows up
(contacts, a solver explosion, NaN): :meth:`Watchdog.check` judges the state before each
physics step, :class:`~snake_head_sim.core.simulation.Simulation` resets the robot to :attr:`Watchdog.sane`
and reports a :class:`WatchdogEvent` (the node logs one ERROR line and publishes it).

Thresholds: a joint faster than ``WATCHDOG_SPEED_FACTOR`` x robot.yaml's velocity limit, or
link_1 faster than the whole chain swinging at that speed (the factor x the velocity limit x
the robot's length, m/s), or anything not finite. The gate refuses commands beyond 1x and
tracking overshoots stay well under 2x. No ROS here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray

WATCHDOG_SPEED_FACTOR = 3.0
SANE_EVERY = 100  # steps between snapshots of the last sane state (0.1 s at 1 kHz)
_EVENTS_KEPT = 100  # undrained events kept (the node drains them every tick)


@dataclass(frozen=True)
class WatchdogEvent:
    """One trip: ``stamp_ns`` sim time, ``reason`` in words, ``reset_to`` (16,) rad."""

    stamp_ns: int
    reason: str
    reset_to: FloatArray


class Watchdog:
    """Judges joint and base states and keeps the last sane one.

    Args:
        robot: the model (velocity limit, length).
        q0: (16,) rad and base (4, 4) link_1 pose: the first sane state.
    """

    def __init__(self, robot: Robot, q0: FloatArray, base: FloatArray) -> None:
        self.robot = robot
        self.joint_speed_limit = WATCHDOG_SPEED_FACTOR * robot.velocity_limit  # rad/s
        self.base_speed_limit = self.joint_speed_limit * float(robot.link_lengths.sum())  # m/s
        self.sane = (np.array(q0, dtype=float), np.array(base, dtype=float))
        self.trips = 0
        self._events: list[WatchdogEvent] = []

    def joint_fault(self, positions: FloatArray, velocities: FloatArray) -> str:
        """"" or why joint positions (16,) rad / velocities (16,) rad/s cannot be physical."""
        if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(velocities))):
            return "joint state not finite"
        j = int(np.argmax(np.abs(velocities)))
        if abs(velocities[j]) > self.joint_speed_limit:
            return (f"{self.robot.joint_names[j]} at {velocities[j]:.3g} rad/s, beyond "
                    f"{WATCHDOG_SPEED_FACTOR:g} x the {self.robot.velocity_limit:g} rad/s limit")
        return ""

    def base_fault(self, base: FloatArray, velocity: FloatArray) -> str:
        """"" or why link_1's pose (4, 4) and velocity (3,) m/s cannot be physical."""
        if not (np.all(np.isfinite(base)) and np.all(np.isfinite(velocity))):
            return "base pose not finite"
        speed = float(np.linalg.norm(velocity))
        if speed > self.base_speed_limit:
            return f"link_1 moving at {speed:.3g} m/s, faster than the robot can move it ({self.base_speed_limit:.3g} m/s)"
        return ""

    def passed(self, positions: FloatArray, base: FloatArray) -> None:
        """Remember a state that passed both checks as the last sane one."""
        self.sane = (np.array(positions, dtype=float), np.array(base, dtype=float))

    def tripped(self, stamp_ns: int, reason: str) -> WatchdogEvent:
        """Record a trip (the caller resets to :attr:`sane`)."""
        self.trips += 1
        event = WatchdogEvent(stamp_ns, reason, self.sane[0].copy())
        self._events = (self._events + [event])[-_EVENTS_KEPT:]
        return event

    def drain(self) -> list[WatchdogEvent]:
        """The trips since the last call, oldest first."""
        events, self._events = self._events, []
        return events
