"""The predefined spiral curve baseline of Sec. 3.1.1 (Zhang et al.; Eqs. 43–46, Fig. 13, 16b).

The curve, in the paper's units (millimetres for lengths; t is a length on the line and an
angle in radians on the spirals), is a straight line (Eq. 43, t ∈ [0, t̂1]), a planar spiral
(Eq. 44, t ∈ [t̂1, t̂2]) and a spatial spiral rising at c per radian (Eq. 45, t ∈ [t̂2, t̂3]):
``x = a b (t̂3 − t) sin(t + φ0)``, ``y = a (t̂3 − t) cos(t + φ0)``, ``z = c (t − t̂2)``.

Head raising: the robot slides along the curve, tail first, like a train on its track. State 1:
the whole robot on the ground, its head at the start of the spatial spiral (t̂2); state 2: the
base on the planar spiral (tail at t̂1), the upper part on the spatial spiral. At each state in
between the robot's stretch of the curve is discretized by the same curvature–torsion method
(Eqs. 8–10; the two kinks of the piecewise curve, line→planar and planar→spatial, turn the link
they fall in by their angle) and the head tip is taken from the chain's forward kinematics:
the head trajectory of Fig. 16b, whose convex hull is the method's workspace.

Readings of the printed parameters (t₁ = 1552, t₂ = 1555.1, t₃ = 1567.7): Eq. (46) gives
t̂2 − t̂1 = φ_base = π and t̂3 − t̂1 = 2 n_c π = 5π, which the printed t₂, t₃ are, rounded; but
t̂1 = Σ l_i (mm) is 1384 for this robot's 17 links, not 1552. With b = 1 the spirals are
rotationally symmetric about z, so t̂1 only turns the spiral and sets the line's length: the
head trajectory's shape depends on t̂2 − t̂1 and t̂3 − t̂1 only. :func:`spiral_readings` gives
the three readings ("printed", "eq46_t1_printed", "eq46_t1_robot").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_head_planner.curves import bezier, frenet as geometry
from snake_head_planner.discretize.discretization import (
    BackboneSamples,
    discretization_error,
    joint_angles_from_link_rotations,
    link_rotations,
)
from snake_head_planner.model.kinematics import chain_points_from_frames, link_frames
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray

MM = 1e-3  # m per unit of the paper's spiral equations
_TABLE_STEPS = 20_000  # arc-length table steps per spiral segment (0.03 mm each)
N_STATES = 200  # robot placements from state 1 to state 2


@dataclass(frozen=True)
class SpiralParams:
    """Eqs. (43)–(46): a, b (−), c (mm/rad), φ0 (rad), t̂1 (mm), t̂2, t̂3 (rad)."""

    a: float = 14.7
    b: float = 1.0
    c: float = 48.5
    phi0: float = 1.6022
    t1: float = 1552.0
    t2: float = 1555.1
    t3: float = 1567.7


def spiral_readings(robot: Robot, phi_base: float = math.pi, n_c: float = 2.5) -> dict[str, SpiralParams]:
    """The printed parameters, and Eq. (46) applied to t̂1 = 1552 or to t̂1 = Σ l_i (mm)."""
    total_mm = robot.total_length / MM
    return {
        "printed": SpiralParams(),
        "eq46_t1_printed": SpiralParams(t1=1552.0, t2=1552.0 + phi_base, t3=1552.0 + 2 * n_c * math.pi),
        "eq46_t1_robot": SpiralParams(t1=total_mm, t2=total_mm + phi_base, t3=total_mm + 2 * n_c * math.pi),
    }


def _spiral_derivatives(p: SpiralParams, t: FloatArray, spatial: bool) -> list[FloatArray]:
    """[C, C', C'', C'''] (N, 3) of Eq. (44) or (45) at t (N,), paper units."""
    u, th = p.t3 - t, t + p.phi0
    s, c = np.sin(th), np.cos(th)
    ab, a = p.a * p.b, p.a
    z = np.zeros_like(t)
    pos = np.stack((ab * u * s, a * u * c, p.c * (t - p.t2) if spatial else z), axis=1)
    d1 = np.stack((ab * (u * c - s), a * (-c - u * s), np.full_like(t, p.c) if spatial else z), axis=1)
    d2 = np.stack((ab * (-2 * c - u * s), a * (2 * s - u * c), z), axis=1)
    d3 = np.stack((ab * (3 * s - u * c), a * (3 * c + u * s), z), axis=1)
    return [pos, d1, d2, d3]


def curve_derivatives(p: SpiralParams, t: FloatArray) -> list[FloatArray]:
    """[C, C', C'', C'''] (N, 3) of the whole piecewise curve at t (N,), metres per unit t."""
    t = np.asarray(t, dtype=float)
    out = [np.empty((t.size, 3)) for _ in range(4)]
    line, planar, spatial = t < p.t1, (t >= p.t1) & (t < p.t2), t >= p.t2
    start = _spiral_derivatives(p, np.array([p.t1]), False)[0][0]
    out[0][line] = start + np.stack((np.zeros(line.sum()), p.t1 - t[line], np.zeros(line.sum())), axis=1)
    out[1][line] = [0.0, -1.0, 0.0]
    out[2][line] = 0.0
    out[3][line] = 0.0
    for mask, is_spatial in ((planar, False), (spatial, True)):
        for k, d in enumerate(_spiral_derivatives(p, t[mask], is_spatial)):
            out[k][mask] = d
    return [d * MM for d in out]


@dataclass(frozen=True)
class ArcTable:
    """t ↔ arc length s (m, from the line's start) on a fine table of the piecewise curve."""

    t: FloatArray
    s: FloatArray
    s_planar: tuple[float, float]  # arc lengths of t̂1 and t̂2

    def t_at(self, s: FloatArray) -> FloatArray:
        return np.interp(s, self.s, self.t)


def arc_table(p: SpiralParams) -> ArcTable:
    """Arc length of the curve at a fine grid of t (8-node Gauss–Legendre per step)."""
    x, w = bezier.gauss_legendre(8)
    pieces = [np.array([0.0, p.t1])]
    pieces += [np.linspace(p.t1, p.t2, _TABLE_STEPS + 1)[1:], np.linspace(p.t2, p.t3, _TABLE_STEPS + 1)[1:]]
    grid = np.concatenate(pieces)
    lo, hi = grid[:-1], grid[1:]
    nodes = lo[:, None] + (hi - lo)[:, None] * x
    speed = np.linalg.norm(curve_derivatives(p, nodes.ravel())[1], axis=1).reshape(nodes.shape)
    s = np.concatenate(([0.0], np.cumsum((speed @ w) * (hi - lo))))
    return ArcTable(t=grid, s=s, s_planar=(float(s[1]), float(s[1 + _TABLE_STEPS])))


def kinks(p: SpiralParams) -> dict[str, float]:
    """Tangent angle (deg) at the two joins of the piecewise curve (0 would be G¹)."""
    eps = 1e-9
    out = {}
    for name, t0 in (("line_to_planar", p.t1), ("planar_to_spatial", p.t2)):
        d = curve_derivatives(p, np.array([t0 - eps, t0 + eps]))[1]
        u = d / np.linalg.norm(d, axis=1, keepdims=True)
        out[name] = math.degrees(math.acos(float(np.clip(u[0] @ u[1], -1.0, 1.0))))
    return out


def discretize_window(robot: Robot, p: SpiralParams, table: ArcTable, s_tail: float, nodes: int = 8):
    """Curvature–torsion discretization (Eqs. 8–10) of the curve stretch [s_tail, s_tail + L].

    Returns (link frames (17, 4, 4), E_nm of Eq. 17). The tail link lies along the tangent at
    s_1 (as the project's base arc does); kinks inside a link turn it by their angle about
    T⁻ × T⁺.
    """
    x, w = bezier.gauss_legendre(nodes)
    s_joint = robot.joint_arclengths
    lengths = np.diff(s_joint)
    s_rel = s_joint[:-1, None] + lengths[:, None] * x  # (17, n) from the tail
    t = table.t_at(s_tail + s_rel.ravel())
    d0, d1, d2, d3 = curve_derivatives(p, t)
    tan = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
    yaw = geometry.rotation_minimizing_frames(d0, tan, np.array([0.0, 0.0, 1.0]))
    kv, ka, ta = geometry.invariants(d1, d2, d3)
    shape = s_rel.shape
    samples = BackboneSamples(s=s_rel, weights=lengths[:, None] * w, points=d0.reshape(shape + (3,)),
                              tangents=tan.reshape(shape + (3,)), curvature_vectors=kv.reshape(shape + (3,)),
                              kappa=ka.reshape(shape), tau=ta.reshape(shape), yaw_axes=yaw.reshape(shape + (3,)),
                              knot_parameters=np.empty(0))
    rotation = link_rotations(samples)
    for s_kink in table.s_planar:  # the kinks: a turn concentrated at one arc length
        rel = s_kink - s_tail
        if 0.0 < rel < robot.total_length:
            link = int(np.searchsorted(s_joint, rel, side="right") - 1)
            tk = curve_derivatives(p, table.t_at(np.array([s_kink - 1e-9, s_kink + 1e-9])))[1]
            tk = tk / np.linalg.norm(tk, axis=1, keepdims=True)
            axis = geometry.cross(tk[0], tk[1])
            angle = math.atan2(float(np.linalg.norm(axis)), float(tk[0] @ tk[1]))
            if angle > 0:
                rv = axis / np.linalg.norm(axis) * angle
                z_ax = yaw[link * nodes]
                z_ax = z_ax - (z_ax @ tk[0]) * tk[0]
                z_ax /= np.linalg.norm(z_ax)
                rotation[link] += [rv @ tk[0], rv @ geometry.cross(z_ax, tk[0]), rv @ z_ax]
    q = joint_angles_from_link_rotations(robot, rotation)
    # tail frame: at the tail point, x along the tangent at s_1, z the carried yaw axis there
    t_tail, t_s1 = table.t_at(np.array([s_tail, s_tail + s_joint[1]]))
    dd = curve_derivatives(p, np.array([t_tail, t_s1]))
    x_ax = dd[1][1] / np.linalg.norm(dd[1][1])
    z_ax = yaw[nodes - 1] - (yaw[nodes - 1] @ x_ax) * x_ax
    z_ax /= np.linalg.norm(z_ax)
    base = np.eye(4)
    base[:3, :3] = np.column_stack((x_ax, geometry.cross(z_ax, x_ax), z_ax))
    base[:3, 3] = dd[0][0]
    frames = link_frames(robot, q, base)
    return frames, discretization_error(robot, samples, frames)


def head_trajectory(robot: Robot, p: SpiralParams, n_states: int = N_STATES) -> dict:
    """Head tips of the discretized robot (n_states, 3) and on the curve itself, state 1 → 2."""
    table = arc_table(p)
    s1, s2 = table.s_planar
    length = robot.total_length
    tails = np.linspace(s2 - length, s1, n_states)  # state 1: head at t̂2; state 2: tail at t̂1
    if tails[0] < 0:
        raise ValueError(f"the line (Eq. 43) is {s1:.3f} m long, too short to hold the robot at state 1")
    heads, errors = np.empty((n_states, 3)), np.empty(n_states)
    for i, s_tail in enumerate(tails):
        frames, errors[i] = discretize_window(robot, p, table, float(s_tail))
        heads[i] = chain_points_from_frames(robot, frames)[-1]
    on_curve = curve_derivatives(p, table.t_at(tails + length))[0]
    return {"heads": heads, "on_curve": on_curve, "enm": errors, "table": table}


PAPER_HULL_VOLUME = 0.00023985  # m³, Sec. 3.1.3: the hull of Fig. 16b


def prefix_path_length_for_volume(points: FloatArray, volume: float) -> float | None:
    """Length (m) of the shortest prefix of the path ``points`` (N, 3) whose convex hull holds
    ``volume`` (m³), interpolated linearly between states; None if the whole path's is smaller.
    The hull of a prefix grows with it, so this is where the path would have to stop."""
    from snake_head_planner.studies.workspace import hull_volume

    length = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))))
    volumes = np.array([hull_volume(points[: k + 1]) for k in range(points.shape[0])])
    if volumes[-1] < volume:
        return None
    return float(np.interp(volume, np.maximum.accumulate(volumes), length))


