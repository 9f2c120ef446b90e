"""Local energies of Eq. (23) (energy.py): against independent integrations of the same
integrand, on the README's example, seeded random goals and near-cusp curves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, simpson

from snake_head_planner.curves import bezier, energy, frenet as geometry
from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.curves.energy import _ENERGY_RTOL, kronrod_rule, link_energies
from snake_head_planner.discretize.batch_backbone import discretize_batch
from snake_head_planner.discretize.discretization import discretize_curvature_torsion, sample_backbone

# the README's example goal; link 9's energy by scipy's adaptive quad and by a 2-million-point
# composite Simpson rule (both 840.4776 1/m); the 8-node Gauss-Legendre rule gave 1,253.1
EXAMPLE = (np.array([-0.2, 0.05, 0.4]), np.array([1.0, 0.0, 0.0]))
EXAMPLE_LINK9 = 840.4776

# near-cusp goals: the five of 3,000 seeded random goals (seed 7, as bench/plan_latency.py draws
# them) whose upper curve slows most, min |C'| / mean |C'| = 0.010 .. 0.026; largest local
# energies 9,715 .. 149,237 1/m
NEAR_CUSP = [
    ([-0.6017, 0.1217, 0.3471], [-0.3816, -0.7994, 0.464]),
    ([-0.5273, -0.0085, 0.0726], [0.8206, -0.2388, -0.5193]),
    ([-0.3823, 0.053, 0.2491], [-0.0026, -0.9311, 0.3649]),
    ([-0.2218, 0.4195, 0.2438], [0.1646, -0.7535, 0.6365]),
    ([-0.4055, 0.1772, 0.0701], [-0.1593, -0.9868, -0.0278]),
]
# goals of the workspace grid (Sec. 3.1.2) whose upper curve passes near an inflection inside a
# link: κ dips below geometry.KAPPA_MIN there, so τ peaks (g up to 3e8) and then jumps to 0;
# the refinement once grew 4x a round on them (the rounding floor), and a jump is never
# within its share of the tolerance. (goal, tangent, 1-based link)
NEAR_INFLECTION = [
    ([-0.7304513744288401, 0.5344119703033705, 0.11544410344671807], [0.7534975716784714, -0.4793134772512107, 0.45],
     9),
    ([-0.41718565030553734, -0.6143803111156053, 0.09160446885765562], [0.31224989991991997, 0.0, 0.95], 10),
    ([-0.5189100609544389, -0.11343795551246971, 0.2530694163500014], [0.37339906394690914, -0.3715819412236982, -0.85],
     12),
]
QUAD_RTOL = 1e-6  # issue's acceptance bound against scipy's adaptive quadrature


def _casteljau(points: list[tuple[float, float, float]], t: float) -> tuple[float, float, float]:
    pts = list(points)
    while len(pts) > 1:
        pts = [tuple((1.0 - t) * a + t * b for a, b in zip(p, q)) for p, q in zip(pts, pts[1:])]
    return pts[0]


def scalar_integrand(ctrl: np.ndarray):
    """(κ² + τ²) |C'| at one t in plain floats (de Casteljau on the hodographs, Eqs. 20–22, τ = 0
    where κ < geometry.KAPPA_MIN): written apart from energy.py's monomial, array code."""
    h1 = bezier.hodograph(ctrl)
    h2 = bezier.hodograph(h1)
    h3 = bezier.hodograph(h2)
    pts = [[tuple(map(float, p)) for p in h] for h in (h1, h2, h3)]

    def g(t: float) -> float:
        d1, d2, d3 = (_casteljau(p, t) for p in pts)
        c = (d1[1] * d2[2] - d1[2] * d2[1], d1[2] * d2[0] - d1[0] * d2[2], d1[0] * d2[1] - d1[1] * d2[0])
        c2 = sum(x * x for x in c)
        v = math.sqrt(sum(x * x for x in d1))
        kappa = math.sqrt(c2) / v**3
        tau = sum(a * b for a, b in zip(c, d3)) / c2 if kappa >= geometry.KAPPA_MIN and c2 > 0 else 0.0
        return (kappa * kappa + tau * tau) * v

    return g


