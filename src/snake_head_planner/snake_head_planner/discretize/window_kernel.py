"""The modified method's window fit (Sec. 2.3.2, Eq. 24) as one compiled function.

Residual, Jacobian and SciPy's bounded trust-region reflective iteration (``least_squares``
with ``method="trf"``, ``tr_solver="exact"``, ``x_scale=1``, linear loss: Branch, Coleman & Li
1999; SciPy's ``_lsq/trf.py`` and ``_lsq/common.py``) written out over plain arrays, so that
numba compiles the whole fit and no Python runs between its iterations. The iteration is
SciPy's step for step — the same Coleman–Li scaling, the same exact trust-region subproblem
(Moré's secular-equation iteration on the augmented Jacobian's singular values and right
vectors, here taken from the eigenvalues of its Gram matrix: LAPACK's SVD of the tall matrix
costs ~4x more at these sizes and the subproblem needs nothing else), the same choice between
the reflected, the interior and the gradient step, the same radius update and stopping
tests — so it lands on the same optimum from the same start, to rounding, except in the flat
valleys where SciPy's own answer moves as much when its start moves by 1e-15:
:mod:`~snake_head_planner.discretize.modified` keeps the SciPy call as the reference twin
(``ModifiedOptions.solver="scipy"``),
and ``test_window_kernel`` compares both on seeded goals.

Unknowns ``x = (angles of the fitted joints, knot steps δ)``; residual rows: each fitted
link's end point minus the curve at its knot ``t_start + Σ δ`` (clipped to [0, 1]), the hinge
on a last knot past t = 1, and, for the window that ends at the head, the head tip on the
goal and the head link along r_a (weights as :class:`~snake_head_planner.discretize.modified._WindowResidual`). Metres,
radians.
"""

from __future__ import annotations

import math

import numpy as np

from snake_head_planner.model.compiled import kernel

_EPS = float(np.finfo(float).eps)
_STRICT_RSTEP = 1e-10  # least_squares moves a start this far inside an active bound
_TR_RTOL = 0.01  # SciPy's solve_lsq_trust_region: |‖p‖ − Δ| tolerance, relative
_TR_MAX_ITER = 10


@kernel
def chain_frames(axes, lengths, q, frames, first):  # pragma: no cover - compiled
    """Link frames (17, 4, 4) of ``q`` (16,) into ``frames`` (kinematics.link_frames): the
    rotations from joint ``first`` (0-based) on (those before it, and link 1's pose, are
    kept), every origin."""
    n_links = lengths.shape[0]
    for k in range(first, n_links - 1):
        ux, uy, uz = axes[k, 0], axes[k, 1], axes[k, 2]
        c, s = math.cos(q[k]), math.sin(q[k])
        oc = 1.0 - c
        rot = np.empty((3, 3))
        rot[0, 0] = c + oc * ux * ux
        rot[0, 1] = -(s * uz) + oc * ux * uy
        rot[0, 2] = s * uy + oc * ux * uz
        rot[1, 0] = s * uz + oc * uy * ux
        rot[1, 1] = c + oc * uy * uy
        rot[1, 2] = -(s * ux) + oc * uy * uz
        rot[2, 0] = -(s * uy) + oc * uz * ux
        rot[2, 1] = s * ux + oc * uz * uy
        rot[2, 2] = c + oc * uz * uz
        for i in range(3):
            for j in range(3):
                frames[k + 1, i, j] = frames[k, i, 0] * rot[0, j] + frames[k, i, 1] * rot[1, j] \
                    + frames[k, i, 2] * rot[2, j]
    acc0 = acc1 = acc2 = 0.0
    for i in range(1, n_links):
        acc0 += frames[i - 1, 0, 0] * lengths[i - 1]
        acc1 += frames[i - 1, 1, 0] * lengths[i - 1]
        acc2 += frames[i - 1, 2, 0] * lengths[i - 1]
        frames[i, 0, 3] = frames[0, 0, 3] + acc0
        frames[i, 1, 3] = frames[0, 1, 3] + acc1
        frames[i, 2, 3] = frames[0, 2, 3] + acc2


@kernel
def _bezier(ctrl, coeff, t, out):  # pragma: no cover - compiled
    """C(t) of control points (h + 1, 3) into ``out`` (3,), Eq. (2) with Eq. (1)'s basis."""
    h = ctrl.shape[0] - 1
    out[:] = 0.0
    for i in range(h + 1):
        b = coeff[i] * t**i * (1.0 - t) ** (h - i)
        out[0] += b * ctrl[i, 0]
        out[1] += b * ctrl[i, 1]
        out[2] += b * ctrl[i, 2]


