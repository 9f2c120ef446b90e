"""Will the resting base hold while a motion drags links along the ground? A quasi-static check.

The paper's stability test (the ZMP of Eqs. 27-42 inside the support polygon) says whether the
robot tips, not whether it slides. It slides when a motion moves links that rest on the ground
(link 9 always does: it joins the base through joint 8, a yaw joint, and lies flat under the
raised part) and their friction, pushed through the joints into the base, is more than the
base's own friction can resist. Measured in the sim (bench/reach.py, part track): joint 8
turning a loaded link 9 turned the whole robot by up to 9.7 deg; halving the acceleration
changed nothing, so the model is quasi-static.

The model, for one sampled instant of a motion ``q(t)``:

1. **Normal forces** (the support): the corners of every link box within
   ``band`` of the ground surface carry the robot's weight ``W = m g``; the pressure is that of a
   rigid body on a uniform elastic ground, linear in (x, y) and weighted by each corner's share
   of its link's mass (falling linearly from 1 on the ground to 0 at ``band``), chosen so that
   the reactions sum to ``W`` with their centre of pressure under the centre of mass (force and
   the two horizontal moments: 3 equations). Corners that would pull are dropped and the
   pressure solved again (the ground cannot pull). This is the sim controller's own ground
   model (``snake_head_sim.core.control.ground_reactions``).
2. **Who moves**: between two samples, a supporting corner whose horizontal displacement (by the
   planner's forward kinematics, base at rest) exceeds ``MOVE_TOL`` slides; the others
   (the base and any resting link that keeps still) resist.
3. **Drag** (kinetic Coulomb friction): each sliding corner pushes the ground with
   ``mu N_k`` along its displacement; the joints pass that wrench on to the resisting part,
   which needs the opposite friction: a force ``F = sum_k mu N_k u_k`` and a moment ``M`` about
   the resisting part's centre of pressure ``c0``.
4. **Capacity** (static Coulomb friction of the resisting part, Howe and Cutkosky's
   ellipsoidal limit surface): a pure force up to ``F_max = mu sum_i N_i``, a pure moment up
   to ``M_max = mu sum_i N_i |p_i - c0|``, combined as ``(F / F_max)^2 + (M / M_max)^2 <= 1``.
   The check's number is the **friction use** ``rho = sqrt((F/F_max)^2 + (M/M_max)^2)``: the
   base slips when ``rho > 1``.
5. **How far**: where it slips, the base gives instead of the dragged links, so it slides about
   as far as they travel: :func:`slip_travel` sums the sliding corners' travel over the
   intervals with ``rho`` over the line. A motion slides the base when that exceeds
   ``SLIDE_TOL`` (1 mm, as a resting link may be dragged: :mod:`~snake_head_planner.judge.ground_contact`).

Assumptions, and what they leave out: the chain is rigid between the samples (the sim's PD
joints give a little, which loads link 9 more than the rigid-plate pressure says: the sim
measured 43-70 % of the ground force on links 9-17 where this model puts 33-46 %); inertia,
the joints' reaction torques to acceleration and the transition from static to kinetic
friction are ignored (one coefficient, as pybullet uses); the sliding links slide wholly
(the base does not share the motion). ``mu`` scales drag and capacity alike, so the friction
use does not depend on it; it is stated once, in ``config/robot.yaml``, for the forces (N) the
check reports and for the sim. Hence the margin: a motion is accepted when the slip travel
counted where ``rho > 1 / FRICTION_SAFETY`` stays within ``SLIDE_TOL``.

No ROS. Lengths in m, forces in N, moments in N m, world frame (z up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from snake_head_planner.judge.validity import box_corners
from snake_head_planner.model import compiled as compiled_kernels
from snake_head_planner.model.kinematics import link_centres, link_frames
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import CONTACT_HEIGHT
from snake_head_planner.model.types import FloatArray

GRAVITY = 9.81  # m/s^2, as the sim (config/sim.yaml gravity)
# m, a corner this close to the ground surface supports (share 1 at the surface, 0 here): the
# planner's contact height (tolerances.CONTACT_HEIGHT), the sim controller's 1 mm contact band
CONTACT_BAND = CONTACT_HEIGHT
# m of horizontal travel between two samples below which a supporting corner keeps still (the
# base's corners move by round-off only: its joints are held)
MOVE_TOL = 1e-7
# 1, demand x this <= capacity: the rigid-plate pressure puts up to ~1.5x less load on link 9
# than the sim measures (module docstring), and the drag scales with that load
FRICTION_SAFETY = 1.5
_NO_TENSION_PASSES = 8  # re-solves after dropping pulling corners (2-3 suffice in practice)
_CORNERS_ON_A_FACE = 4.0  # a box lying flat rests on 4 of its 8 corners: each carries a quarter
_SINGULAR = 1e-12  # det of the 2x2 spread below which the corners are collinear


@dataclass(frozen=True)
class Support:
    """Modelled ground reactions of sampled states.

    Attributes:
        points: (..., C, 3) corners of the link boxes (world frame, m), C = 8 per link.
        forces: (..., C) normal force on each, N (0 where the corner does not support).
    """

    points: FloatArray
    forces: FloatArray


@dataclass(frozen=True)
class FrictionUse:
    """The friction check of a sampled motion (one entry per interval between samples).

    Attributes:
        use: (T-1,) friction use rho of the resisting part (0 where nothing slides).
        drag_force: (T-1,) |F|, N, the sliding corners' friction force.
        drag_moment: (T-1,) |M| about the resisting part's centre of pressure, N m.
        capacity_force: (T-1,) F_max, N. capacity_moment: (T-1,) M_max, N m.
        sliding_load: (T-1,) normal force on the sliding corners, N.
        travel: (T-1,) largest horizontal travel of a sliding corner over the interval, m.
    """

    use: FloatArray
    drag_force: FloatArray
    drag_moment: FloatArray
    capacity_force: FloatArray
    capacity_moment: FloatArray
    sliding_load: FloatArray
    travel: FloatArray

    @property
    def worst(self) -> int:
        """Index of the interval with the largest friction use."""
        return int(np.argmax(self.use)) if self.use.size else 0


def support(robot: Robot, frames: FloatArray, band: float = CONTACT_BAND, gravity: float = GRAVITY, *,
            compiled: bool = True) -> Support:
    """Step 1 of the module docstring: normal forces at the bottom corners of link frames
    (..., 17, 4, 4); sample by sample in :mod:`~snake_head_planner.judge.friction_kernel` where
    numba builds it (``compiled=False``: this numpy path, its reference)."""
    frames = np.asarray(frames, dtype=float)
    local = box_corners(robot)
    # (..., 17, K, 3) corners in the world: each link's corners by its rotation (a broadcast
    # matmul, ~12x faster than the same contraction by einsum)
    pts = local @ np.swapaxes(frames[..., :, :3, :3], -1, -2) + frames[..., :, None, :3, 3]
    pts = pts.reshape(frames.shape[:-3] + (-1, 3))
    corner_mass = np.repeat(robot.link_masses / _CORNERS_ON_A_FACE, local.shape[1])
    com = np.einsum("j,...ja->...a", robot.link_masses, link_centres(robot, frames)) / robot.total_mass
    weight = robot.total_mass * gravity
    kernel = _friction_kernel() if compiled else None
    if kernel is not None:
        plain = compiled_kernels.plain
        forces = kernel.pressure(plain(pts.reshape(-1, pts.shape[-2], 3)), plain(corner_mass),
                                 plain(com[..., :2].reshape(-1, 2)), weight, band, robot.ground_z,
                                 _NO_TENSION_PASSES, _SINGULAR)
        return Support(pts, forces.reshape(pts.shape[:-1]))
    weights = np.clip(1.0 - (pts[..., 2] - robot.ground_z) / band, 0.0, 1.0) * corner_mass
    active = weights > 0.0
    forces = np.zeros_like(weights)
    for _ in range(_NO_TENSION_PASSES):
        w = np.where(active, weights, 0.0)
        forces = _linear_pressure(w, pts[..., 0], pts[..., 1], com[..., 0], com[..., 1], weight)
        pulling = active & (forces < 0.0)
        if not pulling.any():
            break
        active &= ~pulling
    return Support(pts, np.maximum(forces, 0.0))


def _linear_pressure(w: FloatArray, x: FloatArray, y: FloatArray, cx: FloatArray, cy: FloatArray,
                     weight: float) -> FloatArray:
    """(..., C) forces ``w (a + b dx + c dy)`` summing to ``weight`` with their centre of
    pressure at (cx, cy) (a least-squares slope where the corners are collinear)."""
    total = w.sum(axis=-1, keepdims=True)
    safe = np.where(total > 0.0, total, 1.0)
    mx = (w * x).sum(axis=-1, keepdims=True) / safe
    my = (w * y).sum(axis=-1, keepdims=True) / safe
    dx, dy = x - mx, y - my
    a, b, c = (w * dx * dx).sum(-1), (w * dx * dy).sum(-1), (w * dy * dy).sum(-1)
    rx, ry = weight * (cx - mx[..., 0]), weight * (cy - my[..., 0])
    det = a * c - b * b
    ok = det > _SINGULAR * np.maximum((a + c) ** 2, 1e-300)
    sdet = np.where(ok, det, 1.0)
    sx = np.where(ok, (c * rx - b * ry) / sdet, 0.0)
    sy = np.where(ok, (a * ry - b * rx) / sdet, 0.0)
    return np.where(total > 0.0, w * (weight / safe + dx * sx[..., None] + dy * sy[..., None]), 0.0)


def friction_use(robot: Robot, q: FloatArray, mu: float | None = None, frames: FloatArray | None = None,
                 band: float = CONTACT_BAND, *, compiled: bool = True) -> FrictionUse:
    """Steps 2-4 of the module docstring for a sampled motion ``q`` (T, 16) rad (its link
    ``frames`` (T, 17, 4, 4) when the caller has them), ground friction ``mu`` (default the
    robot's, ``config/robot.yaml``). Each interval is judged with the loads at both of its
    samples, the larger use kept. Interval by interval in
    :mod:`~snake_head_planner.judge.friction_kernel` where numba builds it (``compiled=False``:
    this numpy path, its reference)."""
    mu = robot.friction if mu is None else float(mu)
    frames = link_frames(robot, np.asarray(q, dtype=float)) if frames is None else np.asarray(frames, dtype=float)
    s = support(robot, frames, band, compiled=compiled)
    n = frames.shape[0] - 1
    if n < 1:
        empty = np.zeros(0)
        return FrictionUse(empty, empty, empty, empty, empty, empty, empty)
    kernel = _friction_kernel() if compiled else None
    if kernel is not None:
        plain = compiled_kernels.plain
        return FrictionUse(*kernel.interval_use(plain(s.points), plain(s.forces), mu, MOVE_TOL))
    step = s.points[1:, :, :2] - s.points[:-1, :, :2]  # (T-1, C, 2)
    length = np.linalg.norm(step, axis=-1)
    moving = length > MOVE_TOL
    u = np.where(moving[..., None], step / np.where(moving, length, 1.0)[..., None], 0.0)
    best = None
    for k in (slice(0, n), slice(1, n + 1)):
        out = _use_of(s.points[k, :, :2], s.forces[k], moving, u, mu)
        best = out if best is None else tuple(np.where(out[0] > best[0], o, b) for o, b in zip(out, best))
    loaded = moving & (s.forces[:-1] > 0.0) | moving & (s.forces[1:] > 0.0)
    travel = np.where(loaded, length, 0.0).max(axis=-1)
    return FrictionUse(*best, travel)


def _friction_kernel():
    """:mod:`~snake_head_planner.judge.friction_kernel` where it can run here, else None (imported on first use)."""
    return compiled_kernels.kernel_module("friction", "snake_head_planner.judge.friction_kernel", warm_friction_kernel)


def warm_friction_kernel() -> None:
    """Compile or load the friction kernels now (``compile_kernels``)."""
    from snake_head_planner.judge import friction_kernel

    pts = np.zeros((2, 4, 3))
    pts[:, :, :2] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    pts[1, 0, 0] = 0.1
    forces = friction_kernel.pressure(pts, np.ones(4), np.full((2, 2), 0.5), 9.81, 1e-3, 0.0, 8, 1e-12)
    friction_kernel.interval_use(pts, forces, 0.5, 1e-7)


def slip_travel(use: FrictionUse, line: float = 1.0) -> FloatArray:
    """(T-1,) m: how far the motion may slide the base by each interval's end, by the model:
    the sliding corners' travel summed over the intervals whose friction use exceeds ``line``
    (there the base gives instead of the dragged links; the base's own slide is of that order).
    A pivoting link dragging its edge 0.1 mm is a slip of 0.1 mm, not of the whole motion."""
    return np.cumsum(np.where(use.use > line, use.travel, 0.0))


def _use_of(p: FloatArray, N: FloatArray, moving: FloatArray, u: FloatArray, mu: float) -> tuple:  # noqa: N803
    """(use, |F|, |M|, F_max, M_max, sliding load) per interval for points p (K, C, 2), normal
    forces N (K, C), sliding mask and unit directions u (K, C, 2)."""
    hold = np.where(moving, 0.0, N)
    slide = np.where(moving, N, 0.0)
    f_max = mu * hold.sum(-1)
    safe = np.where(f_max > 0.0, hold.sum(-1), 1.0)
    c0 = (hold[..., None] * p).sum(-2) / safe[..., None]
    r = p - c0[:, None, :]
    m_max = mu * (hold * np.linalg.norm(r, axis=-1)).sum(-1)
    f = mu * slide[..., None] * u  # (K, C, 2) the drag the resisting part must cancel
    force = np.linalg.norm(f.sum(-2), axis=-1)
    moment = np.abs((r[..., 0] * f[..., 1] - r[..., 1] * f[..., 0]).sum(-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        use = np.hypot(np.where(force > 0, force / f_max, 0.0), np.where(moment > 0, moment / m_max, 0.0))
    use = np.where(slide.sum(-1) > 0.0, np.nan_to_num(use, nan=np.inf, posinf=np.inf), 0.0)
    return use, force, moment, f_max, m_max, slide.sum(-1)
