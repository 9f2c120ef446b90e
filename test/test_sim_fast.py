"""The sim's fast per-step paths against the computations they replaced (bench/sim_rtf.py, issue 27):
each old computation is kept here, or beside the new one, and fed the same pybullet readings."""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_sim.core import contact_hull, stability_window
from snake_head_sim.core.contact_hull import hull_ccw, hull_ccw_reference
from snake_head_sim.core.physics import contacts_from
from snake_head_sim.core.simulation import Simulation

POSE_A = np.array([0.0, 0.8413, 0.0, 0.8413, 0.0, 0.8413, 0.0, -0.2212,
                   1.3421, 0.0893, 0.4615, 0.6459, 0.6898, 0.5178, 0.2455, 0.1431])
POSE_B = np.array([0.0, 0.8413, 0.0, 0.8413, 0.0, 0.8413, 0.0, 0.1299,
                   1.5647, 0.0939, 0.1883, 0.3155, 0.2582, 0.7118, 0.3068, 0.4375])
RAISE_S = 1.0  # s, a quick head raise A -> B: contacts come and go under the raised links
_COP_TOL = 1e-12  # m, the same sums in another order at most




def _reference_contact_outputs(raws: list[tuple]) -> tuple[np.ndarray, np.ndarray]:
    """The window's centre of pressure (2,) and contact hull (M, 2) as finish_window worked them
    out before the contacts were decoded step by step: every step's pybullet tuples kept, then
    decoded with ``contacts_from`` and concatenated."""
    contacts = [contacts_from(raw) for raw in raws]
    points = np.concatenate([c.points for c in contacts])
    forces = np.concatenate([c.forces for c in contacts])
    polygon = hull_ccw_reference(points[:, :2])
    cop = forces @ points[:, :2] / forces.sum() if forces.sum() > 0.0 and polygon.shape[0] else np.full(2, np.nan)
    return cop, polygon


def test_window_contacts_decoded_per_step_give_the_tuples_answer(robot, sim_params, monkeypatch):
    """Centre of pressure and contact hull of every window of a head raise equal the ones from
    pybullet's tuples kept whole (the old Window.contacts)."""
    raws: dict[int, list[tuple]] = {}
    real_add = stability_window.Window.add_contacts

    def add_and_keep(window, raw):
        raws.setdefault(window.t0_ns, []).append(raw)
        real_add(window, raw)

    monkeypatch.setattr(stability_window.Window, "add_contacts", add_and_keep)
    samples = _raise_samples(robot, sim_params)
    assert len(samples) >= int(RAISE_S / sim_params.world.time_step) // sim_params.stability_period
    t0 = sorted(raws)
    for sample in samples:
        start = max(t for t in t0 if t < sample.stamp_ns)
        cop, polygon = _reference_contact_outputs(raws[start])
        np.testing.assert_allclose(sample.cop, cop, rtol=0.0, atol=_COP_TOL)
        np.testing.assert_array_equal(sample.contact_polygon, polygon)


def _point_sets(rng: np.random.Generator):
    """Seeded sets like a window's contacts and worse: box corners repeated step after step with
    sub-0.1 um jitter, collinear rows, duplicates, and tiny sets."""
    for k in range(1200):
        kind = k % 6
        if kind == 0:  # a window: 20-60 corners, each seen on 1-40 steps with jitter
            corners = rng.uniform(-0.5, 0.5, (int(rng.integers(1, 60)), 2))
            pts = np.repeat(corners, rng.integers(1, 40, corners.shape[0]), axis=0)
            yield pts + rng.normal(scale=rng.choice([1e-9, 1e-7, 1e-4]), size=pts.shape)
        elif kind == 1:  # collinear: a link's edge
            t = rng.uniform(0.0, 1.0, int(rng.integers(2, 30)))
            yield np.column_stack((0.1 + 0.3 * t, -0.2 + 0.1 * t))
        elif kind == 2:  # on a grid: exact repeats and collinear triples everywhere
            yield rng.integers(-3, 4, (int(rng.integers(1, 50)), 2)) * 0.01
        elif kind == 3:
            yield rng.uniform(-1.0, 1.0, (int(rng.integers(0, 4)), 2))
        elif kind == 4:  # zero of both signs
            yield np.array([[0.0, 0.0], [-0.0, 0.0], [0.1, -0.0], [0.0, 0.1]])[: int(rng.integers(1, 5))]
        else:
            yield rng.normal(size=(int(rng.integers(3, 400)), 2))


@pytest.mark.parametrize("compiled", [True, False])
def test_contact_hull_equals_its_reference(compiled):
    """hull_ccw (numpy merge, compiled or Python chain) gives hull_ccw_reference's vertices
    exactly on 1,200 seeded point sets."""
    if compiled and not contact_hull.warm():
        pytest.skip("numba cannot build the hull kernel here (the Python chain runs)")
    for pts in _point_sets(np.random.default_rng(27)):
        got, want = hull_ccw(pts, compiled=compiled), hull_ccw_reference(pts)
        assert got.shape == want.shape
        np.testing.assert_array_equal(got, want)


