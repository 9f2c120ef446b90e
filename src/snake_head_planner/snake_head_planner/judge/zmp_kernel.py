"""The ZMP's momentum rates of a sampled motion, compiled: the twin of
:func:`~snake_head_planner.judge.zmp.zmp_from_link_states` up to Eqs. (41)-(42).

numpy's ``np.gradient`` along the samples (its formulas for uniform and for non-uniform
spacing, second-order edges from 3 samples on), the body rates vee(skew(R^T dR/dt)), P and L of
Eqs. (30)-(33) and their rates, sample by sample in one pass over the links instead of a dozen
(T, 17, 3, 3) temporaries. The same arithmetic as the numpy path; sums over the links run in
another order (one accumulator), so the values agree to rounding.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def gradient(f, t):  # pragma: no cover - compiled
    """(T, K) d/dt of ``f`` (T, K) at times ``t`` (T,): ``np.gradient(f, t, axis=0, edge_order=2
    if T >= 3 else 1)``, term by term."""
    n, k = f.shape
    out = np.empty((n, k))
    dx = np.empty(n - 1)
    for i in range(n - 1):
        dx[i] = t[i + 1] - t[i]
    uniform = True
    for i in range(1, n - 1):
        if dx[i] != dx[0]:
            uniform = False
    if uniform:
        h = dx[0]
        for i in range(1, n - 1):
            for j in range(k):
                out[i, j] = (f[i + 1, j] - f[i - 1, j]) / (2.0 * h)
        if n < 3:
            for j in range(k):
                out[0, j] = (f[1, j] - f[0, j]) / h
                out[n - 1, j] = (f[n - 1, j] - f[n - 2, j]) / h
        else:
            a, b, c = -1.5 / h, 2.0 / h, -0.5 / h
            for j in range(k):
                out[0, j] = a * f[0, j] + b * f[1, j] + c * f[2, j]
            a, b, c = 0.5 / h, -2.0 / h, 1.5 / h
            for j in range(k):
                out[n - 1, j] = a * f[n - 3, j] + b * f[n - 2, j] + c * f[n - 1, j]
        return out
    for i in range(1, n - 1):
        dx1, dx2 = dx[i - 1], dx[i]
        a = -(dx2) / (dx1 * (dx1 + dx2))
        b = (dx2 - dx1) / (dx1 * dx2)
        c = dx1 / (dx2 * (dx1 + dx2))
        for j in range(k):
            out[i, j] = a * f[i - 1, j] + b * f[i, j] + c * f[i + 1, j]
    if n < 3:
        for j in range(k):
            out[0, j] = (f[1, j] - f[0, j]) / dx[0]
            out[n - 1, j] = (f[n - 1, j] - f[n - 2, j]) / dx[n - 2]
        return out
    dx1, dx2 = dx[0], dx[1]
    a = -(2.0 * dx1 + dx2) / (dx1 * (dx1 + dx2))
    b = (dx1 + dx2) / (dx1 * dx2)
    c = -dx1 / (dx2 * (dx1 + dx2))
    for j in range(k):
        out[0, j] = a * f[0, j] + b * f[1, j] + c * f[2, j]
    dx1, dx2 = dx[n - 3], dx[n - 2]
    a = dx2 / (dx1 * (dx1 + dx2))
    b = -(dx2 + dx1) / (dx1 * dx2)
    c = (2.0 * dx2 + dx1) / (dx2 * (dx1 + dx2))
    for j in range(k):
        out[n - 1, j] = a * f[n - 3, j] + b * f[n - 2, j] + c * f[n - 1, j]
    return out


@kernel
def _add_spin(rot, inertia, wx, wy, wz, out, row):  # pragma: no cover - compiled
    """``out[row, 3:6] += R (I w)``: the spin term of Eq. (32) of one link with rotation ``rot``
    (3, 3), inertia (3, 3) and body-frame angular velocity (wx, wy, wz)."""
    for r in range(3):
        acc = 0.0
        for q in range(3):
            acc += rot[r, q] * (inertia[q, 0] * wx + inertia[q, 1] * wy + inertia[q, 2] * wz)
        out[row, 3 + r] += acc


@kernel
def momentum_rates(masses, inertias, com_positions, rotations, t):  # pragma: no cover - compiled
    """(T, 9): the CoM (3), dP/dt (3) and dL/dt (3) about the world origin of link centres
    ``com_positions`` (T, N, 3) and rotations (T, N, 3, 3) at times ``t`` (T,)."""
    n_t, n = com_positions.shape[0], com_positions.shape[1]
    c_dot = gradient(com_positions.reshape(n_t, n * 3), t).reshape(n_t, n, 3)
    r_dot = gradient(rotations.reshape(n_t, n * 9), t).reshape(n_t, n, 3, 3)
    total = 0.0
    for j in range(n):
        total += masses[j]
    pl = np.zeros((n_t, 6))
    out = np.zeros((n_t, 9))
    a = np.empty((3, 3))
    for s in range(n_t):
        orb = np.zeros((3, 3))  # sum_j c_j (m_j dc_j/dt)^T
        for j in range(n):
            for r in range(3):
                w = masses[j] * c_dot[s, j, r]
                pl[s, r] += w
                out[s, r] += com_positions[s, j, r] * masses[j]
            for r in range(3):
                for q in range(3):
                    orb[r, q] += com_positions[s, j, r] * (masses[j] * c_dot[s, j, q])
            for r in range(3):  # R^T dR/dt
                for q in range(3):
                    a[r, q] = (rotations[s, j, 0, r] * r_dot[s, j, 0, q] + rotations[s, j, 1, r] * r_dot[s, j, 1, q]
                               + rotations[s, j, 2, r] * r_dot[s, j, 2, q])
            wx = 0.5 * (a[2, 1] - a[1, 2])
            wy = 0.5 * (a[0, 2] - a[2, 0])
            wz = 0.5 * (a[1, 0] - a[0, 1])
            _add_spin(rotations[s, j], inertias[j], wx, wy, wz, pl, s)
        pl[s, 3] += -2.0 * (0.5 * (orb[2, 1] - orb[1, 2]))
        pl[s, 4] += -2.0 * (0.5 * (orb[0, 2] - orb[2, 0]))
        pl[s, 5] += -2.0 * (0.5 * (orb[1, 0] - orb[0, 1]))
        for r in range(3):
            out[s, r] /= total
    rates = gradient(pl, t)
    for s in range(n_t):
        for r in range(6):
            out[s, 3 + r] = rates[s, r]
    return out


@kernel
def link_momenta(masses, inertias, com_positions, rotations, com_velocities, omegas):  # pragma: no cover - compiled
    """(T, 6): P (3) and L (3) about the world origin of Eqs. (30)-(33) from link states with
    velocities (a simulator's): centres (T, N, 3), rotations (T, N, 3, 3), centre velocities
    (T, N, 3) and world angular velocities (T, N, 3); the twin of
    :func:`~snake_head_planner.judge.zmp.momenta` (its numbers, the sums over the links in one
    accumulator: equal to rounding)."""
    n_t, n = com_positions.shape[0], com_positions.shape[1]
    out = np.zeros((n_t, 6))
    for s in range(n_t):
        for j in range(n):
            m = masses[j]
            vx, vy, vz = m * com_velocities[s, j, 0], m * com_velocities[s, j, 1], m * com_velocities[s, j, 2]
            cx, cy, cz = com_positions[s, j, 0], com_positions[s, j, 1], com_positions[s, j, 2]
            out[s, 0] += vx
            out[s, 1] += vy
            out[s, 2] += vz
            out[s, 3] += cy * vz - cz * vy  # c x (m dc/dt)
            out[s, 4] += cz * vx - cx * vz
            out[s, 5] += cx * vy - cy * vx
            ox, oy, oz = omegas[s, j, 0], omegas[s, j, 1], omegas[s, j, 2]
            rot = rotations[s, j]  # R^T omega, the body rate
            wx = rot[0, 0] * ox + rot[1, 0] * oy + rot[2, 0] * oz
            wy = rot[0, 1] * ox + rot[1, 1] * oy + rot[2, 1] * oz
            wz = rot[0, 2] * ox + rot[1, 2] * oy + rot[2, 2] * oz
            _add_spin(rot, inertias[j], wx, wy, wz, out, s)
    return out
