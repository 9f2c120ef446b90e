"""Joint trajectory reference, sampled like ros2_controllers' joint_trajectory_controller (JTC).

A trajectory is a list of points with times from its start. As in the JTC's spline sampling:

* between two points the degree follows the fields both points carry: quintic with positions,
  velocities and accelerations; cubic with positions and velocities; linear with positions only;
* before the first point the reference runs from the state at the moment the trajectory was
  accepted (the current reference) to the first point, with the same degree rule;
* a trajectory that arrives late (its first points already in the past, a later one still ahead)
  starts now: the past points are dropped and the reference follows the trajectory's own
  interpolation from its state at this instant, with the difference from the current reference
  (position, velocity, acceleration) fading out along a quintic over a join time that
  :func:`validate_points` picks as the shortest keeping every joint within its rate limits;
* after the last point it holds the last positions with zero velocity and acceleration.

No ROS here: times are seconds on the simulation clock, angles radians, all arrays numpy.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from snake_head_planner.judge import kernel as judge
from snake_head_planner.model.reasons import ReasonCode, Refusal
from snake_head_planner.model.tolerances import JOINT_LIMIT_TOL
from snake_head_planner.model.types import FloatArray

_TIME_TOL = 1e-9  # s, segments shorter than this are jumps (far below the 1 ms physics step)
# Samples per segment of the rate check: a quintic's speed peaks once and its acceleration at
# most twice per segment, so 32 samples see them within ~0.5 % (the planner's own trajectories
# stay at 1/3 of the velocity limit and 1/15 of the acceleration limit).
_RATE_SAMPLES = 32
_RATE_TOL = 1e-3  # relative overshoot of a rate limit accepted (sampled peaks, float round trip)
# segments of the rate check evaluated at once: (256, 16, 32) float64 arrays of 1 MB, so that a
# long trajectory costs no more memory than a short one
_PEAK_CHUNK = 256
# s, join times tried for a late trajectory, shortest first: the reference leaves the trajectory
# for no longer than it must. 50 ms is a few control periods of the PD loop; 3 s lets a joint
# meet a trajectory 1.5 rad/s apart within the 30 rad/s^2 of robot.yaml with room to spare.
JOIN_TIMES = tuple(0.05 * 1.5**k for k in range(11))
BAD = ReasonCode.BAD_INPUT


@dataclass(frozen=True)
class JointReference:
    """One sample of the reference: (J,) positions rad, velocities rad/s, accelerations rad/s^2."""

    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray


def validate_points(*args, **kwargs) -> float:
    """The one gate of a commanded trajectory, :func:`validated_reference` (the same arguments)
    without the reference it judged: the join time (s) of a late trajectory, 0 for one on time."""
    return validated_reference(*args, **kwargs)[0]


def validated_reference(
    known_names: Sequence[str],
    names: Sequence[str],
    times: FloatArray,
    positions: FloatArray,
    velocities: FloatArray | None,
    accelerations: FloatArray | None,
    limits: tuple[FloatArray, FloatArray] | None = None,
    limit_tol: float = JOINT_LIMIT_TOL,
    origin: float | None = None,
    now: float | None = None,
    rate_limits: tuple[float, float] | None = None,
    start_state: JointReference | None = None,
) -> tuple[float, TrajectoryReference | None]:
    """The one gate of a commanded trajectory (like ros2_controllers' ``validate_trajectory_msg``):
    raise :class:`~snake_head_planner.model.reasons.Refusal` (a ValueError with its
    :class:`~snake_head_planner.model.reasons.ReasonCode`: ``bad_input`` for a malformed message,
    ``joint_limits``, ``timing`` for rates, a past end or no join), naming the fault, for a
    trajectory the controller must reject; return the
    join time (s) of a late trajectory, 0 for one on time (:class:`TrajectoryReference`), and the
    reference it judged the rates on (the controller's to follow: built once; None when no rates
    were judged).

    Args:
        known_names: the robot's joint names.
        names: (J,) joints of the trajectory, a non-empty subset of ``known_names`` without
            repeats.
        times: (N,) s from the trajectory start, N >= 1, finite, >= 0, strictly increasing.
        positions: (N, J) rad, finite.
        velocities, accelerations: (N, J) or None, finite; accelerations need velocities.
        limits: (lower, upper) joint limits (rad) aligned with ``known_names``; positions
            outside them by more than ``limit_tol`` (the acceptance's ``joint_limit_tol``)
            are refused, never clamped.
        origin, now: s, the clock time the point times count from and the time now: a
            trajectory whose last point lies in the past is refused.
        rate_limits: (velocity rad/s, acceleration rad/s²) of every joint (robot.yaml); with
            ``start_state`` (the reference now, all joints), ``origin`` and ``now``, the whole
            reference the controller would follow — the segment from the current reference to
            the first point ahead included — is sampled densely and refused where a joint
            exceeds either (a point 0.01 s after a far one asks 100 rad/s). A late trajectory
            is joined over the shortest of :data:`JOIN_TIMES` that keeps within both; it is
            refused when none does.
    """
    if len(names) == 0:
        raise Refusal(BAD, "trajectory names no joints")
    unknown = [n for n in names if n not in known_names]
    if unknown:
        raise Refusal(BAD, f"trajectory names unknown joints {unknown!r}")
    if len(set(names)) != len(names):
        raise Refusal(BAD, f"trajectory names a joint twice: {list(names)!r}")
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size == 0:
        raise Refusal(BAD, "trajectory has no points")
    if not np.all(np.isfinite(times)) or times[0] < 0.0:
        raise Refusal(BAD, f"trajectory times must be finite and >= 0, got {times.tolist()!r}")
    if np.any(np.diff(times) <= 0.0):
        bad = int(np.argmin(np.diff(times)))
        raise Refusal(
            BAD, f"trajectory times must increase strictly: point {bad + 1} at {times[bad + 1]!r} s "
            f"after point {bad} at {times[bad]!r} s"
        )
    shape = (times.size, len(names))
    for label, values in (("positions", positions), ("velocities", velocities), ("accelerations", accelerations)):
        if values is None:
            continue
        arr = np.asarray(values, dtype=float)
        if arr.shape != shape:
            raise Refusal(BAD, f"trajectory {label} must have shape {shape}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            point, joint = np.argwhere(~np.isfinite(arr))[0]
            raise Refusal(BAD, f"trajectory {label} not finite at point {point}, joint {names[joint]!r}")
    if accelerations is not None and velocities is None:
        raise Refusal(BAD, "trajectory gives accelerations without velocities")
    if limits is not None:
        index = [list(known_names).index(n) for n in names]
        lower, upper = np.asarray(limits[0])[index], np.asarray(limits[1])[index]
        arr = np.asarray(positions, dtype=float)
        outside = ~judge.limits_ok(np.maximum(arr - upper, 0.0) + np.maximum(lower - arr, 0.0), limit_tol)
        if np.any(outside):
            point, joint = np.argwhere(outside)[0]
            raise Refusal(
                ReasonCode.JOINT_LIMITS,
                f"trajectory position {arr[point, joint]:.6g} rad of {names[joint]!r} at point {point} is outside "
                f"the joint limits [{lower[joint]:.6g}, {upper[joint]:.6g}] rad"
            )
    if origin is None or now is None:
        return 0.0, None
    if origin + times[-1] < now - _TIME_TOL:
        raise Refusal(ReasonCode.TIMING,
                      f"trajectory ends in the past: last point at {origin + times[-1]:.6f} s, now {now:.6f} s")
    late = is_late(times, origin, now)
    if rate_limits is None or start_state is None:
        return (JOIN_TIMES[0] if late else 0.0), None
    index = [list(known_names).index(n) for n in names]
    candidates = [t for t in JOIN_TIMES if t <= origin + times[-1] - now] or [max(origin + times[-1] - now, _TIME_TOL)]
    own = TrajectoryReference(now, origin, start_state, index, times, positions, velocities, accelerations,
                              join_time=candidates[0] if late else JOIN_TIMES[0])
    for join in candidates if late else [0.0]:
        reference = own.rejoined(join)
        try:  # a join is judged where it acts first: the rest is the trajectory's own curve
            if late:  # the window up to now + join passed: the rest is judged after it
                _check_rates(reference, rate_limits, known_names, until=now + join)
                _check_rates(reference, rate_limits, known_names, since=now + join)
            else:
                _check_rates(reference, rate_limits, known_names)
        except Refusal as exc:
            if not late:
                raise
            fault = exc
            continue
        return join, reference
    raise Refusal(ReasonCode.TIMING, f"trajectory started {now - origin - times[0]:.3f} s ago and cannot be "
                     f"joined from the current reference within {candidates[-1]:.2f} s: {fault}")


def _peaks_kernel():
    """:mod:`~snake_head_planner.motion.peaks_kernel` where it can run here, else None (imported on first use)."""
    from snake_head_planner.model import compiled

    return compiled.kernel_module("segment peaks", "snake_head_planner.motion.peaks_kernel", warm_peaks_kernel)


def warm_peaks_kernel() -> None:
    """Compile or load the rate check's kernel now (``compile_kernels``, a simulation's start-up)."""
    from snake_head_planner.motion import peaks_kernel

    peaks_kernel.segment_peaks(np.zeros((1, 1, 6)), np.ones(1), np.zeros(1, dtype=np.int64), 2, np.zeros(1),
                               np.zeros(1))


def peaks_kernel_ready() -> bool:
    """Whether the rate check's segment peaks run compiled here (compiling or loading the kernel now)."""
    return _peaks_kernel() is not None


def is_late(times: FloatArray, origin: float, now: float) -> bool:
    """Whether a trajectory (point ``times`` (N,) s from clock time ``origin``) arrives at ``now``
    (s) with its first point passed and a later one still ahead: it is joined (module docstring)."""
    t = origin + np.asarray(times, dtype=float)
    return bool(t[0] < now - _TIME_TOL and t[-1] > now + _TIME_TOL)


def _check_rates(reference: TrajectoryReference, rate_limits: tuple[float, float], names: Sequence[str],
                 until: float | None = None, since: float | None = None) -> None:
    """Refusal (``timing``) where ``reference`` exceeds (velocity, acceleration) limits, sampled
    ``_RATE_SAMPLES`` times per segment (in clock times (``since``, ``until``] s if given;
    :meth:`TrajectoryReference.peak_rates`)."""
    peaks = reference.peak_rates(_RATE_SAMPLES, until, since)
    for label, (peak, value, t, j), limit, unit in zip(("speed", "acceleration"), peaks, rate_limits,
                                                         ("rad/s", "rad/s^2")):
        if peak > limit * (1.0 + _RATE_TOL):
            raise Refusal(ReasonCode.TIMING, f"trajectory asks {names[j]!r} for a {label} of {value:.4g} "
                          f"{unit} at t = {t:.3f} s, beyond the robot's {limit:g} {unit} (robot.yaml)")


def _coefficients(times: FloatArray, pos: FloatArray, vel: FloatArray, acc: FloatArray,
                  degree: int) -> FloatArray:
    """(S, J, 6) power-basis coefficients in local time (s from each segment's start) of the S
    segments between the K = S + 1 knots ``times`` (K,) s with states ``pos``, ``vel``, ``acc``
    (K, J), JTC style (:func:`_segment`): computed once per segment, not once per sample. A
    segment shorter than ``_TIME_TOL`` (a jump) gets the coefficients of a 1 s one; its samples
    are the next knot's state (:meth:`TrajectoryReference.sample_many`)."""
    d = np.diff(times)
    d = np.where(d > _TIME_TOL, d, 1.0)[:, None]
    p0, v0, a0, p1, v1, a1 = pos[:-1], vel[:-1], acc[:-1], pos[1:], vel[1:], acc[1:]
    c = np.zeros(pos[:-1].shape + (6,))
    c[..., 0] = p0
    if degree == 1:
        c[..., 1] = (p1 - p0) / d
        return c
    c[..., 1] = v0
    if degree == 3:
        c[..., 2] = (3.0 * (p1 - p0) - (2.0 * v0 + v1) * d) / d**2
        c[..., 3] = (2.0 * (p0 - p1) + (v0 + v1) * d) / d**3
        return c
    d2 = d**2
    c[..., 2] = 0.5 * a0
    c[..., 3] = (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * d - (3.0 * a0 - a1) * d2) / (2.0 * d**3)
    c[..., 4] = (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * d + (3.0 * a0 - 2.0 * a1) * d2) / (2.0 * d**4)
    c[..., 5] = (12.0 * (p1 - p0) - (6.0 * v1 + 6.0 * v0) * d - (a0 - a1) * d2) / (2.0 * d**5)
    return c


def _horner(c: FloatArray, t: FloatArray, degree: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Positions, velocities, accelerations (T, J) of coefficients ``c`` (T, J, 6) at local
    times ``t`` (T, 1) s (Horner's scheme: a multiply and an add a power)."""
    c0, c1, c2, c3, c4, c5 = (c[..., i] for i in range(6))
    if degree == 1:
        return c0 + c1 * t, c1.copy(), np.zeros_like(c0)
    if degree == 3:
        return (c0 + t * (c1 + t * (c2 + t * c3)), c1 + t * (2.0 * c2 + t * (3.0 * c3)),
                2.0 * c2 + t * (6.0 * c3))
    return (c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5)))),
            c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * (5.0 * c5)))),
            2.0 * c2 + t * (6.0 * c3 + t * (12.0 * c4 + t * (20.0 * c5))))


