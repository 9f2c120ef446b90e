"""The cheap model chain the obstacle avoidance plans its moves on (:mod:`~snake_head_planner.avoidance.elevation`).

Base joints fixed, upper joints on the candidate curve at the chain's arc lengths (~1 ms an
evaluation); its clearances corrected by what the real, discretized chain measured (offset and
secant gain per pair), the penalty Φ and the linearised constraints of a control-point move,
and the small QP that picks the move.

Positions in the world frame, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls

from snake_head_planner.curves import bezier
from snake_head_planner.curves.backbone import Backbone
from snake_head_planner.judge.clearance import Clearance, base_chain_points, chain_clearances, link_clearances
from snake_head_planner.judge.stability import signed_margin, static_stability_from_frames, support_polygon
from snake_head_planner.judge.validity import link_ground_clearance
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import ControlPoints, FloatArray, Points

# Newton solve of the model's λ after a move (the accepted curve is re-solved to 1e-10 m).
_MODEL_LENGTH_TOL = 1e-9  # m
_NEWTON_MAX_ITER = 12
_LAMBDA_MIN = 1e-6  # m, P_{h-1} must stay distinct from P_h (Eq. 16)
# Regularisation of the QP's dual (Gram matrix J J^T + ε I): keeps opposing constraints (a
# link between two spheres) solvable; they then meet half way instead of blowing the step up.
_DUAL_DAMPING = 1e-6  # m² of control-point move per m² of clearance
_GRADIENT_NODES = 64  # GL nodes of the arc-length gradient (smooth integrand, degree <= 10)
# Chord-length table of the model's arc-length parameters: chords of ~3 mm miss the arc by
# ~1e-8 m each, the scaled table puts the model joints within ~10 µm of their arc lengths.
_TABLE_POINTS = 257
# A model pair this close below the target counts as reached: the target's own 1.5 mm margin
# dwarfs it, and chasing it costs iterations of ever smaller steps.
_DEFICIT_TOL = 2e-5  # m
# Secant gains of the model (real ds change per model ds change): taken from pairs whose model
# ds moved by more than _SECANT_MIN between two discretizations, clipped to _GAIN_RANGE (a
# real chain that seems not to follow at all must still be pushed, one that overshoots damped).
_SECANT_MIN = 1e-3  # m
_GAIN_RANGE = (0.25, 1.5)


@dataclass(frozen=True)
class AvoidanceOptions:
    """Settings of :func:`~snake_head_planner.avoidance.elevation.avoid_obstacles` (defaults: up to degree 7; l_t is
    :data:`~snake_head_planner.model.tolerances.TOLERANCE_LENGTH`, owned by :class:`~snake_head_planner.judge.acceptance.Acceptance`).

    The moves are planned on a model chain (module docstring) and aim at ``target`` clearance
    rather than 0, so that the real chain, which sits a little off the curve, still clears;
    pairs within ``band`` of their target take part in a move (they may not be pushed below
    it). The centre of mass is kept ``stability_buffer`` inside the support polygon (or as far
    inside as the quartic had it, if less) and the upper links above the ground.
    """

    target: float = 1.5e-3  # m, clearance above the acceptance's obstacle_clearance the model moves aim at
    band: float = 0.01  # m, pairs closer than their target + band constrain a move
    max_degree: int = 7  # degree 5 frees G3, each further elevation one more control point
    max_iterations: int = 80  # accepted control-point moves, all degrees together
    max_rounds: int = 4  # discretizations of candidate curves
    max_move: float = 0.05  # m, largest move of one control point in one iteration
    stability_buffer: float = 0.005  # m, CoM margin the moves keep

    def __post_init__(self) -> None:
        for name in ("target", "band", "max_move", "stability_buffer"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a non-negative length (m), got {value!r}")
        if self.max_move <= 0.0:
            raise ValueError(f"max_move must be positive, got {self.max_move!r}")
        for name, low in (("max_degree", 5), ("max_iterations", 0), ("max_rounds", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < low:
                raise ValueError(f"{name} must be a whole number >= {low}, got {value!r}")


@dataclass(frozen=True)
class Measure:
    """The three kinds of clearance the avoidance keeps, of a model or a real chain, m."""

    ds: FloatArray  # (M, 17) link–sphere clearances
    ground: FloatArray  # (n_upper,) upper links above the ground surface (model: lowest joint)
    margin: float  # CoM margin in the support polygon (> 0 inside)


def measure_real(robot: Robot, frames: FloatArray, spheres: FloatArray, tolerance: float) -> Measure:
    return Measure(
        ds=link_clearances(robot, frames, spheres, tolerance).ds,
        ground=link_ground_clearance(robot, frames)[robot.n_base_links :],
        margin=float(static_stability_from_frames(robot, frames).margin),
    )


@dataclass(frozen=True)
class ModelState:
    """The model chain of one candidate curve: raw measures and offset-corrected ones."""

    u: FloatArray  # (n_upper + 1,) curve parameters of joints n_base_links .. head tip
    points: Points  # (18, 3) model chain, m
    clearance: Clearance  # of the model chain, (M, 17)
    com: FloatArray  # (3,) model centre of mass, m
    raw: Measure
    corrected: Measure  # raw + (real − model) of the last discretization


class ChainModel:
    """The cheap chain of a candidate curve: base joints fixed, upper joints on the curve at the
    chain's arc lengths. Its clearances, their targets, the penalty Φ and the linearised
    constraints of a move of the free control points."""

    def __init__(self, robot: Robot, backbone: Backbone, spheres: FloatArray, options: AvoidanceOptions,
                 tolerance: float):
        self.robot, self.spheres, self.options, self.tolerance = robot, spheres, options, tolerance
        self.goal, self.tangent, self.length = backbone.goal, backbone.tangent, backbone.upper.length
        self.nb = robot.n_base_links
        self.base = base_chain_points(robot)
        self.s_upper = robot.joint_arclengths[self.nb :] - robot.base_length  # (10,) m along the upper curve
        self.s_upper[-1] = min(self.s_upper[-1], self.length)
        # the base's support polygon (Eq. 25): upper points put off the ground so that none counts;
        # upper joints lying on the ground widen the real one, the margin offset carries that
        off_ground = np.tile([0.0, 0.0, 1.0], (robot.n_links - self.nb, 1))
        self.polygon = support_polygon(robot, np.concatenate((self.base, off_ground)))
        self.mass = robot.link_masses / robot.link_masses.sum()
        n_upper = robot.n_links - self.nb
        self.offset = Measure(np.zeros((spheres.shape[0], robot.n_links)), np.zeros(n_upper), 0.0)
        # real ds per model ds of each pair (secant over the last two discretizations): the
        # real chain often follows a move of the curve only in part
        self.gain = np.ones((spheres.shape[0], robot.n_links))
        self._last: tuple[FloatArray, FloatArray] | None = None  # (model raw ds, real ds) fed back last
        self.margin_target = options.stability_buffer
        self.extra = 0.0  # m, added to the pairs' target (first round only, see avoid_obstacles)

    def curve(self, fixed: ControlPoints, lam: float) -> ControlPoints:
        """``[fixed..., G_h − λ r_a, G_h]``."""
        return np.concatenate((fixed, (self.goal - lam * self.tangent)[None], self.goal[None]))

    def evaluate(self, ctrl: ControlPoints) -> ModelState:
        u = self._parameters(ctrl)
        points = np.concatenate((self.base[:-1], bezier.evaluate(ctrl, u)))
        clearance = chain_clearances(self.robot, points, self.spheres, self.tolerance)
        com = self.mass @ (0.5 * (points[:-1] + points[1:]))
        z = points[self.nb :, 2]
        raw = Measure(clearance.ds, np.minimum(z[:-1], z[1:]), float(signed_margin(self.polygon, com[None, :2])[0]))
        off = self.offset
        corrected = Measure(self.gain * raw.ds + off.ds, raw.ground + off.ground, raw.margin + off.margin)
        return ModelState(u=u, points=points, clearance=clearance, com=com, raw=raw, corrected=corrected)

    def _parameters(self, ctrl: ControlPoints) -> FloatArray:
        """Curve parameters of the chain's arc lengths from a chord-length table of
        _TABLE_POINTS points scaled to the curve's length (a model needs micrometres, not the
        picometres of :func:`bezier.parameters_at_arclength`, at a tenth of its cost)."""
        t = np.linspace(0.0, 1.0, _TABLE_POINTS)
        pts = bezier.evaluate(ctrl, t)
        table = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))))
        return np.interp(self.s_upper, table * (self.length / table[-1]), t)

    def feed_back(self, state: ModelState, real: Measure) -> None:
        """Make the model read the real chain at ``state``'s curve: ``corrected = g · model + offset``
        with the offset matching ``real`` there and, for each pair that moved by more than
        _SECANT_MIN on the model since the last feedback, the gain g = Δreal / Δmodel (clipped)."""
        if self._last is not None:
            d_model = state.raw.ds - self._last[0]
            d_real = real.ds - self._last[1]
            moved = np.abs(d_model) > _SECANT_MIN
            ratio = np.divide(d_real, d_model, out=np.ones_like(d_model), where=moved)
            self.gain = np.where(moved, np.clip(ratio, *_GAIN_RANGE), self.gain)
        self._last = (state.raw.ds, real.ds)
        self.offset = Measure(real.ds - self.gain * state.raw.ds, real.ground - state.raw.ground,
                               real.margin - state.raw.margin)

    def deficits(self, m: Measure) -> FloatArray:
        """How far each clearance is below its target, m (obstacle pairs, ground, CoM)."""
        return np.concatenate((self.options.target + self.extra - m.ds.ravel(), -m.ground,
                               [self.margin_target - m.margin]))

    def penalty(self, state: ModelState) -> float:
        """Φ = Σ max(0, deficit)² over the deficits above _DEFICIT_TOL, m²."""
        d = self.deficits(state.corrected)
        return float(np.sum(np.where(d > _DEFICIT_TOL, d, 0.0) ** 2))

    def solve_lambda(self, fixed: ControlPoints, lam: float) -> float | None:
        """λ giving the model curve the upper part's length, by Newton from ``lam`` (None if
        lost). The model's length is one Gauss–Legendre rule (micrometres are plenty: the
        accepted curve is re-solved exactly by :func:`backbone.solve_end_control_point`)."""
        for _ in range(_NEWTON_MAX_ITER):
            length, grad = self._length_and_gradient(self.curve(fixed, lam))
            f = length - self.length
            if abs(f) <= _MODEL_LENGTH_TOL:
                return lam
            slope = grad[-2] @ (-self.tangent)
            if not slope > 0.0:
                return None
            lam = lam - f / slope
            if not (lam > _LAMBDA_MIN and math.isfinite(lam)):
                return None
        return None

    def _length_and_gradient(self, ctrl: ControlPoints) -> tuple[float, FloatArray]:
        """Arc length (Eq. 15's integral) and its gradient ``∂L/∂G_m = ∫ T(t) B'_{h,m}(t) dt``
        (h + 1, 3) from one Gauss–Legendre rule."""
        h = ctrl.shape[0] - 1
        t, w = bezier.gauss_legendre(_GRADIENT_NODES)
        d1 = bezier.evaluate(bezier.hodograph(ctrl), t)
        speed = np.linalg.norm(d1, axis=-1)
        unit = d1 / speed[:, None]
        basis = bezier.bernstein(h - 1, t)  # B'_{h,m} = h (B_{h-1,m-1} − B_{h-1,m})
        dbasis = np.zeros((t.size, h + 1))
        dbasis[:, 1:] += h * basis
        dbasis[:, :-1] -= h * basis
        return float(w @ speed), np.einsum("n,nm,nk->mk", w, dbasis, unit)

    def point_jacobian(self, ctrl: ControlPoints, state: ModelState, free: FloatArray) -> FloatArray:
        """(18, 3, 3 F) d(model chain points)/d(free control points), λ re-solved to first order
        (points at fixed curve parameters; base points do not move).

        ``dQ/dG_m = B_m(u) I + B_{h−1}(u) r_a g_mᵀ / L_λ``: moving G_m changes the length by
        ``g_m · δ`` and λ makes up for it, moving ``G_{h−1} = G_h − λ r_a``.
        """
        h = ctrl.shape[0] - 1
        _, grad = self._length_and_gradient(ctrl)
        l_lam = grad[-2] @ (-self.tangent)
        basis = bezier.bernstein(h, state.u)  # (10, h + 1)
        jac = np.zeros((self.robot.n_links + 1, 3, 3 * free.size))
        for f, m in enumerate(free):
            jac[self.nb :, :, 3 * f : 3 * f + 3] = (basis[:, m, None, None] * np.eye(3)
                                                    + (basis[:, h - 1, None, None] / l_lam) * np.outer(self.tangent, grad[m]))
        jac[self.nb] = 0.0  # P0 is fixed
        return jac

    def constraints(self, ctrl: ControlPoints, state: ModelState, free: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Linearised rows ``A δ >= b`` of a move δ (3 F,): every clearance within the band of its
        target reaches the target (a colliding pair is lifted, a near one not pushed below)."""
        band = self.options.band
        pj = self.point_jacobian(ctrl, state, free)
        need = self.deficits(state.corrected)
        n_pairs = state.raw.ds.size
        rows = np.flatnonzero(need[:n_pairs] > -band)
        sphere_idx, link_idx = np.divmod(rows, self.robot.n_links)
        t = state.clearance.t[sphere_idx, link_idx][:, None, None]
        seg = (1.0 - t) * pj[link_idx] + t * pj[link_idx + 1]  # (K, 3, 3F): closest points' motion
        a = [self.gain.ravel()[rows, None] * np.einsum("kc,kcd->kd", state.clearance.away[sphere_idx, link_idx], seg)]
        b = [need[rows]]
        # ground: the lower end of each upper link rises with its z
        upper = self.nb + np.arange(state.raw.ground.size)
        z = state.points[:, 2]
        lower_end = np.where(z[upper] <= z[upper + 1], upper, upper + 1)
        near = np.flatnonzero(need[n_pairs:-1] > -band)
        a.append(pj[lower_end[near], 2, :])
        b.append(need[n_pairs:-1][near])
        if need[-1] > -band:
            step = 1e-6  # m, finite difference of the margin in the CoM ground position
            grad = np.array([(signed_margin(self.polygon, (state.com[:2] + step * e)[None])[0] - state.raw.margin) / step
                             for e in np.eye(2)])
            com_jac = np.einsum("j,jcd->cd", self.mass, 0.5 * (pj[:-1] + pj[1:]))[:2]
            a.append((grad @ com_jac)[None])
            b.append(need[-1:])
        return np.concatenate(a), np.concatenate(b)


def qp_move(jac: FloatArray, need: FloatArray) -> FloatArray:
    """Smallest δ with ``jac δ >= need`` (least-norm, damped): δ = Jᵀ μ, μ >= 0 from NNLS on the
    dual ``min ½ μᵀ (J Jᵀ + ε I) μ − needᵀ μ`` (the Cholesky factor L of the Gram matrix makes
    it ``min ||Lᵀ μ − L⁻¹ need||``)."""
    if jac.shape[0] == 0:
        return np.zeros(jac.shape[1])
    gram = jac @ jac.T + _DUAL_DAMPING * np.eye(jac.shape[0])
    chol = np.linalg.cholesky(gram)
    mu, _ = nnls(chol.T, np.linalg.solve(chol, need))
    return jac.T @ mu
