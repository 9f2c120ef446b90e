"""Differential geometry of space curves: Frenet frame, curvature, torsion, phase jump,
rotation-minimizing frames and the framed-curve energy (Eqs. 13, 14, 18–23).

Functions take the derivatives ``C', C'', C'''`` as ``(..., N, 3)`` arrays so that they serve
the arc, Bézier curves of any degree and batches of curves alike.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model import compiled as compiled_kernels, primitives
from snake_head_planner.model.types import FloatArray

# Below this curvature (1/m; radius 1 km) the Frenet normal and the torsion are undefined
# numerically: torsion is reported as 0 there and the Frenet frame falls back to the
# rotation-minimizing frame carried along the curve (see discretization).
KAPPA_MIN = 1e-3  # 1/m


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of ``(..., 3)`` arrays (np.cross without its axis handling)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def invariants(d1: FloatArray, d2: FloatArray, d3: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Curvature vector κB (1/m), curvature κ (Eq. 21) and torsion τ (Eq. 22, 0 where
    κ < KAPPA_MIN) from the first three derivatives ``(..., N, 3)``, sharing one cross product."""
    c = cross(d1, d2)
    c2 = np.einsum("...i,...i->...", c, c)
    speed = np.sqrt(np.einsum("...i,...i->...", d1, d1))
    kvec = c / speed[..., None] ** 3
    kappa = np.sqrt(c2) / speed**3
    num = np.einsum("...i,...i->...", c, d3)
    tau = np.divide(num, c2, out=np.zeros_like(num), where=(kappa >= KAPPA_MIN) & (c2 > 0))
    return kvec, kappa, tau


def _unit(v: FloatArray) -> FloatArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def curvature(d1: FloatArray, d2: FloatArray) -> FloatArray:
    """κ(t) = ||C' × C''|| / ||C'||³, Eq. (21); 1/m, shape ``(..., N)``."""
    return invariants(d1, d2, np.zeros_like(d1))[1]


def curvature_vector(d1: FloatArray, d2: FloatArray) -> FloatArray:
    """κ B = (C' × C'') / ||C'||³ (1/m): the rotation rate of the tangent, defined even where κ = 0."""
    return invariants(d1, d2, np.zeros_like(d1))[0]


def torsion(d1: FloatArray, d2: FloatArray, d3: FloatArray) -> FloatArray:
    """τ(t) = (C' × C'') · C''' / ||C' × C''||², Eq. (22); 1/m.

    Where κ < KAPPA_MIN the Frenet frame is undefined and τ is set to 0 instead of the
    0/0 spike (documented choice; the discretization does not use τ, see Eq. 9 there).
    """
    return invariants(d1, d2, d3)[2]


def frenet_frame(d1: FloatArray, d2: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """T, N, B of Eq. (13), each ``(..., N, 3)``. N and B are zero where κ < KAPPA_MIN."""
    t = _unit(d1)
    b = _unit(cross(d1, d2))
    b = np.where((curvature(d1, d2) >= KAPPA_MIN)[..., None], b, 0.0)
    n = cross(b, t)
    return t, n, b


def phase_jump(t_a: FloatArray, b_a: FloatArray, b_b: FloatArray) -> FloatArray:
    """Phase-angle variation φ_e between two Frenet frames at a joint, Eq. (14), rad.

    ``φ_e = sign((B_a × B_b) · T_a) · arccos(B_a · B_b)``; 0 for a C² join.
    """
    cos = np.clip(np.einsum("...i,...i->...", b_a, b_b), -1.0, 1.0)
    sign = np.sign(np.einsum("...i,...i->...", cross(b_a, b_b), t_a))
    sign = np.where(sign == 0, 1.0, sign)
    return sign * np.arccos(cos)


def rotation_minimizing_frames(points: FloatArray, tangents: FloatArray, r0: FloatArray, *,
                               compiled: bool = True) -> FloatArray:
    """Reference vectors of a rotation-minimizing (Bishop) frame by double reflection.

    Wang, Jüttler, Zheng & Liu (2008): each step maps the frame from sample i to i+1 by two
    reflections, fourth-order accurate. Batched over leading axes.

    Args:
        points: ``(..., N, 3)`` curve points in order of increasing arc length.
        tangents: ``(..., N, 3)`` unit tangents there.
        r0: ``(..., 3)`` unit vector ⊥ ``tangents[..., 0, :]`` at the first sample.

    Returns:
        ``(..., N, 3)`` unit reference vectors r_i ⊥ T_i.

    Curve by curve in :mod:`~snake_head_planner.model.frame_kernel` where numba builds it
    (``compiled=False``: these 3 × 3 maps, its reference).
    """
    kernel = primitives.frame_kernel() if compiled else None
    if kernel is not None:
        points = np.asarray(points, dtype=float)
        shape = points.shape
        rows = (-1,) + shape[-2:]
        p = compiled_kernels.plain
        return kernel.frames(p(points.reshape(rows)), p(np.broadcast_to(tangents, shape).reshape(rows)),
                             p(np.broadcast_to(r0, shape[:-2] + (3,)).reshape(-1, 3))).reshape(shape)
    v1 = np.diff(points, axis=-2)
    c1 = np.einsum("...i,...i->...", v1, v1)[..., None]
    c1 = np.where(c1 > 0, c1, 1.0)
    t_l = tangents[..., :-1, :] - (2.0 / c1) * np.einsum("...i,...i->...", v1, tangents[..., :-1, :])[..., None] * v1
    v2 = tangents[..., 1:, :] - t_l
    c2 = np.einsum("...i,...i->...", v2, v2)[..., None]
    c2 = np.where(c2 > 0, c2, 1.0)
    # each step is the fixed linear map r -> H2 H1 r (two Householder reflections): build all
    # maps at once, then apply them in order
    eye = np.eye(3)
    h1 = eye - (2.0 / c1)[..., None] * v1[..., :, None] * v1[..., None, :]
    h2 = eye - (2.0 / c2)[..., None] * v2[..., :, None] * v2[..., None, :]
    step = h2 @ h1
    out = np.empty(points.shape)
    r = np.asarray(r0, dtype=float)[..., :, None]
    out[..., 0, :] = r[..., 0]
    for i in range(points.shape[-2] - 1):
        r = step[..., i, :, :] @ r
        out[..., i + 1, :] = r[..., 0]
    return out


def energy_density(d1: FloatArray, d2: FloatArray, d3: FloatArray) -> FloatArray:
    """ω² = κ² + τ² (Eq. 19) in 1/m², the integrand of the framed-curve energy (Eq. 18)."""
    return curvature(d1, d2) ** 2 + torsion(d1, d2, d3) ** 2
