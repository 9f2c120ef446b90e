"""The two readings of Section 3 (study_readings): the paper's Eq. (24) alone against the
planner's modified method in the threshold and workspace studies, the bound of Eq. (17), the
workspace's sensitivity table, the spiral's prefix hull, and ``--reading``'s bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.discretize.discretization import (
    discretization_error,
    discretize_curvature_torsion,
    sample_backbone,
)
from snake_head_planner.discretize.modified import discretize_modified
from snake_head_planner.model.config import default_robot_file
from snake_head_planner.model.kinematics import chain_points_from_frames, link_frames
from snake_head_planner.studies import threshold_study as ts, workspace_study
from snake_head_planner.studies.columnar import read_columns
from snake_head_planner.studies.spiral import prefix_path_length_for_volume, spiral_hulls
from snake_head_planner.studies.study_readings import READINGS, base_gap_integral, modified_options
from snake_head_sim.cli.main import main


@pytest.fixture(scope="module")
def robot_text():
    return default_robot_file().read_text()


@pytest.fixture(scope="module")
def workspace_dir(tmp_path_factory, robot_text):
    out = tmp_path_factory.mktemp("ws_readings")
    summary = workspace_study.run_workspace(robot_text, out, n0=30, n1=20, progress=False, plots=False,
                                            reading="paper", modified_sample=6)
    return out, summary


@pytest.fixture(scope="module")
def both(tmp_path_factory, robot_text, workspace_dir):
    """One threshold-study folder that ran the default reading, then the paper reading."""
    out = tmp_path_factory.mktemp("threshold_readings")
    kwargs = dict(n_curves=4, n_thresholds=5, seed=3, chunk=2, progress=False)
    first = ts.run_threshold_study(robot_text, workspace_dir[0], out, plots=False, **kwargs)
    second = ts.run_threshold_study(robot_text, workspace_dir[0], out, reading="paper", **kwargs)
    return out, first, second


def test_reading_options():
    paper = modified_options("paper", 3.0)
    assert (paper.head_position_weight, paper.head_tangent_weight, paper.global_refine, paper.head_constraint) == (
        0.0, 0.0, False, False)
    assert paper.energy_threshold == 3.0 and paper.window == 3
    default = modified_options("default")
    assert default.head_position_weight > 0 and default.global_refine
    with pytest.raises(ValueError, match="reading must be one of default, paper, got 'both'"):
        modified_options("both")


def test_eq17_bound_is_0289_and_holds_for_any_upper_chain(robot):
    bound = ts.study_enm_bound(robot)
    assert bound == pytest.approx(0.289, abs=5e-4)  # the figure for these link lengths
    assert robot.upper_length**2 / robot.total_length**2 < bound < 0.3649
    # the base term, independently: a 200,001-point trapezoid rule over the base links
    arc = base_arc(robot)
    ct_frames = link_frames(robot, discretize_curvature_torsion(
        robot, build_backbone(robot, arc.end + [0.0, 0.0, 0.3], np.array([0.0, 0.0, 1.0]))).q)
    s = np.linspace(0.0, robot.base_length, 200_001)
    link = np.minimum(np.searchsorted(robot.joint_arclengths, s, side="right") - 1, robot.n_base_links - 1)
    chain = ct_frames[link, :3, 3] + (s - robot.joint_arclengths[link])[:, None] * ct_frames[link, :3, 0]
    gap = np.linalg.norm(arc.point_at_arclength(s) - chain, axis=1)
    trapezoid = float(np.sum(0.5 * (gap[1:] + gap[:-1]) * np.diff(s)))
    assert base_gap_integral(robot, ct_frames, arc) == pytest.approx(trapezoid, rel=1e-6)
    # Eq. (17) of random upper chains (any angles within the limits) on seeded curves stays below it
    rng = np.random.default_rng(23)
    worst = 0.0
    for _ in range(40):
        goal = arc.end + rng.uniform([-0.5, -0.5, 0.05], [0.5, 0.5, 0.6])
        try:
            backbone = build_backbone(robot, goal, rng.normal(size=3))
        except ValueError:
            continue
        samples = sample_backbone(robot, backbone)
        for _ in range(5):
            ct_q = discretize_curvature_torsion(robot, backbone, samples).q
            q = ct_q.copy()
            nb = robot.n_base_links
            q[nb - 1:] = rng.uniform(robot.lower_limits[nb - 1:], robot.upper_limits[nb - 1:])
            frames = link_frames(robot, q)
            np.testing.assert_allclose(frames[: nb + 1, :3, 3], link_frames(robot, ct_q)[: nb + 1, :3, 3])
            worst = max(worst, discretization_error(robot, samples, frames))
    assert 0.1 < worst <= bound


def test_both_readings_in_one_folder(both, workspace_dir, robot):
    out, first, second = both
    assert first["reading"] == "default" and list(first["readings"]) == ["default"]
    assert second["reading"] == "paper" and list(second["readings"]) == list(READINGS)
    assert second["readings"]["default"] == first["readings"]["default"]  # read back, not refitted
    assert second["per_threshold"] == second["readings"]["paper"]["per_threshold"]
    for name in READINGS:
        res = read_columns(out / ts.result_file(name))[0]
        r = second["readings"][name]
        for j, (col, col17) in enumerate(zip(r["per_threshold"], r["per_threshold_eq17"])):
            assert col["enm_median"] == pytest.approx(np.median(res["enm"][:, j]))
            assert col17["enm_max"] == pytest.approx(res["enm_eq17"][:, j].max())
        assert np.all(res["enm_eq17"] <= second["enm_bound_eq17"])
    # the default pulls the head onto its goal; Eq. (24) alone does not
    assert second["readings"]["default"]["head_error_median"] < 0.5 * second["readings"]["paper"]["head_error_median"]
    for png in ("fig17_threshold_error.png", "fig17_threshold_error_paper.png", "fig17_readings.png"):
        assert (out / png).stat().st_size > 10_000
    assert json.loads((out / "summary.json").read_text())["readings"].keys() == set(READINGS)


def test_paper_reading_matches_a_direct_per_sample_fit(both, workspace_dir, robot):
    out, _, s = both
    ws_cols = read_columns(workspace_dir[0] / workspace_study.RESULT_FILE)[0]
    res = read_columns(out / ts.result_file("paper"))[0]
    rows = np.searchsorted(ws_cols["curve"], res["curve"])
    for i, r in enumerate(rows):
        backbone = build_backbone(robot, ws_cols["goal"][r], ws_cols["tangent"][r])
        samples = sample_backbone(robot, backbone)
        for j, col in enumerate(s["per_threshold"]):
            disc, fit = discretize_modified(robot, backbone, samples, modified_options("paper", col["threshold"]))
            assert res["enm"][i, j] == pytest.approx(fit.error_stm, rel=1e-12)
            assert res["enm_eq17"][i, j] == pytest.approx(disc.error, rel=1e-12)
            assert res["head_error"][i, j] == pytest.approx(fit.head_error, rel=1e-9, abs=1e-12)


def test_workspace_sensitivity_and_modified_heads(workspace_dir, robot, robot_text):
    out, s = workspace_dir
    cols = read_columns(out / workspace_study.RESULT_FILE)[0]
    rows = {r["conditions"]: r for r in s["sensitivity"]}
    paper = cols["valid_paper"]
    limits = paper & cols["limits_ok"]
    margin = limits & (cols["base_margin"] >= 0.03)
    near = paper & (np.linalg.norm(cols["head"] - cols["goal"], axis=1) <= 0.01)
    for name, mask in (("paper conditions", paper), ("paper + joint limits", limits),
                       ("paper + joint limits + CoM margin 3 cm", margin),
                       ("full conditions (the planner's)", cols["valid_full"]),
                       ("paper, head within 1 cm of its goal (a filter)", near)):
        assert rows[name]["n_valid"] == mask.sum()
        expected = ConvexHull(cols["head"][mask]).volume if mask.sum() >= 4 else 0.0
        assert rows[name]["hull_volume"] == pytest.approx(expected)
    assert rows["paper conditions"]["hull_volume"] == s["hull_volume"]
    m = s["modified_heads"]
    assert m["reading"] == "paper" and m["sample"] == 6
    sample = ts.draw_curves(np.flatnonzero(cols["status"] == 0), 6, workspace_study.MODIFIED_SEED)
    assert m["n_valid_curvature_torsion"] == cols["valid_paper"][sample].sum()
    # the heads are the chain tips of a direct paper-reading fit at the paper's E_t
    chunk = workspace_study.modified_heads_task(robot_text, cols["curve"][sample], cols["goal"][sample],
                                                cols["tangent"][sample], "paper")
    for i, r in enumerate(sample):
        backbone = build_backbone(robot, cols["goal"][r], cols["tangent"][r])
        disc, _ = discretize_modified(robot, backbone, sample_backbone(robot, backbone), modified_options("paper"))
        np.testing.assert_allclose(chunk["head"][i], chain_points_from_frames(robot, disc.frames)[-1], atol=1e-12)
    assert m["n_valid_modified"] == chunk["valid_paper"].sum()


def test_prefix_hull_length_of_a_known_path():
    path = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
    at_tetra = 1.0 + 2.0 * math.sqrt(2.0)  # hull 1/6 after four points; 1/2 after the fifth
    assert prefix_path_length_for_volume(path, 1.0 / 6.0) == pytest.approx(at_tetra)
    assert prefix_path_length_for_volume(path, 1.0 / 3.0) == pytest.approx(at_tetra + math.sqrt(2.0) / 2.0)
    assert prefix_path_length_for_volume(path, 0.6) is None


def test_spiral_hull_contradicts_the_printed_parameters(robot):
    sp = spiral_hulls(robot, n_states=120)
    assert sp["hull_volume_on_curve"] > 5 * sp["paper_hull_volume"]
    assert sp["head_path_length_on_curve"] == pytest.approx(robot.upper_length, rel=0.01)
    assert 0.4 < sp["path_length_for_paper_volume"] < 0.6


@pytest.mark.parametrize("command", [["threshold-study"], ["workspace"]])
def test_unknown_reading_is_one_line_and_exit_2(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main(command + ["--reading", "both"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and "--reading: invalid choice: 'both'" in err