@kernel
def window_residual(ctrl, coeff, d1, coeff1, axes, lengths, frames, q, joints, ends, t_start, x, goal,
                    tangent, last, w_pos, w_tan, w_past, r, jac, want_jac):  # pragma: no cover - compiled
    """Residual ``r`` (m,) and, if ``want_jac``, Jacobian ``jac`` (m, 2 n) of the window fit
    at ``x`` (2 n,); ``frames`` holds the fixed links' frames and is updated, ``q`` too."""
    n = joints.shape[0]
    first = joints[0]
    for j in range(n):
        q[joints[j]] = x[j]
    chain_frames(axes, lengths, q, frames, first)
    n_links = lengths.shape[0]
    pts = np.empty((n_links + 1, 3))
    for i in range(n_links):
        pts[i, 0], pts[i, 1], pts[i, 2] = frames[i, 0, 3], frames[i, 1, 3], frames[i, 2, 3]
    for c in range(3):
        pts[n_links, c] = frames[n_links - 1, c, 3] + frames[n_links - 1, c, 0] * lengths[n_links - 1]
    cpt = np.empty(3)
    t = t_start
    in_range = np.empty(n, dtype=np.bool_)
    tcs = np.empty(n)
    for i in range(n):
        t += x[n + i]
        tc = min(max(t, 0.0), 1.0)
        tcs[i] = tc
        in_range[i] = (t >= 0.0) and (t <= 1.0)
        _bezier(ctrl, coeff, tc, cpt)
        for c in range(3):
            r[3 * i + c] = pts[ends[i], c] - cpt[c]
    past = max(t - 1.0, 0.0)
    row = 3 * n
    r[row] = w_past * past
    if last:
        for c in range(3):
            r[row + 1 + c] = w_pos * (pts[n_links, c] - goal[c])
            r[row + 4 + c] = w_tan * (frames[n_links - 1, c, 0] - tangent[c])
    if not want_jac:
        return
    jac[:, :] = 0.0
    omega = np.empty((n, 3))
    for j in range(n):
        k = joints[j]
        for c in range(3):
            omega[j, c] = frames[k, c, 0] * axes[k, 0] + frames[k, c, 1] * axes[k, 1] + frames[k, c, 2] * axes[k, 2]
    for i in range(n):
        p = ends[i]
        for j in range(n):
            k = joints[j]
            if p > k + 1:  # joint k turns chain point p about its world axis
                ax, ay, az = pts[p, 0] - pts[k + 1, 0], pts[p, 1] - pts[k + 1, 1], pts[p, 2] - pts[k + 1, 2]
                jac[3 * i, j] = omega[j, 1] * az - omega[j, 2] * ay
                jac[3 * i + 1, j] = omega[j, 2] * ax - omega[j, 0] * az
                jac[3 * i + 2, j] = omega[j, 0] * ay - omega[j, 1] * ax
        if in_range[i]:
            _bezier(d1, coeff1, tcs[i], cpt)
            for j in range(i + 1):  # t_i depends on δ_1..δ_i
                for c in range(3):
                    jac[3 * i + c, n + j] = -cpt[c]
    if past > 0.0:
        for j in range(n):
            jac[row, n + j] = w_past
    if last:
        hx, hy, hz = frames[n_links - 1, 0, 0], frames[n_links - 1, 1, 0], frames[n_links - 1, 2, 0]
        for j in range(n):
            k = joints[j]
            ax = pts[n_links, 0] - pts[k + 1, 0]
            ay = pts[n_links, 1] - pts[k + 1, 1]
            az = pts[n_links, 2] - pts[k + 1, 2]
            jac[row + 1, j] = w_pos * (omega[j, 1] * az - omega[j, 2] * ay)
            jac[row + 2, j] = w_pos * (omega[j, 2] * ax - omega[j, 0] * az)
            jac[row + 3, j] = w_pos * (omega[j, 0] * ay - omega[j, 1] * ax)
            jac[row + 4, j] = w_tan * (omega[j, 1] * hz - omega[j, 2] * hy)
            jac[row + 5, j] = w_tan * (omega[j, 2] * hx - omega[j, 0] * hz)
            jac[row + 6, j] = w_tan * (omega[j, 0] * hy - omega[j, 1] * hx)


# ---- SciPy's trust-region reflective pieces (common.py), on 1-D float arrays ------------------


