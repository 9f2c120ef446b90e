"""The Sec. 3.1.2 workspace study: batched solve/discretize against the per-goal code, the grid,
both condition sets against independent checks, hull volumes, identical results in-process /
on 2 processes / on a 2-worker Dask LocalCluster, resume after an interruption, bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from snake_head_planner.curves import batch_arclength
from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.discretize import batch_backbone as bb
from snake_head_planner.discretize.discretization import discretize_curvature_torsion
from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.judge.collision import SelfCollisionModel
from snake_head_planner.judge.stability import centre_of_mass, signed_margin
from snake_head_planner.model.config import default_robot_file
from snake_head_planner.model.kinematics import chain_points, link_centres, link_frames
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.studies import workspace as ws, workspace_study
from snake_head_planner.studies.columnar import read_columns
from snake_head_sim.cli.main import main

N0 = 200  # small grid: 4,000 curves


@pytest.fixture(scope="module")
def robot_text():
    return default_robot_file().read_text()


def _random_goals(robot, n, seed):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d[:, 2] = np.abs(d[:, 2])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    goals = base_arc(robot).end + d * robot.upper_length * rng.random(n)[:, None] ** (1 / 3)
    tangents = rng.normal(size=(n, 3))
    return goals, tangents / np.linalg.norm(tangents, axis=1, keepdims=True)


def test_batched_backbones_match_the_per_goal_solver_and_discretization(robot):
    goals, tangents = _random_goals(robot, 80, seed=3)
    lam, status = bb.solve_lambdas(robot, goals, tangents)
    ok = np.flatnonzero(status == bb.SOLVED)
    disc = bb.discretize_batch(robot, bb.upper_control_points(robot, goals[ok], tangents[ok], lam[ok]))
    solved = 0
    for i in range(goals.shape[0]):
        try:
            ref = build_backbone(robot, goals[i], tangents[i])
        except Refusal as exc:
            assert bb.STATUS_NAMES[int(status[i])] == exc.code
            continue
        assert status[i] == bb.SOLVED
        k = int(np.searchsorted(ok, i))
        ct = discretize_curvature_torsion(robot, ref)
        assert lam[i] == pytest.approx(ref.upper.lam, abs=1e-9)
        np.testing.assert_allclose(disc.q[k], ct.q, atol=1e-8)
        assert disc.error[k] == pytest.approx(ct.error, abs=1e-10)
        np.testing.assert_allclose(disc.local_energy[k], ct.local_energy, rtol=1e-6, atol=1e-8)
        solved += 1
    assert solved >= 50 and solved < goals.shape[0]  # both solved and refused goals were compared


def test_batched_kernels_match_their_references(robot):
    from snake_head_planner.curves import frenet as geometry
    from snake_head_planner.model import primitives

    rng = np.random.default_rng(5)
    t = rng.random((50, 82))
    t[0, :3] = [0.0, 1.0, 0.5]
    for d, basis in zip(range(4, 0, -1), bb._bernstein_family(4, t)):
        np.testing.assert_array_equal(basis, bb._bernstein_any(d, t))  # bit for bit
    # the Bishop frame by reflections applied to the vector = the one by 3 x 3 maps, to rounding
    goals, tangents = _random_goals(robot, 40, seed=8)
    lam, status = bb.solve_lambdas(robot, goals, tangents)
    ok = status == bb.SOLVED
    ctrl = bb.upper_control_points(robot, goals[ok], tangents[ok], lam[ok])
    tt = np.broadcast_to(np.linspace(0.0, 1.0, 82), (ctrl.shape[0], 82))
    from snake_head_planner.curves import bezier
    pts = bb._bernstein_any(4, tt) @ ctrl
    d1 = bb._bernstein_any(3, tt) @ bezier.hodograph(ctrl)
    tan = d1 / np.linalg.norm(d1, axis=-1, keepdims=True)
    r0 = geometry.cross(tan[:, 0], np.array([0.0, 0.0, 1.0]))
    r0 /= np.linalg.norm(r0, axis=-1, keepdims=True)
    np.testing.assert_allclose(primitives.rotation_minimizing_frames(pts, tan, r0, compiled=False),
                               geometry.rotation_minimizing_frames(pts, tan, r0, compiled=False), atol=1e-13)
    # the arc-length inversion's packed, blocked Newton = the per-entry rule it restates (numpy
    # twins both: the compiled ones are checked against them in test_arclength_kernel)
    s = np.broadcast_to(np.linspace(0.0, robot.upper_length, 82), (ctrl.shape[0], 82))
    t_up = batch_arclength.parameters_at_arclength(ctrl, s, compiled=False)
    for i in range(0, ctrl.shape[0], 7):
        np.testing.assert_allclose(t_up[i], bezier.parameters_at_arclength(ctrl[i], s[i], compiled=False), atol=1e-12)


def test_hemisphere_grid_fills_the_hemisphere_evenly(robot):
    centre = base_arc(robot).end
    r0 = robot.upper_length
    pts = ws.hemisphere_grid(20_000, r0, centre)
    rel = pts - centre
    assert np.all(np.linalg.norm(rel, axis=1) <= r0 + 1e-12) and np.all(rel[:, 2] >= 0)
    # any region holds its share of the volume: inner ball of half the radius = 1/8, upper
    # slab z > r0/2 = (5/16) of the hemisphere (cap volume over hemisphere volume), x > 0 = 1/2
    r = np.linalg.norm(rel, axis=1)
    assert np.mean(r < r0 / 2) == pytest.approx(1 / 8, abs=0.005)
    assert np.mean(rel[:, 2] > r0 / 2) == pytest.approx(5 / 16, abs=0.005)
    assert np.mean(rel[:, 0] > 0) == pytest.approx(0.5, abs=0.005)
    dirs = ws.sphere_directions(20)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    assert np.linalg.norm(dirs.mean(axis=0)) < 0.05  # spread over the whole sphere
    goals, tangents = ws.curve_goals(robot, 10, 20, np.array([0, 19, 20, 199]))
    np.testing.assert_allclose(goals[0], goals[1])
    np.testing.assert_allclose(tangents[[0, 2]], dirs[[0, 0]])


def test_condition_sets_match_independent_checks(robot):
    goals, tangents = ws.curve_goals(robot, N0, 20, np.arange(0, 4000, 7))
    lam, status = bb.solve_lambdas(robot, goals, tangents)
    ok = status == bb.SOLVED
    disc = bb.discretize_batch(robot, bb.upper_control_points(robot, goals[ok], tangents[ok], lam[ok]))
    model = SelfCollisionModel(robot)
    checks = ws.check_curves(robot, disc.q, disc.frames, model)
    # full = what the judge's explaining path accepts, state by state
    acceptance = Acceptance(robot, model=model)
    np.testing.assert_array_equal(checks.valid_full, [acceptance.state(q).ok for q in disc.q])
    # paper: per configuration, its own hull of tail + base joints, FCL on every pair
    nb = robot.n_base_links
    for i in range(disc.q.shape[0]):
        pts = chain_points(robot, disc.q[i])
        base = pts[: nb + 1, :2]
        poly = base[ConvexHull(base).vertices]
        frames = link_frames(robot, disc.q[i])
        inside = signed_margin(poly, centre_of_mass(robot, frames)[:2]) > 0
        above = link_centres(robot, frames)[nb:, 2].min() >= -1e-9
        free = model.pair_distances(frames).min() >= -1e-9
        assert checks.valid_paper[i] == (inside and above and free), i
    assert 0 < checks.valid_paper.sum() < disc.q.shape[0]


def test_batched_support_margins_equal_one_hull_per_configuration_bit_for_bit(robot):
    from snake_head_planner.judge.stability import signed_margin, support_margins, support_margins_many, support_polygon

    def reference(frames, xy):  # one Qhull hull and one signed_margin per configuration
        return np.array([signed_margin(support_polygon(robot, f), p) for f, p in zip(frames, xy)])

    goals, tangents = ws.curve_goals(robot, N0, 20, np.arange(0, 4000, 3))
    lam, status = bb.solve_lambdas(robot, goals, tangents)
    ok = status == bb.SOLVED
    frames = bb.discretize_batch(robot, bb.upper_control_points(robot, goals[ok], tangents[ok], lam[ok])).frames
    com = centre_of_mass(robot, frames)[:, :2]
    rng = np.random.default_rng(1)
    for xy in (com, com + rng.normal(scale=0.05, size=com.shape)):
        np.testing.assert_array_equal(support_margins(robot, frames, xy), reference(frames, xy))
    # several points per configuration (the timing's ZMP and CoM samples) and bases that differ
    mixed = np.concatenate((frames[:40], link_frames(robot, np.zeros((5, robot.n_joints)))))
    many = rng.normal(scale=0.1, size=(mixed.shape[0], 3, 2)) + centre_of_mass(robot, mixed)[:, None, :2]
    got = support_margins_many(robot, mixed, many)
    for q in range(3):
        np.testing.assert_array_equal(got[:, q], reference(mixed, many[:, q]))
    # uncertain hulls go to support_polygon: an upper joint put on the ground exactly on the line
    # of a base hull edge, and another 1e-12 m off a base corner
    pts_frames = frames[:3].copy()
    corner = pts_frames[0, 0, :3, 3]
    pts_frames[1, -1, :3, 3] = [corner[0] + 1e-12, corner[1], 0.0]
    pts_frames[2, -1, :3, 3] = [corner[0], corner[1] - 0.3, 0.0]
    np.testing.assert_array_equal(support_margins(robot, pts_frames, com[:3]), reference(pts_frames, com[:3]))


def test_hull_volume_of_known_point_sets():
    rng = np.random.default_rng(0)
    cube = np.array([[x, y, z] for x in (0, 2) for y in (0, 2) for z in (0, 2)], float)
    assert ws.hull_volume(np.vstack((cube, rng.random((50, 3)) * 2))) == pytest.approx(8.0)
    tetra = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    assert ws.hull_volume(tetra) == pytest.approx(1 / 6)
    d = rng.normal(size=(20_000, 3))
    sphere = 0.3 * d / np.linalg.norm(d, axis=1, keepdims=True)
    assert ws.hull_volume(sphere) == pytest.approx(4 / 3 * math.pi * 0.3**3, rel=0.005)
    assert ws.hull_volume(np.zeros((3, 3))) == 0.0
    assert ws.hull_volume(np.column_stack((rng.random((10, 2)), np.zeros(10)))) == 0.0  # flat


def _columns(path):
    return read_columns(path / workspace_study.RESULT_FILE)[0]


def _assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture(scope="module")
def in_process(tmp_path_factory, robot_text):
    out = tmp_path_factory.mktemp("ws_in_process")
    summary = workspace_study.run_workspace(robot_text, out, n0=N0, chunk=1000, progress=False, plots=True)
    return out, summary


def test_small_grid_in_process_summary_and_files(in_process):
    out, s = in_process
    cols = _columns(out)
    assert s["n_curves"] == N0 * 20 == cols["curve"].size
    np.testing.assert_array_equal(cols["curve"], np.arange(N0 * 20))
    valid = cols["valid_paper"]
    assert s["n_valid"] == valid.sum() and s["valid_fraction"] == pytest.approx(valid.mean())
    assert s["hull_volume"] == pytest.approx(ConvexHull(cols["head"][valid]).volume)
    assert 0 < s["hull_volume"] < s["hemisphere_volume"] * 1.5
    assert (out / "fig15_head_points.png").stat().st_size > 10_000
    assert (out / "fig16a_hull.png").stat().st_size > 10_000
    assert json.loads((out / "summary.json").read_text())["n_valid"] == s["n_valid"]


def test_small_grid_identical_on_two_processes_and_a_local_cluster(in_process, tmp_path, robot_text):
    from dask.distributed import Client, LocalCluster

    ref = _columns(in_process[0])
    workspace_study.run_workspace(robot_text, tmp_path / "pool", n0=N0, chunk=1000, workers=2, progress=False,
                                  plots=False)
    _assert_same(ref, _columns(tmp_path / "pool"))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster):
            workspace_study.run_workspace(robot_text, tmp_path / "dask", n0=N0, chunk=1000,
                                          scheduler=cluster.scheduler_address, progress=False, plots=False)
    _assert_same(ref, _columns(tmp_path / "dask"))


def test_interrupted_run_resumes_to_the_same_result(in_process, tmp_path, robot_text, monkeypatch):
    calls = []
    real = ws.workspace_task

    def dies_on_third_chunk(*args):
        calls.append(args)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(ws, "workspace_task", dies_on_third_chunk)
    with pytest.raises(KeyboardInterrupt):
        workspace_study.run_workspace(robot_text, tmp_path, n0=N0, chunk=1000, progress=False, plots=False)
    assert len(list((tmp_path / "chunks").glob("*.npz"))) == 2
    monkeypatch.setattr(ws, "workspace_task", real)
    (tmp_path / "chunks" / "ws_000001000.npz").write_bytes(b"truncated by a killed run")
    s = workspace_study.run_workspace(robot_text, tmp_path, n0=N0, chunk=1000, progress=False, plots=False)
    assert s["chunks_resumed"] == 1  # the good chunk; the truncated one is computed again
    _assert_same(_columns(in_process[0]), _columns(tmp_path))


def test_workspace_command_json_and_bad_input(tmp_path, capsys):
    out = tmp_path / "ws"
    assert main(["workspace", "--n0", "20", "--n1", "4", "--workers", "1", "--out", str(out), "--json",
                 "--no-progress", "--no-plots"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("n_curves", "n_valid", "valid_fraction", "hull_volume", "conditions", "seconds"):
        assert key in doc
    assert doc["n_curves"] == 80 and doc["conditions"] == "paper"
    cases = [
        (["--n0", "0"], "--n0 must be"),
        (["--n1", "-3"], "--n1 must be"),
        (["--n0", "100000", "--n1", "100000"], "curves is more than"),
        (["--workers", "0"], "--workers must be"),
        (["--n0", "30", "--n1", "4"], "holds workspace with other settings"),  # out holds the 20 x 4 study
        (["--n0", "20", "--n1", "4", "--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
    ]
    for extra, message in cases:
        target = out if "holds" in message else tmp_path / "other"
        code = main(["workspace", "--out", str(target), "--no-progress", "--no-plots", "--workers", "1"] + extra)
        err = capsys.readouterr().err
        assert code != 0 and message in err and err.count("\n") == 1, (extra, err)


def test_each_worker_thread_has_its_own_collision_model():
    """A query moves a SelfCollisionModel's FCL objects: study workers keep one per thread (a Dask
    worker may run several threads), built once, never one shared by id(robot)."""
    import threading

    from snake_head_planner.studies.studies_runner import collision_model_of

    text = Path(default_robot_file()).read_text(encoding="utf-8")
    here = collision_model_of(text)
    assert collision_model_of(text) is here
    seen = []
    worker = threading.Thread(target=lambda: seen.extend([collision_model_of(text), collision_model_of(text)]))
    worker.start()
    worker.join()
    assert seen[0] is seen[1] and seen[0] is not here