def _grid_derivatives(c: FloatArray, d: FloatArray, per_segment: int) -> tuple[FloatArray, FloatArray]:
    """Velocities and accelerations (S, J, P) of segments with coefficients ``c`` (S, J, 6) and
    durations ``d`` (S,) s at the P = ``per_segment`` local times ``d * k / P``, k = 0..P-1.

    On such a grid a derivative is a matrix product: with local time d u,
    q'(d u) = sum_i i c_i d^(i-1) u^(i-1), so the coefficients scaled by powers of d (S, J, 5)
    times the powers of u (5, P) give every sample in one stacked matrix product instead of a
    pass over (S, J, P) arrays per power."""
    u = np.arange(per_segment) / per_segment
    powers = u[None, :] ** np.arange(5)[:, None]  # (5, P): u^0 .. u^4
    dp = d[:, None, None] ** np.arange(5)  # (S, 1, 5): d^0 .. d^4
    i = np.arange(1, 6)
    qd = (c[..., 1:] * (i * dp)) @ powers  # (S, J, P)
    qdd = (c[..., 2:] * ((i[1:] * (i[1:] - 1)) * dp[..., :4])) @ powers[:4]
    return qd, qdd


def _segment(
    t: FloatArray, duration: float, p0, v0, a0, p1, v1, a1, degree: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Polynomial between two states over ``duration`` s at local times ``t`` (scalar), JTC style."""
    if degree == 1:
        v = (p1 - p0) / duration
        return p0 + v * t, v, np.zeros_like(p0)
    if degree == 3:
        # Hermite cubic through (p0, v0) and (p1, v1).
        c2 = (3.0 * (p1 - p0) - (2.0 * v0 + v1) * duration) / duration**2
        c3 = (2.0 * (p0 - p1) + (v0 + v1) * duration) / duration**3
        return (
            p0 + v0 * t + c2 * t**2 + c3 * t**3,
            v0 + 2.0 * c2 * t + 3.0 * c3 * t**2,
            2.0 * c2 + 6.0 * c3 * t,
        )
    # Quintic through (p0, v0, a0) and (p1, v1, a1).
    d, d2 = duration, duration**2
    c3 = (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * d - (3.0 * a0 - a1) * d2) / (2.0 * d**3)
    c4 = (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * d + (3.0 * a0 - 2.0 * a1) * d2) / (2.0 * d**4)
    c5 = (12.0 * (p1 - p0) - (6.0 * v1 + 6.0 * v0) * d - (a0 - a1) * d2) / (2.0 * d**5)
    c2 = 0.5 * a0
    return (
        p0 + v0 * t + c2 * t**2 + c3 * t**3 + c4 * t**4 + c5 * t**5,
        v0 + 2.0 * c2 * t + 3.0 * c3 * t**2 + 4.0 * c4 * t**3 + 5.0 * c5 * t**4,
        2.0 * c2 + 6.0 * c3 * t + 12.0 * c4 * t**2 + 20.0 * c5 * t**3,
    )


class TrajectoryReference:
    """A full-robot joint reference built from an accepted trajectory.

    Args:
        start_time: s, sim time at which the trajectory was accepted (the initial segment
            starts here from ``start_state``).
        origin_time: s, sim time the point times count from (``header.stamp``, or
            ``start_time`` for a zero stamp).
        start_state: the reference (or the measured state) at ``start_time``, all joints.
        joint_index: (J,) robot joint index of each trajectory column.
        times, positions, velocities, accelerations: as for :func:`validate_points`, which
            the caller has run (the reference assumes a trajectory that passed it).
        join_time: s, for a late trajectory (:func:`is_late`): how long the difference between
            ``start_state`` and the trajectory's own state at ``start_time`` takes to fade out
            (the join time :func:`validate_points` returned); ignored for one on time.
        compiled: find the rate check's segment peaks with the compiled kernel
            (:mod:`~snake_head_planner.motion.peaks_kernel`) where numba builds it; False: numpy.
    Joints the trajectory does not name hold their ``start_state`` positions.
    """

    def __init__(
        self,
        start_time: float,
        origin_time: float,
        start_state: JointReference,
        joint_index: Sequence[int],
        times: FloatArray,
        positions: FloatArray,
        velocities: FloatArray | None = None,
        accelerations: FloatArray | None = None,
        join_time: float = JOIN_TIMES[0],
        compiled: bool = True,
    ) -> None:
        n_joints = start_state.positions.shape[0]
        idx = np.asarray(joint_index, dtype=int)
        abs_times = origin_time + np.asarray(times, dtype=float)
        self._degree = 5 if accelerations is not None else 3 if velocities is not None else 1
        n = abs_times.size

        every = idx.size == n_joints and bool(np.all(idx == np.arange(n_joints)))

        def full(values: FloatArray | None, fill: FloatArray) -> FloatArray:
            if values is not None and every:  # all joints in order: the columns as given
                return np.array(values, dtype=float)
            out = np.broadcast_to(fill, (n, n_joints)).copy()
            if values is not None:
                out[:, idx] = np.asarray(values, dtype=float)
            return out

        zero = np.zeros(n_joints)
        pos = full(positions, start_state.positions)
        vel = full(velocities, zero)
        acc = full(accelerations, zero)
        # Points at or before start_time are passed already. On time (the first point ahead):
        # the reference runs from the current state to it. Late (a passed point, then one ahead):
        # it starts on the trajectory's own curve now, which the knot at start_time reproduces
        # exactly (a polynomial of this degree is fixed by the end states it matches), and the
        # difference from the current state fades out over join_time. When no point is ahead,
        # the last one is due now (within _TIME_TOL): a jump to it.
        ahead = np.flatnonzero(abs_times > start_time + _TIME_TOL)
        first = int(ahead[0]) if ahead.size else n - 1
        seg_times = abs_times[first:] if ahead.size else np.array([start_time])
        begin = (start_state.positions, start_state.velocities, start_state.accelerations)
        self._join: tuple[float, float, tuple[FloatArray, FloatArray, FloatArray]] | None = None
        if ahead.size and first > 0 and abs_times[0] < start_time - _TIME_TOL:
            k = first - 1
            own = _segment(start_time - abs_times[k], abs_times[first] - abs_times[k], pos[k], vel[k], acc[k],
                           pos[first], vel[first], acc[first], self._degree)
            own = tuple(np.broadcast_to(np.asarray(v, dtype=float), (n_joints,)).copy() for v in own)
            offset = tuple(b - o for b, o in zip(begin, own))
            duration = min(float(join_time), float(abs_times[-1] - start_time))
            self._join = (float(start_time), max(duration, _TIME_TOL), offset)
            begin = own
        self._times = np.concatenate(([start_time], seg_times))
        self._pos = np.vstack((begin[0], pos[first:]))
        self._vel = np.vstack((begin[1], vel[first:]))
        self._acc = np.vstack((begin[2], acc[first:]))
        self._coef = _coefficients(self._times, self._pos, self._vel, self._acc, self._degree)
        self._peaks: dict[int, tuple[FloatArray, ...]] = {}  # _segment_peaks, shared by rejoined copies
        self._compiled = compiled
        self.start_time = float(start_time)
        self.end_time = float(self._times[-1])

    @property
    def join(self) -> tuple[float, float] | None:
        """(join time s, largest position offset rad at its start) of a late trajectory, else None."""
        if self._join is None:
            return None
        return self._join[1], float(np.abs(self._join[2][0]).max())

    def _joined(self, t: FloatArray, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> None:
        """Add the fading join offset to samples (T, J) at times ``t`` (T,), in place."""
        if self._join is None:
            return
        t0, duration, (dq, dv, da) = self._join
        inside = t < t0 + duration  # before the start: the start state, as the knots hold theirs
        if not inside.any():
            return
        zero = np.zeros_like(dq)
        local = np.maximum(t[inside] - t0, 0.0)[:, None]
        eq, ev, ea = _segment(local, duration, dq, dv, da, zero, zero, zero, 5)
        q[inside] += eq
        qd[inside] += ev
        qdd[inside] += ea

    def dense_times(self, per_segment: int) -> FloatArray:
        """(S * per_segment + 1,) s, sorted: ``per_segment`` equal steps over each segment, its
        end last; as many again over a late trajectory's join."""
        a, b = self._times[:-1], self._times[1:]
        u = np.arange(per_segment) / per_segment
        t = np.append((a[:, None] + (b - a)[:, None] * u).ravel(), self._times[-1])
        if self._join is not None:
            t0, duration, _ = self._join
            t = np.sort(np.concatenate((t, t0 + duration * u)))
        return t

    def sample_many(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Reference at sim times ``t`` (T,) s, vectorised: (T, 16) positions rad, velocities
        rad/s, accelerations rad/s² (as :meth:`sample` at each time)."""
        t = np.asarray(t, dtype=float)
        times = self._times
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, max(times.size - 2, 0))
        if times.size < 2:
            k = np.zeros(t.shape, dtype=int)
        k1 = np.minimum(k + 1, times.size - 1)
        jump = times[k1] - times[k] <= _TIME_TOL
        local = np.clip(t - times[k], 0.0, None)[:, None]
        q, qd, qdd = _horner(self._coef[np.minimum(k, self._coef.shape[0] - 1)], local, self._degree)
        before, after = t <= times[0], t >= times[-1]
        q[jump], qd[jump], qdd[jump] = self._pos[k1][jump], self._vel[k1][jump], self._acc[k1][jump]
        q[before], qd[before], qdd[before] = self._pos[0], self._vel[0], self._acc[0]
        q[after], qd[after], qdd[after] = self._pos[-1], 0.0, 0.0
        self._joined(t, q, qd, qdd)
        return q, qd, qdd

    def rejoined(self, join_time: float) -> TrajectoryReference:
        """This reference with a late trajectory's join over ``join_time`` s instead (as built
        with that ``join_time``); the segments, and the peaks :meth:`peak_rates` found on them,
        are shared, so that trying several join times costs one pass over the trajectory."""
        other = copy.copy(self)
        if self._join is not None:
            t0, _, offset = self._join
            other._join = (t0, max(min(float(join_time), self.end_time - t0), _TIME_TOL), offset)
        return other

    def _segment_peaks(self, per_segment: int) -> tuple[FloatArray, FloatArray]:
        """Per segment, the peak |speed| and |acceleration| (S,) over its ``per_segment`` grid
        samples of the trajectory's own curve (no join); -1 for jumps. Worked out once,
        ``_PEAK_CHUNK`` segments at a time (the memory of one chunk whatever the trajectory's
        length), then kept; where a peak lies is found again for the one segment that needs it
        (:meth:`_locate`)."""
        cached = self._peaks.get(per_segment)
        if cached is not None:
            return cached
        d = np.diff(self._times)
        out = (np.full(d.size, -1.0), np.full(d.size, -1.0))
        segments = np.flatnonzero(d > _TIME_TOL)
        kernel = _peaks_kernel() if self._compiled else None
        if kernel is not None:
            kernel.segment_peaks(self._coef, d, segments, per_segment, *out)
        else:
            for lo in range(0, segments.size, _PEAK_CHUNK):
                s = segments[lo:lo + _PEAK_CHUNK]
                for peaks, values in zip(out, _grid_derivatives(self._coef[s], d[s], per_segment)):  # (s, J, P)
                    flat = values.reshape(s.size, -1)
                    peaks[s] = np.maximum(flat.max(axis=1), -flat.min(axis=1))
        self._peaks[per_segment] = out
        return out

    def _locate(self, segment: int, n: int, per_segment: int) -> tuple[float, float, float, int]:
        """(|value|, value, time s, joint) of the first peak of derivative ``n`` (0: speed, 1:
        acceleration) among segment ``segment``'s grid samples."""
        d = np.diff(self._times[segment:segment + 2])
        values = _grid_derivatives(self._coef[segment:segment + 1], d, per_segment)[n][0]  # (J, P)
        j, k = np.unravel_index(int(np.argmax(np.abs(values))), values.shape)
        at = float(self._times[segment] + d[0] * k / per_segment)
        return abs(float(values[j, k])), float(values[j, k]), at, int(j)

    def peak_rates(self, per_segment: int, until: float | None = None,
                   since: float | None = None) -> tuple[tuple[float, float, float, int], ...]:
        """The largest speed and acceleration of the reference at the times of
        :meth:`dense_times` (``per_segment``) in (``since``, ``until``] s (all without them): for
        each, (peak |value|, the signed value, its time s, joint index), the earliest of equal
        peaks; zeros for no sample.

        Segments whose samples all lie on the trajectory's own curve inside the range count with
        their kept peaks (:meth:`_segment_peaks`); the samples of the others — the start state,
        jumps, a late trajectory's join, the ends of the range — and the held end and the join's
        own samples are taken by :meth:`sample_many`."""
        times = self._times
        a, d = times[:-1], np.diff(times)
        u = np.arange(per_segment) / per_segment
        upper = np.inf if until is None else until
        lower = -np.inf if since is None else since
        begin = self._join[0] + self._join[1] if self._join is not None else -np.inf  # joined before this
        last = a + d * u[-1]  # each segment's last grid sample
        whole = (d > _TIME_TOL) & (a > times[0]) & (a >= begin) & (a > lower) & (last <= upper)
        partial = ~whole & (a <= upper) & (last > lower)
        odd = [times[-1:], (a[partial, None] + d[partial, None] * u).ravel()]
        if self._join is not None:
            odd.append(self._join[0] + self._join[1] * u)
        rest = np.concatenate(odd)
        rest = rest[(rest <= upper) & (rest > lower)]
        peaks = self._segment_peaks(per_segment)
        _, qd, qdd = self.sample_many(rest) if rest.size else (None, np.zeros((0, 1)), np.zeros((0, 1)))
        result = []
        for n, values in enumerate((qd, qdd)):
            best = None
            if whole.any():
                best = self._locate(int(np.argmax(np.where(whole, peaks[n], -1.0))), n, per_segment)
            if values.size:
                k, j = np.unravel_index(int(np.argmax(np.abs(values))), values.shape)
                here = abs(float(values[k, j]))
                if best is None or here > best[0] or (here == best[0] and rest[k] < best[2]):
                    best = (here, float(values[k, j]), float(rest[k]), int(j))
            result.append((0.0, 0.0, 0.0, 0) if best is None else best)
        return tuple(result)

    @property
    def degree(self) -> int:
        """Polynomial degree between points: 5, 3 or 1."""
        return self._degree

    def sample(self, t: float) -> JointReference:
        """Reference at sim time ``t`` s (holds the start state before, the last point after)."""
        if self._join is not None and t < self._join[0] + self._join[1]:
            q, qd, qdd = self.sample_many(np.array([max(t, self._join[0])]))
            return JointReference(q[0], qd[0], qdd[0])
        times = self._times
        if t >= times[-1]:
            return JointReference(self._pos[-1].copy(), np.zeros_like(self._pos[-1]), np.zeros_like(self._pos[-1]))
        if t <= times[0]:
            return JointReference(self._pos[0].copy(), self._vel[0].copy(), self._acc[0].copy())
        k = int(np.searchsorted(times, t, side="right")) - 1
        duration = times[k + 1] - times[k]
        if duration <= _TIME_TOL:
            return JointReference(self._pos[k + 1].copy(), self._vel[k + 1].copy(), self._acc[k + 1].copy())
        q, qd, qdd = _horner(self._coef[k:k + 1], np.array([[t - times[k]]]), self._degree)
        return JointReference(q[0], qd[0], qdd[0])
