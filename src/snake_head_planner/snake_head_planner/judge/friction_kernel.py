"""The friction check's two loops, compiled: the twins of
:func:`~snake_head_planner.judge.friction.support`'s pressure solve and of
:func:`~snake_head_planner.judge.friction.friction_use`'s intervals.

The same arithmetic, sample by sample, as the numpy path (its reference); only the sums run in
another order (one accumulator where numpy sums pairwise), so the values agree to rounding.
A sample re-solves its own pressure until no corner of it pulls, where the numpy path re-solves
the whole batch until no corner of any sample does: a sample with nothing pulling gets the same
forces again there, so the answers are the same.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def pressure(pts, corner_mass, com, weight, band, ground_z, passes, singular):  # pragma: no cover - compiled
    """(T, C) normal forces, N, on corners ``pts`` (T, C, 3) (friction module docstring, step 1):
    each corner's share of its link's mass ``corner_mass`` (C,) within ``band`` of the ground,
    a linear pressure with its centre under ``com`` (T, 2), pulling corners dropped up to
    ``passes`` times."""
    t_n, c_n = pts.shape[0], pts.shape[1]
    out = np.zeros((t_n, c_n))
    w0 = np.empty(c_n)
    w = np.empty(c_n)
    active = np.empty(c_n, np.bool_)
    forces = np.empty(c_n)
    for t in range(t_n):
        for c in range(c_n):
            share = min(max(1.0 - (pts[t, c, 2] - ground_z) / band, 0.0), 1.0)
            w0[c] = share * corner_mass[c]
            active[c] = w0[c] > 0.0
        for _ in range(passes):
            total, sx_w, sy_w = 0.0, 0.0, 0.0
            for c in range(c_n):
                w[c] = w0[c] if active[c] else 0.0
                total += w[c]
            safe = total if total > 0.0 else 1.0
            for c in range(c_n):
                sx_w += w[c] * pts[t, c, 0]
                sy_w += w[c] * pts[t, c, 1]
            mx, my = sx_w / safe, sy_w / safe
            a, b, cc = 0.0, 0.0, 0.0
            for c in range(c_n):
                dx, dy = pts[t, c, 0] - mx, pts[t, c, 1] - my
                a += w[c] * dx * dx
                b += w[c] * dx * dy
                cc += w[c] * dy * dy
            rx, ry = weight * (com[t, 0] - mx), weight * (com[t, 1] - my)
            det = a * cc - b * b
            ok = det > singular * max((a + cc) ** 2, 1e-300)
            sdet = det if ok else 1.0
            slope_x = (cc * rx - b * ry) / sdet if ok else 0.0
            slope_y = (a * ry - b * rx) / sdet if ok else 0.0
            pulling = False
            for c in range(c_n):
                dx, dy = pts[t, c, 0] - mx, pts[t, c, 1] - my
                forces[c] = w[c] * (weight / safe + dx * slope_x + dy * slope_y) if total > 0.0 else 0.0
                if active[c] and forces[c] < 0.0:
                    pulling = True
            if not pulling:
                break
            for c in range(c_n):
                if forces[c] < 0.0:
                    active[c] = False
        for c in range(c_n):
            out[t, c] = max(forces[c], 0.0)
    return out


@kernel
def interval_use(pts, forces, mu, move_tol):  # pragma: no cover - compiled
    """Steps 2-4 of the friction module docstring for every interval between the samples of
    corners ``pts`` (T, C, 3) with normal forces ``forces`` (T, C): (7, T-1) rows use, |F|,
    |M|, F_max, M_max, sliding load (each of the sample, start or end, with the larger use)
    and the largest travel of a loaded sliding corner."""
    t_n, c_n = pts.shape[0], pts.shape[1]
    out = np.zeros((7, max(t_n - 1, 0)))
    moving = np.empty(c_n, np.bool_)
    ux = np.empty(c_n)
    uy = np.empty(c_n)
    length = np.empty(c_n)
    for i in range(t_n - 1):
        for c in range(c_n):
            sx, sy = pts[i + 1, c, 0] - pts[i, c, 0], pts[i + 1, c, 1] - pts[i, c, 1]
            length[c] = np.sqrt(sx * sx + sy * sy)
            moving[c] = length[c] > move_tol
            ux[c] = sx / length[c] if moving[c] else 0.0
            uy[c] = sy / length[c] if moving[c] else 0.0
        for pass_ in range(2):
            s = i + pass_
            hold_sum, slide_sum, cx, cy = 0.0, 0.0, 0.0, 0.0
            for c in range(c_n):
                if moving[c]:
                    slide_sum += forces[s, c]
                else:
                    hold_sum += forces[s, c]
                    cx += forces[s, c] * pts[s, c, 0]
                    cy += forces[s, c] * pts[s, c, 1]
            f_max = mu * hold_sum
            safe = hold_sum if f_max > 0.0 else 1.0
            cx, cy = cx / safe, cy / safe
            m_max, fx, fy, moment = 0.0, 0.0, 0.0, 0.0
            for c in range(c_n):
                rx, ry = pts[s, c, 0] - cx, pts[s, c, 1] - cy
                if moving[c]:
                    gx, gy = mu * forces[s, c] * ux[c], mu * forces[s, c] * uy[c]
                    fx += gx
                    fy += gy
                    moment += rx * gy - ry * gx
                else:
                    m_max += forces[s, c] * np.sqrt(rx * rx + ry * ry)
            m_max *= mu
            force = np.sqrt(fx * fx + fy * fy)
            moment = abs(moment)
            use = 0.0
            if slide_sum > 0.0:
                fu = (force / f_max if f_max != 0.0 else np.inf) if force > 0 else 0.0
                mu_ = (moment / m_max if m_max != 0.0 else np.inf) if moment > 0 else 0.0
                use = np.hypot(fu, mu_)
                if np.isnan(use):
                    use = np.inf
            if pass_ == 0 or use > out[0, i]:
                out[0, i], out[1, i], out[2, i], out[3, i], out[4, i], out[5, i] = (
                    use, force, moment, f_max, m_max, slide_sum)
        travel = 0.0
        for c in range(c_n):
            if moving[c] and (forces[i, c] > 0.0 or forces[i + 1, c] > 0.0):
                travel = max(travel, length[c])
        out[6, i] = travel
    return out
