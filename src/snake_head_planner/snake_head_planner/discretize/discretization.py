"""Curvature–torsion discretization of the backbone into joint angles (Eqs. 8–10), the
discretization error E_nm (Eq. 17) and the local energies (Eq. 23, integrated adaptively by
``energy.link_energies``).

Convention (SPEC §2, fitted to the paper's Section 4.2 base points): joint i takes its
curvature component integrated over the two links around it, ``[s_{i−1}, s_{i+1}]``; link 1
lies along the curve tangent at ``s_1``.

Phase (Eqs. 8–9). The paper projects the curvature on the joint axes with the phase
``φ(s) = φ0 + ∫ τ ds`` between the Frenet binormal and the yaw axis. That is the angle of the
curvature vector ``κB`` in a frame that does not twist about the tangent — a
rotation-minimizing (Bishop) frame. We carry that frame along the curve by double reflection
and project ``κB`` on its axes directly: identical to Eq. (9) wherever κ > 0, and still defined
where κ → 0 (Frenet frame undefined, τ spiking) and through inflections, where the Frenet
binormal flips by π and Eq. (9) with κ ≥ 0 would turn the joints the wrong way. φ0 is 0: the
yaw axis is the base arc's normal, so the planar base arc bends the yaw joints only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from snake_head_planner.curves import bezier, energy, frenet as geometry
from snake_head_planner.curves.backbone import Backbone, base_arc
from snake_head_planner.model import compiled as compiled_kernels
from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray, JointVector

# Gauss–Legendre nodes per link for the integrals along the backbone (curvature components,
# E_nm). 8 nodes keep them and the Bishop frame accurate to < 1e-6 rad. Not the local energies:
# τ² peaks too sharply for any fixed rule (energy.py).
NODES_PER_LINK = 8
# arc lengths may overshoot the solved curve by the arc-length root tolerance
_S_OVERSHOOT = 1e-8  # m


@dataclass(frozen=True)
class BackboneSamples:
    """The backbone sampled at Gauss–Legendre nodes of every link's arc-length interval.

    Shapes: ``(17, n)`` for scalars, ``(17, n, 3)`` for vectors; link i (0-based) spans
    ``[s_i, s_{i+1}]`` of ``Robot.joint_arclengths``.
    """

    s: FloatArray  # m from the tail point
    weights: FloatArray  # m, quadrature weights (ds)
    points: FloatArray  # world, m
    tangents: FloatArray  # unit
    curvature_vectors: FloatArray  # κ B, 1/m
    kappa: FloatArray  # 1/m, Eq. (21)
    tau: FloatArray  # 1/m, Eq. (22) (0 where κ < geometry.KAPPA_MIN)
    yaw_axes: FloatArray  # unit, rotation-minimizing frame's "z" (the yaw axis), ⊥ tangent
    knot_parameters: FloatArray  # (n_upper + 1,) Bézier t at the joints s_8 .. s_17


def sample_backbone(robot: Robot, backbone: Backbone, nodes: int = NODES_PER_LINK, *,
                    compiled: bool = True) -> BackboneSamples:
    """Sample ``backbone`` per link at ``nodes`` Gauss–Legendre nodes (see BackboneSamples).
    The upper curve's samples in one pass of :mod:`~snake_head_planner.curves.sample_kernel`
    where numba builds it (``compiled=False``: the numpy code below, its reference)."""
    arc = backbone.arc
    s_joint = robot.joint_arclengths
    nb = robot.n_base_links
    x, w = bezier.gauss_legendre(nodes)
    lengths = np.diff(s_joint)
    s = s_joint[:-1, None] + lengths[:, None] * x
    weights = lengths[:, None] * w

    n_links = robot.n_links
    points = np.empty((n_links, nodes, 3))
    tangents = np.empty_like(points)
    kvec = np.empty_like(points)
    kappa = np.empty((n_links, nodes))
    tau = np.zeros_like(kappa)
    yaw = np.empty_like(points)

    # base part: the arc, in closed form
    points[:nb] = arc.point_at_arclength(s[:nb])
    tangents[:nb] = arc.tangent_at_arclength(s[:nb])
    kvec[:nb] = arc.curvature_vector
    kappa[:nb] = arc.curvature
    yaw[:nb] = arc.normal

    # upper part: Bézier, sampled at the parameters of the arc lengths (knots interleaved so
    # the Bishop frame is carried through every node in order)
    ctrl = backbone.control_points
    s_up = np.concatenate((s_joint[nb:, None], np.pad(s[nb:], ((0, 1), (0, 0)), constant_values=np.nan)), axis=1)
    s_up = s_up.ravel()[:-nodes] - arc.length  # knot, its link's nodes, next knot, ..., last knot
    s_up = np.minimum(s_up, backbone.upper.length + _S_OVERSHOOT)
    t_up = bezier.parameters_at_arclength(ctrl, np.clip(s_up, 0.0, backbone.upper.length), compiled=compiled)
    node_idx = (np.arange(n_links - nb)[:, None] * (nodes + 1) + 1 + np.arange(nodes)).ravel()
    kernel = _sample_kernel() if compiled and ctrl.shape[0] >= 4 else None
    if kernel is not None:
        p = compiled_kernels.plain
        hodographs = [np.asarray(ctrl, dtype=float)]
        for _ in range(3):
            hodographs.append(bezier.hodograph(hodographs[-1]))
        args = [a for c in hodographs for a in (p(c), p(bezier.binomial_coefficients(c.shape[0] - 1)))]
        d0, tan_up, kv, ka, ta, yaw_up = kernel.upper_samples(*args, p(t_up), p(arc.normal), geometry.KAPPA_MIN)
        kv, ka, ta = kv[node_idx], ka[node_idx], ta[node_idx]
    else:
        d0, d1, d2, d3 = bezier.derivatives(ctrl, t_up, order=3)
        tan_up = d1 / np.linalg.norm(d1, axis=-1, keepdims=True)
        r0 = arc.normal - np.dot(arc.normal, tan_up[0]) * tan_up[0]
        yaw_up = geometry.rotation_minimizing_frames(d0, tan_up, r0 / np.linalg.norm(r0), compiled=compiled)
        kv, ka, ta = geometry.invariants(d1[node_idx], d2[node_idx], d3[node_idx])
    up = slice(nb, n_links)
    shape = (n_links - nb, nodes)
    points[up] = d0[node_idx].reshape(shape + (3,))
    tangents[up] = tan_up[node_idx].reshape(shape + (3,))
    kvec[up] = kv.reshape(shape + (3,))
    kappa[up] = ka.reshape(shape)
    tau[up] = ta.reshape(shape)
    yaw[up] = yaw_up[node_idx].reshape(shape + (3,))
    knots = t_up[:: nodes + 1]
    return BackboneSamples(s, weights, points, tangents, kvec, kappa, tau, yaw, knots)


def _sample_kernel():
    """:mod:`~snake_head_planner.curves.sample_kernel` where it can run here, else None (imported on first use)."""
    return compiled_kernels.kernel_module("upper samples", "snake_head_planner.curves.sample_kernel",
                                          warm_sample_kernel)


def warm_sample_kernel() -> None:
    """Compile (or load) the samples' kernel: a cubic at three parameters."""
    from snake_head_planner.curves import sample_kernel

    ctrl = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]])
    hodographs = [ctrl, bezier.hodograph(ctrl), bezier.hodograph(bezier.hodograph(ctrl))]
    hodographs.append(bezier.hodograph(hodographs[-1]))
    args = [a for c in hodographs for a in (c, np.array(bezier.binomial_coefficients(c.shape[0] - 1)))]
    sample_kernel.upper_samples(*args, np.array([0.0, 0.5, 1.0]), np.array([0.0, 0.0, 1.0]), geometry.KAPPA_MIN)


