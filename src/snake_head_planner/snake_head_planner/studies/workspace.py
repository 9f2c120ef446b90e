"""The workspace study of Sec. 3.1.2: which head poses the Bézier method can reach, validly.

``n0`` goal points fill the hemisphere of radius r0 (the upper part's length) above the
ground, centred at P0 (the base arc's end); each gets ``n1`` end tangents, the unit vectors to
points spread evenly on a sphere of radius r1 around it. Every (point, tangent) pair is one
curve, solved (Eqs. 11, 12, 15, 16) and discretized by curvature–torsion (Eqs. 8–10) in
batches (:mod:`~snake_head_planner.discretize.batch_backbone`), then checked:

* ``paper`` — the paper's three conditions exactly: (a) no self-collision of the link boxes,
  (b) the centre of mass (Eq. 26) inside the support polygon of Eq. (25), the hull of the
  tail point and the base joints only (the base is the same for every curve: one polygon),
  (c) no upper-part link centroid below the ground, i.e. below the centre-line plane of a
  link lying on it (z = ground surface + half the module height = 0);
* ``full`` — what the planner accepts (the judge, :mod:`~snake_head_planner.judge.kernel`): joint limits, no
  self-collision, no upper link box below the ground surface, and the centre of mass inside
  this project's support polygon (``stability.support_polygon``: base joints plus every upper
  joint still lying on the ground).

Curve c has grid point ``c // n1`` and tangent ``c % n1``: everything is a pure function of
(robot, n0, n1, indices), so chunks can run anywhere and be merged in any order.
World frame, metres; angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_head_planner.curves.backbone import base_arc
from snake_head_planner.discretize import batch_backbone as bb
from snake_head_planner.judge import kernel as judge
from snake_head_planner.judge.collision import SelfCollisionModel
from snake_head_planner.judge.stability import centre_of_mass, signed_margin, support_margins_many
from snake_head_planner.judge.validity import link_ground_clearance
from snake_head_planner.model.kinematics import chain_points_from_frames, link_centres
from snake_head_planner.model.primitives import hull_indices
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import CONTACT_TOL
from snake_head_planner.model.types import FloatArray

N0_PAPER = 15_708  # grid points in the hemisphere (Sec. 3.1.2)
N1_PAPER = 20  # tangent directions per grid point
R1_PAPER = 0.01  # m, radius of the direction sphere around each grid point
CONDITIONS = ("paper", "full")
# generalised golden ratio of Roberts' R3 sequence: the real root of x^4 = x + 1
_R3_PHI = 1.2207440846057596


def hemisphere_grid(n0: int, radius: float, centre: FloatArray) -> FloatArray:
    """(n0, 3) points evenly filling the upper hemisphere ``|p − centre| ≤ radius, z ≥ centre_z``.

    "Evenly" here: the low-discrepancy R3 (Kronecker) sequence ``u_i = frac(0.5 + i α)``,
    ``α = (1/φ, 1/φ², 1/φ³)``, mapped by the volume-preserving map ``r = radius u1^(1/3)``,
    ``cos θ = u2`` (uniform in [0, 1): the upper half), ``ψ = 2π u3``. Any sub-box of the
    hemisphere holds a share of the points close to its share of the volume, for every n0.
    """
    if n0 < 1:
        raise ValueError(f"n0 must be a positive number of grid points, got {n0}")
    alpha = 1.0 / _R3_PHI ** np.arange(1, 4)
    u = np.mod(0.5 + np.arange(n0)[:, None] * alpha, 1.0)
    r = radius * np.cbrt(u[:, 0])
    cos_t = u[:, 1]
    sin_t = np.sqrt(1.0 - cos_t**2)
    psi = 2.0 * math.pi * u[:, 2]
    offsets = np.stack((sin_t * np.cos(psi), sin_t * np.sin(psi), cos_t), axis=1) * r[:, None]
    return np.asarray(centre, dtype=float) + offsets


def sphere_directions(n1: int) -> FloatArray:
    """(n1, 3) unit vectors from a sphere's centre to n1 points spread evenly on it
    (Fibonacci lattice: z_j = 1 − (2j + 1)/n1, longitude j × the golden angle)."""
    if n1 < 1:
        raise ValueError(f"n1 must be a positive number of directions, got {n1}")
    j = np.arange(n1)
    z = 1.0 - (2.0 * j + 1.0) / n1
    lon = j * math.pi * (3.0 - math.sqrt(5.0))
    rho = np.sqrt(1.0 - z**2)
    return np.stack((rho * np.cos(lon), rho * np.sin(lon), z), axis=1)


def curve_goals(robot: Robot, n0: int, n1: int, indices: FloatArray,
                centre: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
    """Goal points (N, 3) and unit tangents (N, 3) of curves ``indices`` (N,) of an (n0, n1)
    study; ``centre`` (3,) m of the hemisphere, default P0 (the base arc's end)."""
    indices = np.asarray(indices, dtype=np.int64)
    if indices.size and (indices.min() < 0 or indices.max() >= n0 * n1):
        raise ValueError(f"curve indices must be in [0, {n0 * n1}), got {indices.min()}..{indices.max()}")
    p0 = base_arc(robot).end if centre is None else np.asarray(centre, dtype=float)
    grid = hemisphere_grid(n0, robot.upper_length, p0)
    dirs = sphere_directions(n1)
    # a point on the r1 sphere minus its centre, over r1: the unit direction itself
    return grid[indices // n1], dirs[indices % n1]


_SHARED_BASE_TOL = 1e-12  # m: base joints of a batch that agree this well are one base


def base_support_polygon(robot: Robot, frames: FloatArray) -> FloatArray:
    """(K, 2) the support polygon of Eq. (25): hull (CCW) of the tail point and the base joints
    of the chains (N, 17, 4, 4) — one base for the whole batch (the base arc's discretization
    does not depend on the goal), checked; m."""
    pts = frames[:, : robot.n_base_links + 1, :2, 3]  # link origins: the tail point, joints 1..n_base
    spread = float(np.abs(pts - pts[:1]).max()) if pts.shape[0] else 0.0
    if spread > _SHARED_BASE_TOL:
        raise ValueError(f"the batch's base joints differ by {spread:.3g} m; the shared Eq. (25) polygon needs one base")
    base = pts[0]
    return base[hull_indices(base)]


@dataclass(frozen=True)
class CurveChecks:
    """Per-curve validity flags and numbers of a batch (arrays of shape (N,))."""

    self_collision_free: FloatArray
    com_in_base_polygon: FloatArray  # paper (b)
    centroids_above_ground: FloatArray  # paper (c)
    limits_ok: FloatArray
    boxes_above_ground: FloatArray
    stable: FloatArray  # CoM inside stability.support_polygon
    base_margin: FloatArray  # m, CoM to the Eq. (25) polygon
    margin: FloatArray  # m, CoM to the project's polygon

    @property
    def valid_paper(self) -> FloatArray:
        return self.self_collision_free & self.com_in_base_polygon & self.centroids_above_ground

    @property
    def valid_full(self) -> FloatArray:
        return self.self_collision_free & self.limits_ok & self.boxes_above_ground & self.stable


def check_curves(robot: Robot, q: FloatArray, frames: FloatArray, model: SelfCollisionModel) -> CurveChecks:
    """Both condition sets for configurations q (N, 16) with link frames (N, 17, 4, 4).

    Self-collision, the only costly check, runs only on configurations that pass every cheap
    check of at least one set, and there a numpy bound clears most of them: link boxes fit in
    cylinders of radius ρ around their axes, so axes farther apart than 2ρ cannot touch;
    ``SelfCollisionModel.min_distances`` (FCL) sees only the rest.
    """
    nb = robot.n_base_links
    n = q.shape[0]
    com = centre_of_mass(robot, frames)
    base_margin = signed_margin(base_support_polygon(robot, frames), com[:, :2])
    centre_plane = robot.ground_z + 0.5 * robot.section[1]  # the centre line of a link lying flat
    centroids_ok = judge.ground_ok(link_centres(robot, frames)[:, nb:, 2].min(axis=1) - centre_plane)
    limits_ok = judge.limits_ok(robot.limit_violation(q).max(axis=1))
    boxes_ok = judge.ground_ok(link_ground_clearance(robot, frames)[:, nb:].min(axis=1))
    base_ok = judge.support_ok(base_margin)
    paper_cheap = base_ok & centroids_ok
    margin = np.full(n, np.nan)
    pre_full = limits_ok & boxes_ok
    if np.any(pre_full):
        margin[pre_full] = support_margins_many(robot, frames[pre_full], com[pre_full, None, :2])[:, 0]
    stable = np.where(np.isnan(margin), False, judge.support_ok(margin))
    candidates = np.flatnonzero(paper_cheap | (pre_full & stable))
    free = np.zeros(n, bool)
    if candidates.size:
        axis = model.axis_distances(frames[candidates]).min(axis=1)
        rho = robot.box_radius
        clear = axis > 2.0 * rho + CONTACT_TOL
        free[candidates[clear]] = True
        near = candidates[~clear]
        if near.size:
            free[near] = model.collision_free(frames[near])
    return CurveChecks(free, base_ok, centroids_ok, limits_ok, boxes_ok, stable, base_margin, margin)


# Columns of a workspace chunk: name -> (dtype, per-curve width; 1 = scalar)
COLUMNS = {
    "curve": (np.int64, 1), "grid_index": (np.int64, 1), "direction_index": (np.int64, 1),
    "goal": (np.float64, 3), "tangent": (np.float64, 3), "status": (np.int8, 1), "lam": (np.float64, 1),
    "head": (np.float64, 3), "enm": (np.float64, 1), "local_energy": (np.float64, 17),
    "self_collision_free": (np.bool_, 1), "com_in_base_polygon": (np.bool_, 1),
    "centroids_above_ground": (np.bool_, 1), "limits_ok": (np.bool_, 1), "boxes_above_ground": (np.bool_, 1),
    "stable": (np.bool_, 1), "base_margin": (np.float64, 1), "margin": (np.float64, 1),
    "valid_paper": (np.bool_, 1), "valid_full": (np.bool_, 1),
}


def empty_columns(n: int) -> dict:
    """:data:`COLUMNS` arrays for n curves: NaN numbers, False flags, zero integers."""
    out = {}
    for name, (dtype, width) in COLUMNS.items():
        shape = (n,) if width == 1 else (n, width)
        out[name] = np.full(shape, np.nan) if dtype is np.float64 else np.zeros(shape, dtype)
    return out


def workspace_chunk(robot: Robot, n0: int, n1: int, indices: FloatArray, k: float | None = None,
                    centre: FloatArray | None = None, model: SelfCollisionModel | None = None) -> dict:
    """Solve, discretize and check curves ``indices`` of an (n0, n1) study: a dict of the
    :data:`COLUMNS` arrays (unsolved curves: NaN numbers, False flags, status ≠ 0).

    ``model``: the caller's self-collision model of ``robot`` (its FCL objects are moved by
    every query, so one per thread; a new one when None)."""
    indices = np.asarray(indices, dtype=np.int64)
    n = indices.size
    goals, tangents = curve_goals(robot, n0, n1, indices, centre)
    lam, status = bb.solve_lambdas(robot, goals, tangents, k=k)
    out = empty_columns(n)
    out.update(curve=indices, grid_index=indices // n1, direction_index=indices % n1, goal=goals,
               tangent=tangents, status=status, lam=lam)
    ok = np.flatnonzero(status == bb.SOLVED)
    if ok.size == 0:
        return out
    ctrl = bb.upper_control_points(robot, goals[ok], tangents[ok], lam[ok])
    disc = bb.discretize_batch(robot, ctrl)
    checks = check_curves(robot, disc.q, disc.frames, SelfCollisionModel(robot) if model is None else model)
    out["head"][ok] = chain_points_from_frames(robot, disc.frames)[:, -1]
    out["enm"][ok] = disc.error
    out["local_energy"][ok] = disc.local_energy
    for name in ("self_collision_free", "com_in_base_polygon", "centroids_above_ground", "limits_ok",
                 "boxes_above_ground", "stable", "base_margin", "margin", "valid_paper", "valid_full"):
        out[name][ok] = getattr(checks, name)
    return out


def hull_volume(points: FloatArray) -> float:
    """Volume of the convex hull of (N, 3) points, m³ (0 for fewer than 4 or coplanar points)."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points, dtype=float)
    if pts.shape[0] < 4:
        return 0.0
    try:
        return float(ConvexHull(pts).volume)
    except QhullError:
        return 0.0


def workspace_task(robot_text: str, n0: int, n1: int, lo: int, hi: int, centre: tuple | None = None) -> dict:
    """A runner chunk: :func:`workspace_chunk` of curves ``lo .. hi − 1`` (studies_runner)."""
    from snake_head_planner.studies.studies_runner import collision_model_of, robot_of

    return workspace_chunk(robot_of(robot_text), n0, n1, np.arange(lo, hi), centre=centre,
                           model=collision_model_of(robot_text))