@kernel
def _active(x, lb, ub, rtol):  # pragma: no cover - compiled
    """find_active_constraints: -1 on a lower bound, 1 on an upper one, 0 inside."""
    active = np.zeros(x.shape[0], dtype=np.int64)
    for i in range(x.shape[0]):
        if rtol == 0.0:
            if x[i] <= lb[i]:
                active[i] = -1
            if x[i] >= ub[i]:
                active[i] = 1
            continue
        lower, upper = x[i] - lb[i], ub[i] - x[i]
        if lower <= min(upper, rtol * max(1.0, abs(lb[i]))):
            active[i] = -1
        if upper <= min(lower, rtol * max(1.0, abs(ub[i]))):
            active[i] = 1
    return active


@kernel
def _strictly_feasible(x, lb, ub, rstep):  # pragma: no cover - compiled
    """make_strictly_feasible: ``x`` moved just inside the bounds it sits on."""
    out = x.copy()
    active = _active(x, lb, ub, rstep)
    for i in range(x.shape[0]):
        if active[i] == -1:
            out[i] = np.nextafter(lb[i], ub[i]) if rstep == 0.0 else lb[i] + rstep * max(1.0, abs(lb[i]))
        elif active[i] == 1:
            out[i] = np.nextafter(ub[i], lb[i]) if rstep == 0.0 else ub[i] - rstep * max(1.0, abs(ub[i]))
        if out[i] < lb[i] or out[i] > ub[i]:
            out[i] = 0.5 * (lb[i] + ub[i])
    return out


@kernel
def _step_to_bound(x, s, lb, ub):  # pragma: no cover - compiled
    """step_size_to_bound: (the largest stride along ``s`` that stays feasible, which
    coordinates hit a bound there times sign(s))."""
    steps = np.full(x.shape[0], np.inf)
    for i in range(x.shape[0]):
        if s[i] != 0.0:
            steps[i] = max((lb[i] - x[i]) / s[i], (ub[i] - x[i]) / s[i])
    smallest = steps.min()
    hits = np.zeros(x.shape[0], dtype=np.int64)
    for i in range(x.shape[0]):
        if steps[i] == smallest:
            hits[i] = int(np.sign(s[i]))
    return smallest, hits


@kernel
def _quadratic(jh, g, s, diag):  # pragma: no cover - compiled
    """evaluate_quadratic: ½ sᵀ(JᵀJ + diag)s + gᵀs."""
    js = jh @ s
    return 0.5 * (js @ js + (s * diag) @ s) + s @ g


@kernel
def _quadratic_1d(jh, g, s, diag, s0):  # pragma: no cover - compiled
    """build_quadratic_1d with s0: (a, b, c) of f(t) = a t² + b t + c along s0 + t s."""
    v = jh @ s
    a = 0.5 * (v @ v + (s * diag) @ s)
    u = jh @ s0
    b = g @ s + u @ v + (s0 * diag) @ s
    c = 0.5 * (u @ u) + g @ s0 + 0.5 * ((s0 * diag) @ s0)
    return a, b, c


@kernel
def _min_1d(a, b, lo, hi, c):  # pragma: no cover - compiled
    """minimize_quadratic_1d: (t, f(t)) of the smallest of f(lo), f(hi), f(vertex in between)."""
    best_t, best = lo, lo * (a * lo + b) + c
    y = hi * (a * hi + b) + c
    if y < best:
        best_t, best = hi, y
    if a != 0.0:
        extremum = -0.5 * b / a
        if lo < extremum < hi:
            y = extremum * (a * extremum + b) + c
            if y < best:
                best_t, best = extremum, y
    return best_t, best


@kernel
def _tr_subproblem(n, m, suf, s, v, delta, alpha):  # pragma: no cover - compiled
    """solve_lsq_trust_region: the step of ‖J p + f‖ within ‖p‖ <= Δ from the singular
    values ``s`` and right vectors ``v`` of the augmented Jacobian, ``suf = s Uᵀf = Vᵀ Jᵀf``; and α."""
    full_rank = False
    if m >= n:
        full_rank = s[-1] > _EPS * m * s[0]
    if full_rank:
        p = -(v @ (suf / s**2))
        if np.linalg.norm(p) <= delta:
            return p, 0.0
    alpha_upper = np.linalg.norm(suf) / delta
    alpha_lower = 0.0
    if full_rank:
        denom = s**2
        p_norm = np.linalg.norm(suf / denom)
        phi = p_norm - delta
        phi_prime = -np.sum(suf**2 / denom**3) / p_norm
        alpha_lower = -phi / phi_prime
    if not full_rank and alpha == 0.0:
        alpha = max(0.001 * alpha_upper, (alpha_lower * alpha_upper) ** 0.5)
    for _ in range(_TR_MAX_ITER):
        if alpha < alpha_lower or alpha > alpha_upper:
            alpha = max(0.001 * alpha_upper, (alpha_lower * alpha_upper) ** 0.5)
        denom = s**2 + alpha
        p_norm = np.linalg.norm(suf / denom)
        phi = p_norm - delta
        phi_prime = -np.sum(suf**2 / denom**3) / p_norm
        if phi < 0:
            alpha_upper = alpha
        ratio = phi / phi_prime
        alpha_lower = max(alpha_lower, alpha - ratio)
        alpha -= (phi + delta) * ratio / delta
        if abs(phi) < _TR_RTOL * delta:
            break
    p = -(v @ (suf / (s**2 + alpha)))
    p *= delta / np.linalg.norm(p)
    return p, alpha