def joint_angles_from_link_rotations(robot: Robot, rotation: FloatArray) -> JointVector:
    """Joint angles from per-link integrated rotation vectors ``(17, 3)`` in link coordinates.

    Joint i (1-based) takes the component along its axis of links i and i+1: the integral of
    its curvature component over ``[s_{i−1}, s_{i+1}]`` (Eq. 10 with the SPEC §2 convention).
    """
    pair = rotation[:-1] + rotation[1:]  # (16, 3): links i and i+1
    return np.einsum("ij,ij->i", pair, robot.joint_axes)


def link_rotations(samples: BackboneSamples) -> FloatArray:
    """Per-link ``∫ κB ds`` in the curve's non-twisting link coordinates (x = T, y, z = yaw): (17, 3)."""
    y_axes = geometry.cross(samples.yaw_axes, samples.tangents)
    local = np.stack(
        (
            np.einsum("lnk,lnk->ln", samples.curvature_vectors, samples.tangents),
            np.einsum("lnk,lnk->ln", samples.curvature_vectors, y_axes),
            np.einsum("lnk,lnk->ln", samples.curvature_vectors, samples.yaw_axes),
        ),
        axis=-1,
    )
    return np.einsum("ln,lnk->lk", samples.weights, local)


def curvature_torsion_angles(robot: Robot, samples: BackboneSamples) -> JointVector:
    """The 16 joint angles of the curvature–torsion method (Eqs. 8–10), rad (not clamped)."""
    return joint_angles_from_link_rotations(robot, link_rotations(samples))