def spiral_hulls(robot: Robot, p: SpiralParams | None = None, n_states: int = N_STATES) -> dict:
    """The spiral head path's hulls (m³): of the discretized chain's head tips and of the head
    on the curve itself, the on-curve path's length (m) and the length of its prefix whose hull
    is the paper's 0.00023985 m³ (printed parameters by default)."""
    from snake_head_planner.studies.workspace import hull_volume

    traj = head_trajectory(robot, SpiralParams() if p is None else p, n_states)
    on_curve = traj["on_curve"]
    return {"hull_volume": hull_volume(traj["heads"]), "hull_volume_on_curve": hull_volume(on_curve),
            "head_path_length_on_curve": float(np.linalg.norm(np.diff(on_curve, axis=0), axis=1).sum()),
            "path_length_for_paper_volume": prefix_path_length_for_volume(on_curve, PAPER_HULL_VOLUME),
            "paper_hull_volume": PAPER_HULL_VOLUME}


def run_spiral_study(robot_text: str, out, *, overwrite: bool = False, plots: bool = True,
                     n_states: int = N_STATES) -> dict:
    """The spiral baseline for every reading: hull volumes of the head trajectory (discretized
    chain and on the curve), planar length against the base length, kink angles; writes
    ``spiral.json``, ``spiral_heads.npz`` and ``fig16b_spiral_hull.png`` (printed reading)."""
    import json
    import time
    from pathlib import Path

    from snake_head_planner.studies.studies_runner import digest, prepare_out_dir, robot_of
    from snake_head_planner.studies.workspace import hull_volume

    start = time.perf_counter()
    out = Path(out)
    prepare_out_dir(out, {"study": "workspace", "method": "spiral", "robot": digest(robot_text),
                          "states": n_states, "version": 1}, overwrite)
    robot = robot_of(robot_text)
    readings, arrays = {}, {}
    for name, p in spiral_readings(robot).items():
        traj = head_trajectory(robot, p, n_states)
        s1, s2 = traj["table"].s_planar
        readings[name] = {
            "params": {"a": p.a, "b": p.b, "c": p.c, "phi0": p.phi0, "t1": p.t1, "t2": p.t2, "t3": p.t3},
            "line_length": s1, "planar_length": s2 - s1, "base_length": robot.base_length,
            "kinks_deg": kinks(p), "hull_volume": hull_volume(traj["heads"]),
            "hull_volume_on_curve": hull_volume(traj["on_curve"]),
            "head_path_length": float(np.linalg.norm(np.diff(traj["heads"], axis=0), axis=1).sum()),
            "head_path_length_on_curve": float(np.linalg.norm(np.diff(traj["on_curve"], axis=0), axis=1).sum()),
            "path_length_for_paper_volume": prefix_path_length_for_volume(traj["on_curve"], PAPER_HULL_VOLUME),
            "head_rise": float(traj["heads"][:, 2].max() - traj["heads"][:, 2].min()),
            "enm_median": float(np.median(traj["enm"])), "enm_max": float(traj["enm"].max()),
        }
        arrays[f"{name}_heads"], arrays[f"{name}_on_curve"] = traj["heads"], traj["on_curve"]
    np.savez(out / "spiral_heads.npz", **arrays)
    summary = {"method": "spiral", "states": n_states, "readings": readings,
               "hull_volume": readings["printed"]["hull_volume"], "paper_hull_volume": PAPER_HULL_VOLUME}
    if plots:
        from snake_head_planner.studies.study_plots import plot_hull

        png = out / "fig16b_spiral_hull.png"
        plot_hull(arrays["printed_heads"], png, f"Fig. 16b: hull of the spiral method's head trajectory, "
                  f"{summary['hull_volume']:.3g} m³", curve=arrays["printed_heads"])
        summary["plots"] = [str(png)]
    summary["seconds"] = time.perf_counter() - start
    (out / "spiral.json").write_text(json.dumps(summary, indent=1))
    return summary