def quad_energies(ctrl: np.ndarray, knots: np.ndarray) -> np.ndarray:
    g = scalar_integrand(ctrl)
    return np.array([quad(g, a, b, epsabs=0.0, epsrel=1e-12, limit=2000)[0] for a, b in zip(knots[:-1], knots[1:])])


def _backbones(robot, goals):
    out = []
    for goal, tangent in goals:
        try:
            out.append(build_backbone(robot, np.asarray(goal, float), np.asarray(tangent, float)))
        except ValueError:  # no backbone for this goal
            continue
    return out


@pytest.fixture(scope="module")
def curves(robot):
    """200 seeded random goals (as bench/plan_latency.py draws them), the near-cusp ones and
    the README example: (backbones, knots (N, 10))."""
    rng = np.random.default_rng(23)
    p0 = base_arc(robot).end
    goals = []
    while len(goals) < 200:
        rho, az, el = rng.uniform(0.15, 0.65), rng.uniform(0, 2 * np.pi), rng.uniform(0.05, np.pi / 2)
        goal = p0 + rho * np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
        goals.append((goal, rng.normal(size=3)))
    bbs = _backbones(robot, goals + NEAR_CUSP + [EXAMPLE])
    assert len(bbs) >= 200 + len(NEAR_CUSP)
    knots = np.stack([sample_backbone(robot, bb).knot_parameters for bb in bbs])
    return bbs, knots


def test_kronrod_rule_integrates_polynomials_exactly():
    x, kronrod, gauss = kronrod_rule()
    for degree in range(24):
        exact = 2.0 / (degree + 1) if degree % 2 == 0 else 0.0
        assert kronrod @ x**degree == pytest.approx(exact, abs=1e-14)  # K15: degree 22
        if degree <= 13:
            assert gauss @ x**degree == pytest.approx(exact, abs=1e-14)  # G7: degree 13
    assert np.count_nonzero(gauss) == 7
    assert abs(gauss @ x**14 - 2.0 / 15) > 1e-5  # and no more: the pair's difference estimates an error


def test_readme_example_link9_against_simpson_and_the_fixed_rule(robot):
    bb = build_backbone(robot, *EXAMPLE)
    samples = sample_backbone(robot, bb)
    disc = discretize_curvature_torsion(robot, bb, samples)
    a, b = samples.knot_parameters[:2]
    t = np.linspace(a, b, 200_001)  # a composite Simpson rule of 10^5 panels over link 9
    d = bezier.derivatives(bb.control_points, t, order=3)
    kappa = geometry.curvature(d[1], d[2])
    tau = geometry.torsion(d[1], d[2], d[3])
    simpson_value = simpson((kappa**2 + tau**2) * np.linalg.norm(d[1], axis=-1), x=t)
    assert simpson_value == pytest.approx(EXAMPLE_LINK9, rel=1e-6)
    assert disc.local_energy[8] == pytest.approx(simpson_value, rel=1e-9)
    # the 8-node Gauss-Legendre rule a link (the samples' own nodes) is 49 % off there
    fixed = samples.weights[8] @ (samples.kappa[8] ** 2 + samples.tau[8] ** 2)
    assert fixed / simpson_value - 1.0 > 0.4


def test_local_energies_match_adaptive_quad_on_random_and_near_cusp_curves(curves):
    bbs, knots = curves
    ctrl = np.stack([bb.control_points for bb in bbs])
    values, errors = link_energies(ctrl, knots)
    worst = 0.0
    for i, bb in enumerate(bbs):
        ref = quad_energies(bb.control_points, knots[i])
        rel = np.abs(values[i] / ref - 1.0)
        worst = max(worst, rel.max())
        assert rel.max() < QUAD_RTOL, (i, values[i], ref)
    print(f"worst relative difference from quad: {worst:.3g}")
    # the tolerance is what the estimates promise, and what the values meet (measured: < 1e-12)
    assert np.all(errors <= _ENERGY_RTOL * values + 1e-12)
    assert worst < 1e-9
    # the near-cusp curves are the hard ones: their largest energies are 10^4 .. 10^5 1/m
    assert values[200: 200 + len(NEAR_CUSP)].max(axis=1).min() > 5e3


