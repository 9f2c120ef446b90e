"""The Sec. 3.2 threshold study: Fig. 17's columns against a direct per-sample computation,
the threshold range, the deduplicated fits, the claims and the command's errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from snake_head_planner.curves.backbone import build_backbone
from snake_head_planner.discretize.discretization import sample_backbone
from snake_head_planner.discretize.modified import ModifiedOptions, discretize_modified
from snake_head_planner.model.config import default_robot_file
from snake_head_planner.studies import threshold_study as ts, workspace_study
from snake_head_planner.studies.columnar import read_columns
from snake_head_sim.cli.main import main


@pytest.fixture(scope="module")
def robot_text():
    return default_robot_file().read_text()


@pytest.fixture(scope="module")
def workspace_dir(tmp_path_factory, robot_text):
    out = tmp_path_factory.mktemp("ws_for_threshold")
    workspace_study.run_workspace(robot_text, out, n0=30, n1=20, progress=False, plots=False)
    return out


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, robot_text, workspace_dir):
    out = tmp_path_factory.mktemp("threshold")
    summary = ts.run_threshold_study(robot_text, workspace_dir, out, n_curves=4, n_thresholds=6, seed=7,
                                     chunk=2, progress=False)
    return out, summary


def test_fig17_columns_match_a_direct_per_sample_computation(robot, tiny, workspace_dir):
    out, s = tiny
    ws_cols = read_columns(workspace_dir / workspace_study.RESULT_FILE)[0]
    res = read_columns(out / ts.RESULT_FILE)[0]
    rows = np.searchsorted(ws_cols["curve"], res["curve"])
    thresholds = np.array([c["threshold"] for c in s["per_threshold"]])
    direct = np.empty((rows.size, thresholds.size))
    for i, r in enumerate(rows):
        backbone = build_backbone(robot, ws_cols["goal"][r], ws_cols["tangent"][r])
        samples = sample_backbone(robot, backbone)
        for j, t in enumerate(thresholds):  # every sample fitted on its own: no deduplication
            direct[i, j] = discretize_modified(robot, backbone, samples, ModifiedOptions(energy_threshold=t))[1].error_stm
    np.testing.assert_allclose(res["enm"], direct, rtol=1e-12)
    for j, col in enumerate(s["per_threshold"]):
        assert col["enm_min"] == pytest.approx(direct[:, j].min())
        assert col["enm_median"] == pytest.approx(np.median(direct[:, j]))
        assert col["enm_max"] == pytest.approx(direct[:, j].max())
    assert s["n_samples"] == 24 and res["fits"].sum() == s["n_fits"] <= 24
    assert (out / "fig17_threshold_error.png").stat().st_size > 10_000


def test_threshold_range_spans_the_base_and_the_largest_local_energy(robot, tiny, workspace_dir):
    out, s = tiny
    ws_cols = read_columns(workspace_dir / workspace_study.RESULT_FILE)[0]
    res = read_columns(out / ts.RESULT_FILE)[0]
    energy = ws_cols["local_energy"][np.searchsorted(ws_cols["curve"], res["curve"])]
    radius = robot.base_length / robot.base_central_angle
    base_max = robot.link_lengths[: robot.n_base_links].max() / radius**2  # ∫ κ² ds of a full base link
    lo, hi = s["threshold_range"]
    assert lo == pytest.approx(base_max, rel=1e-9)
    assert hi == pytest.approx(energy.max(), rel=1e-9)
    log10 = [c["log10_threshold"] for c in s["per_threshold"]]
    np.testing.assert_allclose(np.diff(log10), np.diff(log10)[0])
    # at the top threshold no link exceeds it (the largest is equal): every sample is curvature-torsion
    assert np.all(res["first_link"][:, -1] == 0)
    np.testing.assert_allclose(res["enm"][:, -1], ws_cols["enm"][np.searchsorted(ws_cols["curve"], res["curve"])])


def test_draws_are_seeded_and_without_replacement():
    a = ts.draw_curves(np.arange(100, 200), 30, seed=1)
    np.testing.assert_array_equal(a, ts.draw_curves(np.arange(100, 200), 30, seed=1))
    assert np.unique(a).size == 30 and a.min() >= 100 and a.max() < 200
    assert not np.array_equal(a, ts.draw_curves(np.arange(100, 200), 30, seed=2))
    with pytest.raises(ValueError, match="cannot draw 5"):
        ts.draw_curves(np.arange(4), 5, seed=0)


def test_claims_on_known_columns():
    cols = [{"log10_threshold": t, "enm_median": m, "enm_max": x}
            for t, m, x in [(0.3, 0.010, 0.2), (1.0, 0.0104, 0.25), (2.0, 0.02, 0.30), (3.3, 0.03, 0.36),
                            (4.0, 0.04, 0.36)]]
    claims = ts.check_claims(cols)
    assert claims["small_variation"]["relative_spread"] == pytest.approx(0.04)
    assert claims["small_variation"]["holds"]
    assert claims["max_plateau"]["holds"] and claims["max_plateau"]["plateau_from_log10"] == 3.3
    cols[-1]["enm_max"] = 0.37
    assert not ts.check_claims(cols)["max_plateau"]["holds"]


def test_threshold_command_json_and_bad_input(tmp_path, workspace_dir, capsys):
    out = tmp_path / "ts"
    args = ["threshold-study", "--workspace", str(workspace_dir), "--no-progress", "--no-plots", "--workers", "1"]
    assert main(args + ["--curves", "2", "--thresholds", "3", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_samples"] == 6 and "seconds" in doc
    assert [sorted(c)[:4] for c in doc["per_threshold"]][0] == ["enm_max", "enm_median", "enm_min", "enm_q1"]
    assert doc["per_threshold"] == sorted(doc["per_threshold"], key=lambda c: c["log10_threshold"])
    cases = [
        (args + ["--curves", "0"], "--curves must be"),
        (args + ["--thresholds", "-1"], "--thresholds must be"),
        (args + ["--curves", "10000000"], "more than the"),
        (["threshold-study", "--workspace", str(tmp_path / "none"), "--out", str(tmp_path / "x")],
         "run `snake-head workspace"),
        (args + ["--curves", "3", "--thresholds", "3", "--out", str(out)], "holds threshold-study"),
        (args + ["--curves", "2", "--thresholds", "3", "--out", str(workspace_dir)], "holds workspace"),
    ]
    for argv, message in cases:
        code = main(argv)
        err = capsys.readouterr().err
        assert code != 0 and message in err and err.count("\n") == 1, (argv, err)