@kernel
def _right_singular(jh, diag_h):  # pragma: no cover - compiled
    """Singular values (descending) and right singular vectors of the augmented Jacobian
    ``[J_h; diag(diag_h)^½]``, from the eigenvalues of its Gram matrix ``J_hᵀJ_h + diag(diag_h)``
    (LAPACK's SVD of the tall matrix costs ~10x more here, the subproblem needs only these)."""
    gram = jh.T @ jh
    for j in range(gram.shape[0]):
        gram[j, j] += diag_h[j]
    w, v = np.linalg.eigh(gram)
    n = w.shape[0]
    s = np.empty(n)
    vv = np.empty((n, n))
    for k in range(n):  # eigh ascends
        s[k] = math.sqrt(max(w[n - 1 - k], 0.0))
        vv[:, k] = v[:, n - 1 - k]
    return s, vv


@kernel
def _select_step(x, jh, diag_h, g_h, p, p_h, d, delta, lb, ub, theta):  # pragma: no cover - compiled
    """select_step: the best of the trust-region step (reflected at the first bound it
    crosses), the same step pulled inside, and the scaled gradient step."""
    xp = x + p
    inside = True
    for i in range(x.shape[0]):
        if xp[i] < lb[i] or xp[i] > ub[i]:
            inside = False
    if inside:
        return p, p_h, -_quadratic(jh, g_h, p_h, diag_h)
    p_stride, hits = _step_to_bound(x, p, lb, ub)
    r_h = p_h.copy()
    for i in range(x.shape[0]):
        if hits[i] != 0:
            r_h[i] = -r_h[i]
    r = d * r_h
    p = p * p_stride
    p_h = p_h * p_stride
    x_on_bound = x + p
    # the larger root of ‖p_h + t r_h‖ = Δ (intersect_trust_region)
    a = r_h @ r_h
    b = p_h @ r_h
    c = p_h @ p_h - delta**2
    root = math.sqrt(b * b - a * c)
    qq = -(b + math.copysign(root, b))
    t1, t2 = qq / a, c / qq
    to_tr = max(t1, t2)
    to_bound, _ = _step_to_bound(x_on_bound, r, lb, ub)
    r_stride = min(to_bound, to_tr)
    if r_stride > 0:
        r_stride_l = (1 - theta) * p_stride / r_stride
        r_stride_u = theta * to_bound if r_stride == to_bound else to_tr
    else:
        r_stride_l, r_stride_u = 0.0, -1.0
    if r_stride_l <= r_stride_u:
        qa, qb, qc = _quadratic_1d(jh, g_h, r_h, diag_h, p_h)
        r_stride, r_value = _min_1d(qa, qb, r_stride_l, r_stride_u, qc)
        r_h = r_h * r_stride + p_h
        r = r_h * d
    else:
        r_value = np.inf
    p = p * theta
    p_h = p_h * theta
    p_value = _quadratic(jh, g_h, p_h, diag_h)
    ag_h = -g_h
    ag = d * ag_h
    to_tr = delta / np.linalg.norm(ag_h)
    to_bound, _ = _step_to_bound(x, ag, lb, ub)
    ag_stride = theta * to_bound if to_bound < to_tr else to_tr
    va = jh @ ag_h
    qa = 0.5 * (va @ va + (ag_h * diag_h) @ ag_h)
    qb = g_h @ ag_h
    ag_stride, ag_value = _min_1d(qa, qb, 0.0, ag_stride, 0.0)
    ag_h = ag_h * ag_stride
    ag = ag * ag_stride
    if p_value < r_value and p_value < ag_value:
        return p, p_h, -p_value
    if r_value < p_value and r_value < ag_value:
        return r, r_h, -r_value
    return ag, ag_h, -ag_value