def test_batched_and_single_curve_paths_give_the_same_energies(robot, curves):
    bbs, knots = curves
    ctrl = np.stack([bb.control_points for bb in bbs])
    batched = discretize_batch(robot, ctrl).local_energy
    single = np.stack([discretize_curvature_torsion(robot, bb).local_energy for bb in bbs])
    np.testing.assert_allclose(batched, single, rtol=1e-9)
    one_by_one = np.concatenate([link_energies(ctrl[i: i + 1], knots[i: i + 1])[0] for i in range(len(bbs))])
    np.testing.assert_allclose(link_energies(ctrl, knots)[0], one_by_one, rtol=1e-12)


# quad warns of the jump ("extremely bad integrand behavior"); it still meets 1e-6 with the
# jump's neighbourhood given as a break point, and the two integrations agree to 4e-9
@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize("compiled", [True, False])
def test_links_through_the_torsion_cutoff_converge(robot, compiled):
    for goal, tangent, link in NEAR_INFLECTION:
        bb = build_backbone(robot, np.array(goal), np.array(tangent))
        knots = sample_backbone(robot, bb).knot_parameters
        j = link - robot.n_base_links - 1
        values, errors = link_energies(bb.control_points[None], knots[None], compiled=compiled)
        a, b = knots[j], knots[j + 1]
        t = np.linspace(a, b, 20_001)
        d = bezier.derivatives(bb.control_points, t, order=3)
        kappa = geometry.curvature(d[1], d[2])
        assert kappa.min() < geometry.KAPPA_MIN  # the cutoff is inside the link
        g = scalar_integrand(bb.control_points)
        ref = quad(g, a, b, epsabs=0.0, epsrel=1e-12, limit=5000, points=[t[np.argmin(kappa)]])[0]
        assert values[0, j] == pytest.approx(ref, rel=QUAD_RTOL)
        # its estimate is honest (it covers the difference) and small: the jump's piece is
        # as narrow as the knots' resolution allows (measured 3e-10 .. 4e-8 relative)
        assert abs(values[0, j] - ref) <= errors[0, j] <= 1e-7 * values[0, j]


@pytest.mark.skipif(energy._energy_kernel() is None, reason="numba cannot build the energy kernel here")
def test_the_compiled_energies_match_the_numpy_twin(robot, curves):
    """1,200 seeded random curves of degree 3-6 (every tenth near a cusp) and the fixture's
    backbones, 8 links each between random knots: the twin's energies to 1e-12 (both refine
    alike) on nearly every link, and within the tolerance both promise on every one."""
    rng = np.random.default_rng(31)
    sets = []
    for degree in range(3, 7):
        ctrl = rng.normal(size=(300, degree + 1, 3))
        ctrl[::10, 2] = ctrl[::10, 1]
        knots = np.sort(rng.uniform(0.0, 1.0, (300, 9)), axis=1)
        knots[:, 0], knots[:, -1] = 0.0, 1.0
        sets.append((ctrl, knots))
    bbs, knots = curves
    sets.append((np.stack([bb.control_points for bb in bbs]), knots))
    alike = 0
    for ctrl, knots in sets:
        got, got_err = link_energies(ctrl, knots)
        want, want_err = link_energies(ctrl, knots, compiled=False)
        # (where the piece bound stopped one short of the tolerance: within their estimates)
        assert np.all(np.abs(got - want) <= np.maximum(_ENERGY_RTOL * want + 1e-12, got_err + want_err))
        alike += np.count_nonzero(np.abs(got - want) <= 1e-12 * want + 1e-15)
    assert alike >= 0.995 * sum(k.size - k.shape[0] for _, k in sets)  # measured 99.97 %


def test_a_straight_link_has_no_energy():
    ctrl = np.linspace([0.0, 0.0, 0.0], [0.4, 0.0, 0.3], 5)[None]  # a straight segment as a quartic
    values, errors = link_energies(ctrl, np.array([[0.0, 0.25, 1.0]]))
    assert np.all(values < 1e-20)  # rounding of C' x C'' only; the loop ends on the absolute floor
    assert np.all(errors <= 1e-12)
