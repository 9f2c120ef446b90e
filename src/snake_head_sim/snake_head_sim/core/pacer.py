"""Real-time pacing of the fixed-step simulation: how many steps are due at a wall-clock instant."""

from __future__ import annotations

_SCHEDULE_SLACK = 1e-6  # steps: a step due "exactly now" is not lost to float round-off of wall times


class StepPacer:
    """How many physics steps are due at a wall-clock instant, for a real-time factor.

    The schedule is absolute (steps due = elapsed wall time x factor / step), so sim time
    does not drift from wall time however the ticks fall; a tick simulates at most
    ``max_steps``. When the simulation falls behind by more than ``max_lag`` s of sim time it
    gives up the backlog (re-anchors the schedule) rather than racing to catch up, and counts
    it in :attr:`lag_events`.

    Args:
        step_s: physics step, s.
        real_time_factor: sim s per wall s; 0 = as fast as possible (``max_steps`` per tick).
        max_steps: steps per tick at most.
        now: wall-clock time of the start, s (monotonic).
        max_lag: s of sim time behind schedule before the backlog is dropped.
    """

    def __init__(self, step_s: float, real_time_factor: float, max_steps: int, now: float, max_lag: float = 0.5) -> None:
        if not step_s > 0.0 or real_time_factor < 0.0 or max_steps < 1:
            raise ValueError(
                f"need step > 0 s, real-time factor >= 0 and max steps >= 1, got {step_s!r}, "
                f"{real_time_factor!r}, {max_steps!r}"
            )
        self.step_s = float(step_s)
        self.max_steps = int(max_steps)
        self.max_lag = float(max_lag)
        self.lag_events = 0
        self.real_time_factor = float(real_time_factor)
        self._anchor_wall = float(now)
        self._anchor_steps = 0
        self._steps = 0

    def set_real_time_factor(self, real_time_factor: float, now: float) -> None:
        """Change the factor from ``now`` on (the schedule restarts at the current step)."""
        if real_time_factor < 0.0:
            raise ValueError(f"real-time factor must be >= 0, got {real_time_factor!r}")
        self.real_time_factor = float(real_time_factor)
        self._anchor_wall, self._anchor_steps = float(now), self._steps

    def due(self, now: float) -> int:
        """Steps to simulate at wall time ``now`` s (then report them with :meth:`done`)."""
        if self.real_time_factor == 0.0:
            return self.max_steps
        elapsed_steps = (now - self._anchor_wall) * self.real_time_factor / self.step_s
        target = self._anchor_steps + int(elapsed_steps + _SCHEDULE_SLACK)
        behind = target - self._steps
        if behind * self.step_s > self.max_lag:
            self.lag_events += 1
            self._anchor_wall, self._anchor_steps = float(now), self._steps
            return self.max_steps
        return max(0, min(behind, self.max_steps))

    def done(self, n: int) -> None:
        """Record that ``n`` steps were simulated."""
        self._steps += int(n)

    def next_due_in(self, now: float) -> float:
        """Wall seconds until the next step is due (0 when one is due already)."""
        if self.real_time_factor == 0.0:
            return 0.0
        next_wall = self._anchor_wall + (self._steps + 1 - self._anchor_steps) * self.step_s / self.real_time_factor
        return max(0.0, next_wall - now)