@kernel
def _scaling(x, g, lb, ub):  # pragma: no cover - compiled
    """CL_scaling_vector: Coleman–Li's v (distance to the bound the gradient points at) and dv."""
    v = np.ones(x.shape[0])
    dv = np.zeros(x.shape[0])
    for i in range(x.shape[0]):
        if g[i] < 0 and np.isfinite(ub[i]):
            v[i], dv[i] = ub[i] - x[i], -1.0
        if g[i] > 0 and np.isfinite(lb[i]):
            v[i], dv[i] = x[i] - lb[i], 1.0
    return v, dv


@kernel
def fit_window(ctrl, coeff, d1, coeff1, base, axes, lengths, q0, joints, ends, t_start, x0, lb, ub, goal, tangent,
               last, w_pos, w_tan, w_past, ftol, xtol, gtol, max_nfev):  # pragma: no cover - compiled
    """One window fit: SciPy's trf_bounds from ``x0`` within [lb, ub]. Returns (x, status as
    SciPy's: 0 max_nfev, 1 gtol, 2 ftol, 3 xtol, 4 both; nfev)."""
    n = x0.shape[0]
    nj = joints.shape[0]
    m = 3 * nj + 1 + (6 if last else 0)
    q = q0.copy()
    frames = np.zeros((lengths.shape[0], 4, 4))
    frames[:, 3, 3] = 1.0
    frames[0] = base
    chain_frames(axes, lengths, q, frames, 0)
    x = _strictly_feasible(x0, lb, ub, _STRICT_RSTEP)
    f = np.empty(m)
    jac = np.empty((m, n))
    window_residual(ctrl, coeff, d1, coeff1, axes, lengths, frames, q, joints, ends, t_start, x, goal, tangent,
                    last, w_pos, w_tan, w_past, f, jac, True)
    nfev = 1
    cost = 0.5 * (f @ f)
    g = jac.T @ f
    v, dv = _scaling(x, g, lb, ub)
    delta = np.linalg.norm(x / v**0.5)
    if delta == 0:
        delta = 1.0
    alpha = 0.0
    status = -1
    j_aug = np.zeros((m, n))
    f_new = np.empty(m)
    x_new = x
    while True:
        v, dv = _scaling(x, g, lb, ub)
        g_norm = np.max(np.abs(g * v))
        if g_norm < gtol:
            status = 1
        if status != -1 or nfev == max_nfev:
            break
        d = v**0.5
        diag_h = g * dv
        g_h = d * g
        for i in range(m):
            for j in range(n):
                j_aug[i, j] = jac[i, j] * d[j]
        jh = j_aug
        s, vv = _right_singular(jh, diag_h)
        suf = vv.T @ g_h
        theta = max(0.995, 1 - g_norm)
        actual = -1.0
        cost_new = cost
        while actual <= 0 and nfev < max_nfev:
            p_h, alpha = _tr_subproblem(n, m, suf, s, vv, delta, alpha)
            p = d * p_h
            step, step_h, predicted = _select_step(x, jh, diag_h, g_h, p, p_h, d, delta, lb, ub, theta)
            x_new = _strictly_feasible(x + step, lb, ub, 0.0)
            window_residual(ctrl, coeff, d1, coeff1, axes, lengths, frames, q, joints, ends, t_start, x_new, goal,
                            tangent, last, w_pos, w_tan, w_past, f_new, jac, False)
            nfev += 1
            step_h_norm = np.linalg.norm(step_h)
            if not np.all(np.isfinite(f_new)):
                delta = 0.25 * step_h_norm
                continue
            cost_new = 0.5 * (f_new @ f_new)
            actual = cost - cost_new
            # update_tr_radius
            if predicted > 0:
                ratio = actual / predicted
            elif predicted == actual == 0:
                ratio = 1.0
            else:
                ratio = 0.0
            delta_new = delta
            if ratio < 0.25:
                delta_new = 0.25 * step_h_norm
            elif ratio > 0.75 and step_h_norm > 0.95 * delta:
                delta_new = delta * 2.0
            step_norm = np.linalg.norm(step)
            # check_termination
            ftol_ok = actual < ftol * cost and ratio > 0.25
            xtol_ok = step_norm < xtol * (xtol + np.linalg.norm(x))
            if ftol_ok and xtol_ok:
                status = 4
            elif ftol_ok:
                status = 2
            elif xtol_ok:
                status = 3
            if status != -1:
                break
            alpha *= delta / delta_new
            delta = delta_new
        if actual > 0:
            x = x_new
            cost = cost_new
            window_residual(ctrl, coeff, d1, coeff1, axes, lengths, frames, q, joints, ends, t_start, x, goal,
                            tangent, last, w_pos, w_tan, w_past, f, jac, True)
            g = jac.T @ f
    if status == -1:
        status = 0
    return x, status, nfev
