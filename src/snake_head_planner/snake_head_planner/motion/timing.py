"""Time parameterization of a keyframed joint motion (steps 3-5 of :func:`~snake_head_planner.motion.trajectory.plan_trajectory`).

* **Joint-space interpolation**: a piecewise quintic in time through the start and the
  keyframes, C² and shape-preserving (no joint overshoots a keyframe value, see
  :func:`fit_quintic`); it starts with the start state's position, velocity and acceleration
  and comes to rest (zero velocity and acceleration).
* **Rate limits** (:func:`time_for_limits`): keyframe-to-keyframe durations are stretched
  until every joint's speed and acceleration are within limits, checked at the dense samples
  and then at their exact peaks (the zeros of acceleration and jerk): a segment whose peak
  ratio ``max(|q̇|/v̄, √(|q̈|/ā))`` is r > 1 is r times longer next time (speed scales as
  1/r, acceleration as 1/r²). The first passes stretch only the asking segments (and their
  neighbours by √r); later ones stretch all segments alike, which always converges.
* **ZMP slow-down** (:func:`time_for_zmp`, beyond the paper): the planned ZMP
  (:func:`~snake_head_planner.judge.zmp_of_motion`) is compared with the support polygon at every fine sample. The
  ZMP differs from the centre of mass' ground projection by terms quadratic in the joint
  rates, so stretching a segment's time by s shrinks that shift by 1/s². Where the ZMP
  margin ``m_zmp`` falls below ``zmp_margin`` while the centre of mass margin ``m_com`` is
  above it, the segment is stretched by ``s = √((m_com − m_zmp) / (m_com − zmp_margin))``;
  then the rate limits run again. The ZMP tested is the planned one with its swing from the
  centre of mass scaled by ``zmp_dynamic_factor`` (γ ≥ 1): ``c + γ (zmp − c)``, the executed
  motion's ZMP swinging farther than the rigid model's (joint lag, a base that gives under
  the raised part; :data:`~snake_head_planner.model.tolerances.ZMP_DYNAMIC_FACTOR`). A statically unstable sample (no timing helps), or a
  stretch beyond ``max_slowdown``, refuses the motion as unstable.

``config`` is anything with ``joint_velocity_limit`` (rad/s), ``joint_acceleration_limit`` (rad/s²),
``check_dt``, ``output_dt`` (s), ``max_slowdown`` and ``zmp_dynamic_factor`` (a :class:`~snake_head_planner.motion.trajectory.TrajectoryConfig`).
Units: rad, rad/s, rad/s², seconds, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BPoly, PPoly

from snake_head_planner.judge import stability
from snake_head_planner.judge.zmp import zmp_of_motion
from snake_head_planner.model import compiled as compiled_kernels
from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.model.reasons import ReasonCode, Refusal
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray, JointVector

MIN_SEGMENT = 0.05  # s, shortest keyframe-to-keyframe time (keeps the spline well conditioned)
_MIN_SAMPLES_PER_SEGMENT = 8  # dense samples per segment at least, so short segments' peaks are seen
_STRETCH_MARGIN = 1.05  # a violating segment is stretched 5 % beyond the estimate so the loops converge
_RATE_LIMIT_REL_TOL = 1e-6  # relative overshoot of a rate limit accepted (round-off of the spline)
_MAX_TIMING_ITERATIONS = 40
ZMP_OVERSAMPLE = 4  # ZMP samples per check_dt
_MAX_DURATION = 600.0  # s: a longer motion is refused (and bounds the dense sampling's memory)
_PIECEWISE_PASSES = 3  # stretch passes that touch only the asking segments before uniform ones
_MAX_ZMP_ITERATIONS = 12
_MONOTONE_SLOPE_CAP = 2.0  # interior keyframe speed at most this many times the smaller secant
_LAST_GAP_FRACTION = 0.25  # a grid point closer than this fraction of output_dt to a breakpoint (or the end) is dropped


@dataclass(frozen=True)
class MotionState:
    """Joint state of the whole robot: (16,) positions rad, velocities rad/s, accelerations rad/s²."""

    q: JointVector
    qd: JointVector
    qdd: JointVector

    @classmethod
    def at_rest(cls, q: JointVector) -> MotionState:
        q = np.array(q, dtype=float)
        return cls(q, np.zeros_like(q), np.zeros_like(q))


@dataclass(frozen=True)
class Trajectory:
    """A time-parameterized joint trajectory starting at t = 0 and ending at rest.

    ``times`` (N,) s strictly increasing from 0; ``positions``, ``velocities``,
    ``accelerations`` (N, 16) sampled every ``output_dt`` from ``spline`` (the exact motion,
    q(t) for t in [0, duration]); the last point has zero velocity and acceleration.
    ``keyframe_times`` (K,) s and ``keyframes`` (K, 16) rad: the start and the keyframes it
    interpolates.
    """

    times: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    spline: BPoly
    keyframe_times: FloatArray
    keyframes: FloatArray

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def state_at(self, t: float) -> MotionState:
        """The motion at ``t`` s from the start (the start state before 0, at rest after the end)."""
        if t >= self.duration:
            return MotionState.at_rest(self.positions[-1])
        t = max(float(t), 0.0)
        return MotionState(self.spline(t), self.spline(t, 1), self.spline(t, 2))



def evaluate(spline: BPoly, t: FloatArray, nu: int = 0, *, compiled: bool = True) -> FloatArray:
    """``spline(t, nu)`` for times ``t`` (S,), bit for bit: by
    :mod:`~snake_head_planner.motion.spline_kernel` where numba builds it (10-25x faster on the
    timing's dense grids), by SciPy otherwise (or for a spline the kernel does not take)."""
    kernel = _spline_kernel() if compiled else None
    t = np.asarray(t, dtype=float)
    c = spline.c
    if (kernel is None or spline.extrapolate is not True or t.ndim != 1 or c.ndim != 3 or c.dtype != np.float64
            or not 0 <= nu < c.shape[0] or spline.x[-1] < spline.x[0]):
        return spline(t, nu)
    plain = compiled_kernels.plain
    return kernel.evaluate(plain(c), plain(spline.x), plain(t), nu)


def _spline_kernel():
    """:mod:`~snake_head_planner.motion.spline_kernel` where it can run here, else None."""
    return compiled_kernels.kernel_module("spline", "snake_head_planner.motion.spline_kernel", warm_spline_kernel)


def warm_spline_kernel() -> None:
    """Compile or load the spline kernel now (``compile_kernels``)."""
    from snake_head_planner.motion import spline_kernel

    for nu in range(3):
        spline_kernel.evaluate(np.ones((6, 1, 1)), np.array([0.0, 1.0]), np.array([0.5]), nu)
    spline_kernel.quintic_hermite(np.array([0.0, 1.0]), np.ones((2, 1)), np.ones((2, 1)), np.ones((2, 1)), 2.0)


def fit_quintic(times: FloatArray, points: FloatArray, start: MotionState) -> BPoly:
    """Piecewise quintic q(t) through ``points`` (K, 16) at ``times`` (K,): C², shape-preserving.

    At the start: the start state's velocity and acceleration; at the end: rest. At interior
    keyframes the velocity is the monotone (Fritsch–Butland, as scipy's PCHIP) estimate from
    the neighbouring secants, zero where a joint turns round, capped at twice the smaller
    secant (a quintic Hermite segment with zero end accelerations stays monotone up to about
    2.1 times the secant), and the acceleration is zero. So a joint never overshoots a
    keyframe value, in particular one at its limit, where the modified discretization's
    bounds often put it; a global interpolating spline did.
    """
    h = np.diff(times)[:, None]
    secant = np.diff(points, axis=0) / h
    velocity = np.zeros_like(points)
    acceleration = np.zeros_like(points)
    velocity[0], acceleration[0] = start.qd, start.qdd
    if points.shape[0] > 2:
        d1, d2, h1, h2 = secant[:-1], secant[1:], h[:-1], h[1:]
        w1, w2 = 2.0 * h2 + h1, h2 + 2.0 * h1
        same = d1 * d2 > 0.0
        harmonic = (w1 + w2) / (w1 / np.where(same, d1, 1.0) + w2 / np.where(same, d2, 1.0))
        cap = _MONOTONE_SLOPE_CAP * np.minimum(np.abs(d1), np.abs(d2))
        velocity[1:-1] = np.where(same, np.sign(harmonic) * np.minimum(np.abs(harmonic), cap), 0.0)
    kernel = _spline_kernel()
    if kernel is not None and np.all(h > 0.0):  # SciPy's coefficients, bit for bit (motion/spline_kernel.py)
        plain = compiled_kernels.plain
        x = plain(times)
        return BPoly.construct_fast(kernel.quintic_hermite(x, plain(points), velocity, acceleration, 2.0), x)
    return BPoly.from_derivatives(times, np.stack((points, velocity, acceleration), axis=1))


def dense_times(knots: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Dense sample times (S,) s covering [0, T] and the segment index (S,) of each."""
    chunks, segment = [], []
    for i in range(knots.shape[0] - 1):
        count = max(_MIN_SAMPLES_PER_SEGMENT, math.ceil((knots[i + 1] - knots[i]) / dt))
        chunks.append(np.linspace(knots[i], knots[i + 1], count, endpoint=False))
        segment.append(np.full(count, i))
    chunks.append(knots[-1:])
    segment.append(np.array([knots.shape[0] - 2]))
    return np.concatenate(chunks), np.concatenate(segment)


def _rate_extreme_times(spline: BPoly, knots: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Times (E,) s at which some joint's velocity or acceleration peaks (the zeros of its
    acceleration and jerk inside the segments), and the segment index (E,) of each: between
    dense samples a peak is otherwise missed (a 2 rad/s² limit was passed by 0.07 % between
    20 ms samples)."""
    pp = PPoly.from_bernstein_basis(spline)
    found = [np.asarray(r, dtype=float) for order in (2, 3)
             for r in np.ravel(pp.derivative(order).roots(discontinuity=False, extrapolate=False))]
    t = np.concatenate(found) if found else np.empty(0)
    t = t[np.isfinite(t)]  # a joint at rest over a segment gives NaN "roots"
    return t, np.clip(np.searchsorted(knots, t, side="right") - 1, 0, knots.shape[0] - 2)


def _segment_max(values: FloatArray, segment: FloatArray, n_segments: int) -> FloatArray:
    out = np.zeros(n_segments)
    np.maximum.at(out, segment, values)
    return out


def _stretch(need: FloatArray, iteration: int) -> FloatArray:
    """Factors (S,) for the segment durations given each segment's required stretch ``need`` (S,).

    The first passes stretch only the segments that ask (their neighbours by the square root,
    so adjacent durations stay comparable: a keyframe's speed depends on both its segments);
    later passes stretch every segment by the largest need, which from a standing start
    scales the whole motion in time exactly (speed 1/s, acceleration and ZMP shift 1/s²).
    """
    need = np.maximum(need, 1.0)
    if iteration >= _PIECEWISE_PASSES:
        return np.full(need.shape, need.max() * _STRETCH_MARGIN if need.max() > 1.0 else 1.0)
    root = np.sqrt(need)
    neighbour = np.maximum(np.concatenate(([1.0], root[:-1])), np.concatenate((root[1:], [1.0])))
    grow = np.maximum(need, neighbour)
    return np.where(grow > 1.0, grow * _STRETCH_MARGIN, 1.0)


def _initial_durations(points: FloatArray, config, accel_scale: FloatArray | None = None) -> FloatArray:
    """First guess (K − 1,) s of the segment durations from the largest joint step Δq.

    Segments that start or end at rest get the rest-to-rest quintic's time (it peaks at
    1.875 Δq / T in speed, 5.77 Δq / T² in acceleration), the others the time at full
    speed; the timing loops only ever stretch, so the guess errs on the short side.
    """
    step = np.abs(np.diff(points, axis=0)).max(axis=1)
    a_limit = config.joint_acceleration_limit * (1.0 if accel_scale is None else accel_scale)
    cruise = np.maximum(step / config.joint_velocity_limit, np.sqrt(2.0 * step / a_limit))
    rest = np.maximum(1.875 * step / config.joint_velocity_limit, np.sqrt(5.77 * step / a_limit))
    durations = cruise.copy()
    durations[[0, -1]] = rest[[0, -1]]
    return np.maximum(durations, MIN_SEGMENT)


def time_for_limits(
    points: FloatArray, durations: FloatArray, start: MotionState, config, accel_scale: FloatArray | None = None
) -> tuple[BPoly, FloatArray]:
    """Stretch ``durations`` until the spline keeps every joint within the rate limits
    (``accel_scale`` (K − 1,): a share of the acceleration limit per segment, default 1).

    A joint that already moves faster than a limit (the start state of a splice, a sim that
    overshoots a little) may keep that rate but never exceed it: no stretch can change the
    start state, and demanding the configured limit there would stretch without end.
    """
    v_limit = np.maximum(config.joint_velocity_limit, np.abs(start.qd) * (1.0 + _RATE_LIMIT_REL_TOL))
    a_limit = np.maximum(config.joint_acceleration_limit, np.abs(start.qdd) * (1.0 + _RATE_LIMIT_REL_TOL))
    for iteration in range(_MAX_TIMING_ITERATIONS):
        knots = np.concatenate(([0.0], np.cumsum(durations)))
        if knots[-1] > _MAX_DURATION:
            raise Refusal(ReasonCode.TIMING,
                          f"no timing within the joint rate limits shorter than {_MAX_DURATION:.0f} s")
        spline = fit_quintic(knots, points, start)

        def need_at(t: FloatArray, segment: FloatArray) -> FloatArray:
            a_lim = a_limit if accel_scale is None else a_limit * accel_scale[segment][:, None]
            ratio = np.maximum((np.abs(evaluate(spline, t, 1)) / v_limit).max(axis=1),
                               np.sqrt((np.abs(evaluate(spline, t, 2)) / a_lim).max(axis=1)))
            return _segment_max(ratio, segment, durations.shape[0])

        need = need_at(*dense_times(knots, config.check_dt))
        if need.max() <= 1.0 + _RATE_LIMIT_REL_TOL:
            # the samples pass: confirm at the true peaks (found only now: they cost a root search)
            need = np.maximum(need, need_at(*_rate_extreme_times(spline, knots)))
            if need.max() <= 1.0 + _RATE_LIMIT_REL_TOL:
                return spline, durations
        durations = durations * _stretch(need, iteration)
    raise Refusal(ReasonCode.TIMING, f"no timing within the joint rate limits after {_MAX_TIMING_ITERATIONS} stretches "
                             f"(peak ratio {need.max():.3g}); the start state may be too fast")


@dataclass(frozen=True)
class Timed:
    """A timed motion: the spline, its knots (s) and its fine samples (times, q, frames, ZMP
    and CoM margins in m), with the largest ZMP stretch of a segment."""

    spline: BPoly
    knots: FloatArray
    t: FloatArray
    q: FloatArray
    frames: FloatArray
    zmp_margin: FloatArray
    com_margin: FloatArray
    slowdown: float


def time_for_zmp(points: FloatArray, start: MotionState, config, robot: Robot, zmp_margin: float,
                 accel_scale: FloatArray | None = None) -> Timed:
    """Rate-limited timing of ``points`` (K, 16) rad (start first; ``accel_scale`` as
    :func:`time_for_limits`), slowed down segment by segment until the planned ZMP keeps
    ``zmp_margin`` (m) inside the support polygon.
    ``points[0]`` is the start, a measured state: its contact points are held
    (:func:`~snake_head_planner.judge.stability.held_contact_heights`, the contact model's hysteresis).

    Raises :class:`~snake_head_planner.model.reasons.Refusal` ("unstable", "timing") when no timing does."""
    durations = _initial_durations(points, config, accel_scale)
    stretch = np.ones(durations.shape[0])
    # the start is a measured state: points it rests on keep their support (contact hysteresis)
    held = stability.held_contact_heights(robot, link_frames(robot, points[0]))
    for iteration in range(_MAX_ZMP_ITERATIONS):
        spline, durations = time_for_limits(points, durations, start, config, accel_scale)
        knots = np.concatenate(([0.0], np.cumsum(durations)))
        # the ZMP's finite differences need a finer grid than the other checks: at check_dt
        # they smooth the acceleration peaks away (test_fast_limits_are_slowed_down_for_the_zmp:
        # a planned 5 mm margin was -0.2 mm in between at check_dt)
        t, segment = dense_times(knots, config.check_dt / ZMP_OVERSAMPLE)
        q = evaluate(spline, t)
        frames = link_frames(robot, q)
        com = stability.centre_of_mass(robot, frames)[:, :2]
        zmp = com + config.zmp_dynamic_factor * (zmp_of_motion(robot, q, t) - com)
        # one support polygon per check_dt (ground points move well under a millimetre in
        # between), the ZMP and CoM of its ZMP_OVERSAMPLE fine samples tested against it
        m_zmp, m_com = _polygon_margins(robot, frames, zmp, com, held)
        timed = Timed(spline, knots, t, q, frames, m_zmp, m_com, float(stretch.max()))
        bad = m_zmp < zmp_margin
        if not bad.any():
            return timed
        budget = m_com - zmp_margin
        static = bad & (budget <= 0.0)
        if static.any():
            i = int(np.flatnonzero(static)[0])
            raise Refusal(ReasonCode.UNSTABLE, f"centre of mass {m_com[i]:.3g} m inside the support polygon at "
                                       f"t = {t[i]:.2f} s (needs > {zmp_margin:.3g} m): no timing helps")
        factor = np.ones(t.shape[0])
        factor[bad] = np.sqrt((m_com[bad] - m_zmp[bad]) / budget[bad])
        grow = _stretch(_segment_max(factor, segment, durations.shape[0]), iteration)
        stretch *= grow
        if stretch.max() > config.max_slowdown:
            i = int(np.argmin(m_zmp))
            raise Refusal(ReasonCode.UNSTABLE, f"planned ZMP {m_zmp[i]:.3g} m inside the support polygon at t = {t[i]:.2f} s "
                                       f"even {config.max_slowdown:g} times slower (needs > {zmp_margin:.3g} m)")
        durations = durations * grow
    i = int(np.argmin(timed.zmp_margin))
    raise Refusal(ReasonCode.UNSTABLE, f"planned ZMP {timed.zmp_margin[i]:.3g} m inside the support polygon at "
                               f"t = {timed.t[i]:.2f} s after {_MAX_ZMP_ITERATIONS} slow-downs")


def _polygon_margins(robot: Robot, frames: FloatArray, zmp: FloatArray, com: FloatArray,
                     held: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(T,) margins of the ZMP and the CoM (T, 2) to the support polygon of the sample at the
    start of their check_dt (``held``: contact heights, :func:`~snake_head_planner.judge.stability.held_contact_heights`)."""
    count = frames.shape[0]
    hull_rows = np.arange(0, count, ZMP_OVERSAMPLE)
    pad = hull_rows.size * ZMP_OVERSAMPLE - count  # the last check_dt may hold fewer samples
    points = np.concatenate((zmp, zmp[-1:].repeat(pad, axis=0), com, com[-1:].repeat(pad, axis=0)))
    points = points.reshape(2, hull_rows.size, ZMP_OVERSAMPLE, 2).transpose(1, 0, 2, 3).reshape(hull_rows.size, -1, 2)
    margins = stability.support_margins_many(robot, frames[hull_rows], points, held)
    margins = margins.reshape(hull_rows.size, 2, ZMP_OVERSAMPLE).transpose(1, 0, 2).reshape(2, -1)[:, :count]
    return margins[0], margins[1]


def with_breakpoints(grid: FloatArray, breaks: FloatArray, min_gap: float) -> FloatArray:
    """The sorted times of ``grid`` (N,) and ``breaks`` (M,, sorted), the grid's times nearer than
    ``min_gap`` s to a breakpoint left out: points between which a quintic receiver follows one
    piece of a spline broken at ``breaks``."""
    if breaks.size == 0:
        return grid
    k = np.searchsorted(breaks, grid)
    gap = np.minimum(np.abs(grid - breaks[np.maximum(k - 1, 0)]), np.abs(breaks[np.minimum(k, breaks.size - 1)] - grid))
    return np.union1d(grid[gap >= min_gap], breaks)


def sample_output(spline: BPoly, knots: FloatArray, config, keyframes: FloatArray) -> Trajectory:
    """Sample ``spline`` every ``output_dt``, at each of its breakpoints and at the end into a
    :class:`Trajectory` (keyframes at ``knots``).

    Every interval between two points then lies inside one quintic piece, so a receiver that
    interpolates the points quintically from their three fields (ros2_controllers' JTC, the
    sim) follows ``spline`` itself: across a breakpoint its quintic would miss the spline by up to
    ~1e-4 rad/s, and a splice planned on the spline would not start where the robot is. A grid
    point closer than ``_LAST_GAP_FRACTION`` x ``output_dt`` to a breakpoint is dropped.
    """
    end = float(knots[-1])
    breaks = np.unique(np.clip(np.append(np.asarray(spline.x, dtype=float), end), 0.0, end))
    times = with_breakpoints(np.arange(0.0, end, config.output_dt), breaks, _LAST_GAP_FRACTION * config.output_dt)
    pos, vel, acc = evaluate(spline, times), evaluate(spline, times, 1), evaluate(spline, times, 2)
    vel[-1] = 0.0  # the boundary condition, without the spline's round-off
    acc[-1] = 0.0
    for arr in (times, pos, vel, acc):
        arr.setflags(write=False)
    return Trajectory(times, pos, vel, acc, spline, knots.copy(), keyframes.copy())

