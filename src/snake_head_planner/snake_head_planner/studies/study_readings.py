"""The two readings of the paper's Section 3 modified method, and what bounds Eq. (17).

``default`` is the planner's modified discretization as it runs (``ModifiedOptions()``): the
windows of Eq. (24), the last one also pulling the head tip onto the goal (weight 5) and the
head link along r_a (weight 1), then one global refit of every optimised link — the parts
``modified.py`` calls "beyond the paper". ``paper`` is Eq. (24) alone: the windows of m0 links
fitting their end points onto the curve at ordered knots within the joint limits, no head
terms, no global refit. Both keep the paper's energy gate (Sec. 2.3.2) and report E_nm both as
Eq. (17) (normalised by the chain length L) and with L replaced by s(t_m), the arc length to
the last knot (Sec. 2.3.2, ``ModifiedResult.error_stm``).
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.curves import bezier
from snake_head_planner.discretize.modified import ModifiedOptions
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray

READINGS = ("default", "paper")
_BOUND_NODES = 64  # Gauss–Legendre nodes a base link: the base gap is smooth, 1e-15 relative


def modified_options(reading: str, energy_threshold: float = ModifiedOptions.energy_threshold) -> ModifiedOptions:
    """The ModifiedOptions of a reading at threshold E_t (1/m)."""
    if reading == "default":
        return ModifiedOptions(energy_threshold=energy_threshold)
    if reading == "paper":
        return ModifiedOptions(energy_threshold=energy_threshold, head_position_weight=0.0,
                               head_tangent_weight=0.0, global_refine=False, head_constraint=False)
    raise ValueError(f"reading must be one of {', '.join(READINGS)}, got {reading!r}")


def base_gap_integral(robot: Robot, base_frames: FloatArray, arc) -> float:
    """``∫_0^{L_b} ||C(s) − C_d(s)|| ds`` over the base links (m²): the base arc ``arc``
    (``backbone.BaseArc``) against the chain's links 1..n_b of ``base_frames`` (≥ n_b, 4, 4)."""
    x, w = bezier.gauss_legendre(_BOUND_NODES)
    nb = robot.n_base_links
    lengths = robot.link_lengths[:nb]
    u = x[None, :] * lengths[:, None]  # (nb, n) arc length inside each link
    s = robot.joint_arclengths[:nb, None] + u
    chain = base_frames[:nb, None, :3, 3] + u[..., None] * base_frames[:nb, None, :3, 0]
    gap = np.linalg.norm(arc.point_at_arclength(s.ravel()).reshape(chain.shape) - chain, axis=-1)
    return float(np.sum(lengths[:, None] * w * gap))


def enm_bound_eq17(robot: Robot, base_frames: FloatArray, arc) -> float:
    """An upper bound of Eq. (17) over every upper curve and every upper chain of this robot.

    Both the curve and the chain are parameterised by arc length with unit speed from the same
    base: at s = L_b the curve is at P0 (the arc's end) and the chain at J_nb (the end of its
    last base link). For u = s − L_b in [0, L_u] each has moved at most u, so
    ``||C(s) − C_d(s)|| ≤ ||C(s) − P0|| + ||P0 − J_nb|| + ||J_nb − C_d(s)|| ≤ 2u + ||J_nb − P0||``.
    Integrating over the upper part and adding the base's fixed gap:

        E_nm ≤ (∫_base ||C − C_d|| ds + L_u² + L_u ||J_nb − P0||) / L²

    whatever the goal, the tangent, the joint angles of links n_b+1.. (curvature–torsion or
    either modified fit: both keep the base links). With L_u = 0.738 m and L = 1.384 m the
    L_u² / L² term alone is 0.2844.
    """
    j_nb = base_frames[robot.n_base_links, :3, 3]
    lu, length = robot.upper_length, robot.total_length
    gap = base_gap_integral(robot, base_frames, arc)
    return float((gap + lu**2 + lu * np.linalg.norm(j_nb - arc.end)) / length**2)