def test_compiled_contact_merge_equals_its_numpy_twin():
    """The compiled merge (hull_kernel.merged_sorted) gives contact_hull._merged_sorted's points
    bit for bit, signed zeros included, on 1,200 seeded point sets (shuffled: repeats out of order,
    as pybullet lists a window's contacts step after step)."""
    from snake_head_planner.model import primitives

    merge = primitives.merge_kernel()
    if merge is None:
        pytest.skip("numba cannot build the merge kernel here (the numpy merge runs)")
    rng = np.random.default_rng(28)
    for pts in _point_sets(rng):
        pts = np.ascontiguousarray(pts.reshape(-1, 2)[rng.permutation(pts.reshape(-1, 2).shape[0])])
        got, want = merge(pts, contact_hull._SCALE), contact_hull._merged_sorted(pts)
        assert got.shape == want.shape
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(np.signbit(got), np.signbit(want))


def _raise_samples(robot, sim_params):
    """The stability samples of a quick head raise A -> B (every window, in order)."""
    steps = int(RAISE_S / sim_params.world.time_step)
    with Simulation(robot, sim_params, q0=POSE_A) as sim:
        times = np.linspace(0.0, RAISE_S, 6)[1:]
        s = times / RAISE_S
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        sim.accept_trajectory(robot.joint_names, times, POSE_A + np.outer(shape, POSE_B - POSE_A))
        samples = []
        for _ in range(steps // sim_params.stability_period + 2):
            sim.step(sim_params.stability_period)
            samples += sim.stability_samples()
    return samples


def test_a_window_starting_at_the_last_ones_end_gives_the_fresh_readings_samples(robot, sim_params, monkeypatch):
    """A window that opens at the step the previous one closed takes that window's end reading
    (and its decoding) as its start: the samples equal, bit for bit, those of a simulation that
    reads and decodes every window's start afresh (the old way)."""
    assert sim_params.stability_window == sim_params.stability_period  # the node's: 0 = the whole period
    shared = _raise_samples(robot, sim_params)
    real_start, real_finish = Simulation._start_window, stability_window.finish_window

    def fresh_start(self, links=None):
        real_start(self)  # reads pybullet again

    def fresh_finish(*args, start=None, **kwargs):
        return real_finish(*args, **kwargs)  # decodes window.start again

    import snake_head_sim.core.simulation as simulation

    monkeypatch.setattr(Simulation, "_start_window", fresh_start)
    monkeypatch.setattr(simulation, "finish_window", fresh_finish)
    fresh = _raise_samples(robot, sim_params)
    assert len(shared) == len(fresh) >= int(RAISE_S / sim_params.world.time_step) // sim_params.stability_period
    for a, b in zip(shared, fresh, strict=True):
        for name in ("stamp_ns", "zmp", "com", "zmp_margin", "com_margin", "stable", "support_polygon", "cop",
                     "cop_margin", "contact_polygon"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _polygon_cases(rng: np.random.Generator):
    """Seeded (polygon, points) pairs: hulls of random sets (CCW, 3-40 vertices), segments and
    single points, with points inside, outside, on vertices, on edges and far away."""
    from snake_head_planner.model.primitives import hull_indices

    for k in range(1500):
        kind = k % 5
        if kind == 0:
            pts = rng.uniform(-0.3, 0.3, (int(rng.integers(1, 2)), 2))  # a point
        elif kind == 1:
            pts = rng.uniform(-0.3, 0.3, (2, 2))  # a segment
        else:
            cloud = rng.normal(scale=rng.choice([1e-3, 0.1, 1.0]), size=(int(rng.integers(3, 60)), 2))
            pts = cloud[hull_indices(cloud)]
            if pts.shape[0] < 3:
                continue
        n = int(rng.integers(1, 8))
        query = rng.uniform(-1.0, 1.0, (n, 2)) * rng.choice([0.01, 0.5, 100.0])
        query[: min(n, 2)] = pts[rng.integers(0, pts.shape[0], min(n, 2))]  # on vertices
        if pts.shape[0] >= 2 and n > 2:
            t = rng.uniform()
            query[2] = (1 - t) * pts[0] + t * pts[1]  # on an edge
        yield pts, query


def test_compiled_polygon_margins_equal_the_numpy_twin():
    """signed_margin's kernel (the sim's window margins) gives the numpy twin's signed distances
    on 1,200+ seeded polygons and points: equal to rounding (1e-15 m), the same sign inside /
    outside; single points (2,) and clockwise polygons (refused) as the twin."""
    from snake_head_planner.judge import stability

    if not stability.margin_kernel_ready():
        pytest.skip("numba cannot build the margins' kernel here (the numpy twin runs)")
    cases = 0
    for poly, query in _polygon_cases(np.random.default_rng(2027)):
        want = stability.signed_margin(poly, query)
        got = stability.signed_margin(poly, query, compiled=True)
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-15)
        assert np.array_equal(np.signbit(got), np.signbit(want))
        one = stability.signed_margin(poly, query[0], compiled=True)
        assert np.ndim(one) == 0 and abs(float(one) - float(stability.signed_margin(poly, query[0]))) <= 1e-15
        cases += 1
    assert cases >= 1000
    clockwise = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    with pytest.raises(ValueError, match="counter-clockwise"):
        stability.signed_margin(clockwise, np.zeros(2), compiled=True)
    nan = stability.signed_margin(clockwise[::-1], np.array([np.nan, 0.0]), compiled=True)
    assert np.isnan(nan) and np.isnan(stability.signed_margin(clockwise[::-1], np.array([np.nan, 0.0])))