def local_energies(robot: Robot, backbone: Backbone, samples: BackboneSamples) -> FloatArray:
    """Local energy of each link's curve segment, Eq. (23): ``∫ (κ² + τ²) ds``, (17,) 1/m.

    Base links in closed form (the arc: κ constant, τ = 0), upper links between the knots of
    ``samples`` by adaptive Gauss–Kronrod to a relative 1e-10 (``energy.link_energies``)."""
    nb = robot.n_base_links
    out = np.empty(robot.n_links)
    out[:nb] = robot.link_lengths[:nb] * backbone.arc.curvature**2
    out[nb:] = energy.link_energies(backbone.control_points[None], samples.knot_parameters[None])[0][0]
    return out


def chain_points_at(robot: Robot, frames: FloatArray, s: FloatArray) -> FloatArray:
    """Points of the link chain at arc lengths ``s`` (17, n) inside each link: (17, n, 3)."""
    start = robot.joint_arclengths[:-1, None]
    origins = frames[:, None, :3, 3]
    axes = frames[:, None, :3, 0]
    return origins + (s - start)[..., None] * axes


def discretization_error(
    robot: Robot, samples: BackboneSamples, frames: FloatArray, length: float | None = None
) -> float:
    """E_nm of Eq. (17): ``∫_0^L ||C(s) − C_d(s)|| ds / L²`` (dimensionless per metre).

    Curve and chain are both parameterized by arc length from the tail point. ``length``
    replaces L by the paper's ``s(t_m)`` for the modified method (Sec. 2.3.2); the integral
    always runs over the whole chain.
    """
    gap = np.linalg.norm(samples.points - chain_points_at(robot, frames, samples.s), axis=-1)
    big_l = robot.total_length if length is None else float(length)
    return float(np.einsum("ln,ln->", samples.weights, gap) / big_l**2)


def rest_joint_positions(robot: Robot) -> JointVector:
    """The rest configuration: the base arc discretized, the upper part straight on the ground
    along the arc's end tangent (``config/robot.yaml`` ``rest_joint_positions`` if given)."""
    if robot.rest_positions is not None:
        return np.array(robot.rest_positions, dtype=float)
    arc = base_arc(robot)
    rotation = np.zeros((robot.n_links, 3))
    # on the arc κB = σκ n and n is the yaw axis (link z)
    rotation[: robot.n_base_links, 2] = arc.turn_sign * arc.curvature * robot.link_lengths[: robot.n_base_links]
    return joint_angles_from_link_rotations(robot, rotation)


@dataclass(frozen=True)
class Discretization:
    """Joint angles for a backbone and how well the chain follows it."""

    q: JointVector  # (16,) rad
    method: str  # "curvature_torsion" or "modified"
    error: float  # E_nm, Eq. (17)
    local_energy: FloatArray  # (17,) 1/m, Eq. (23)
    frames: FloatArray  # (17, 4, 4) link frames of q


def discretize_curvature_torsion(robot: Robot, backbone: Backbone, samples: BackboneSamples | None = None) -> Discretization:
    """Curvature–torsion discretization of ``backbone`` (Eqs. 8–10) with its E_nm."""
    samples = sample_backbone(robot, backbone) if samples is None else samples
    q = curvature_torsion_angles(robot, samples)
    frames = link_frames(robot, q)
    return Discretization(
        q=q,
        method="curvature_torsion",
        error=discretization_error(robot, samples, frames),
        local_energy=local_energies(robot, backbone, samples),
        frames=frames,
    )
