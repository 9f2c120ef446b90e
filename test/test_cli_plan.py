"""`snake-head plan` as a user runs it: JSON fields, exit codes, one-line errors, batches."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from snake_head_planner.curves.backbone import build_backbone
from snake_head_planner.model.kinematics import chain_points

SPEC_FIELDS = {
    "status", "reason", "joint_names", "joint_positions", "control_points", "base_arc", "link_points",
    "discretization_error", "method", "local_energy", "energy_threshold", "com", "support_polygon",
    "stable", "stability_margin", "self_collision", "min_ground_clearance", "min_obstacle_distance",
    "planning_ms",
}


def snake_head(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", *args], capture_output=True, text=True,
                          input=stdin, timeout=120)


def test_plan_json_has_every_spec_field(robot):
    res = snake_head("plan", "--position", "-0.2", "0.05", "0.4", "--tangent", "1", "0", "0", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert SPEC_FIELDS <= out.keys()
    assert out["status"] == "ok" and out["reason"] == ""
    assert out["joint_names"] == [f"joint_{i}" for i in range(1, 17)]
    q = np.array(out["joint_positions"])
    pts = np.array(out["link_points"])
    assert pts.shape == (18, 3)
    np.testing.assert_allclose(pts, chain_points(robot, q), atol=1e-9)
    ctrl = np.array(out["control_points"])
    assert ctrl.shape[0] >= 5 and ctrl.shape[1] == 3
    np.testing.assert_allclose(ctrl[-1], [-0.2, 0.05, 0.4], atol=1e-12)
    np.testing.assert_allclose(ctrl, build_backbone(robot, [-0.2, 0.05, 0.4], [1, 0, 0]).control_points, atol=1e-9)
    assert set(out["base_arc"]) >= {"center", "radius", "start", "end", "normal"}
    assert len(out["local_energy"]) == 17
    assert out["method"] == "modified" and out["first_optimized_link"] == 9
    assert 0 < out["discretization_error_stm"] < out["discretization_error"] * 1.5
    assert out["energy_threshold"] == 2.25
    assert out["valid"] is True and out["stable"] is True and out["self_collision"] is False
    assert out["stability_margin"] > 0 and out["min_ground_clearance"] >= -1e-9
    assert out["head_position_error"] < 0.01
    assert len(out["support_polygon"]) >= 3 and len(out["com"]) == 3
    assert out["min_obstacle_distance"] is None


def test_plan_method_flag_and_invalid_plan_exit_code():
    ct = snake_head("plan", "--position", "-0.2", "0.05", "0.4", "--tangent", "1", "0", "0", "--json",
                    "--method", "curvature_torsion")
    assert json.loads(ct.stdout)["method"] == "curvature_torsion"
    # a raised head reaching out over the open side of the base: the CoM leaves the polygon
    res = snake_head("plan", "--position", "-0.6", "-0.4", "0.2", "--tangent", "0", "-1", "0", "--json")
    out = json.loads(res.stdout)
    assert res.returncode != 0 and out["status"] == "error" and out["reason_code"] == "unstable"
    assert out["joint_positions"] is not None and out["stability_margin"] < 0
    assert "outside the support polygon" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    bad = snake_head("plan", "--position", "-0.2", "0.05", "0.4", "--tangent", "1", "0", "0",
                     "--energy-threshold", "-2")
    assert bad.returncode != 0 and "energy threshold" in bad.stderr


def test_plan_human_output():
    res = snake_head("plan", "--position", "-0.2", "0.05", "0.4", "--tangent", "1", "0", "0")
    assert res.returncode == 0
    assert "E_nm" in res.stdout and "joint_16=" in res.stdout


@pytest.mark.parametrize(
    "position, tangent, needle",
    [
        (["nan", "0", "0.2"], ["1", "0", "0"], "finite"),
        (["-0.3", "inf", "0.2"], ["1", "0", "0"], "finite"),
        (["-0.3", "-0.2", "0.3"], ["0", "0", "0"], "zero length"),
        (["-0.3", "-0.2", "0.3"], ["nan", "0", "1"], "finite"),
        (["1.5", "0", "0.3"], ["1", "0", "0"], "farther"),
        (["-0.3", "-0.2", "-0.1"], ["1", "0", "0"], "below the ground"),
    ],
)
def test_bad_goals_fail_with_one_line(position, tangent, needle):
    res = snake_head("plan", "--position", *position, "--tangent", *tangent, "--json")
    assert res.returncode != 0
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]
    out = json.loads(res.stdout)
    assert out["status"] == "error" and needle in out["reason"]
    assert out["joint_positions"] is None


def test_missing_arguments_are_one_line():
    res = snake_head("plan", "--position", "0", "0", "0.3")
    assert res.returncode != 0 and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_batch_one_object_per_line_and_bad_lines_do_not_abort(tmp_path):
    lines = [
        '{"position": [-0.2, 0.05, 0.4], "tangent": [1, 0, 0]}',
        "not json",
        '{"position": [0, 0, -1], "tangent": [1, 0, 0]}',
        '{"tangent": [1, 0, 0]}',
        '{"position": [-0.3, 0.05, 0.45], "tangent": [1, 0, 0]}',
    ]
    batch = tmp_path / "goals.jsonl"
    batch.write_text("\n".join(lines) + "\n")
    res = snake_head("plan", "--batch", str(batch))
    out = [json.loads(line) for line in res.stdout.splitlines()]
    assert [o["status"] for o in out] == ["ok", "error", "error", "error", "ok"]
    assert [o["line"] for o in out] == [1, 2, 3, 4, 5]
    assert "below" in out[2]["reason"]
    assert res.returncode != 0 and len(res.stderr.strip().splitlines()) == 1
    assert "Traceback" not in res.stderr


def test_batch_of_good_goals_exits_zero(tmp_path):
    batch = tmp_path / "goals.jsonl"
    batch.write_text('{"position": [-0.2, 0.05, 0.4], "tangent": [1, 0, 0]}\n')
    res = snake_head("plan", "--batch", str(batch))
    assert res.returncode == 0, res.stderr
    assert math.isfinite(json.loads(res.stdout)["discretization_error"])


def test_missing_batch_file():
    res = snake_head("plan", "--batch", "/nonexistent/goals.jsonl")
    assert res.returncode != 0 and "cannot read" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("flag", ["--obstacles", "--robot", "--batch"])
def test_a_binary_file_is_named_in_one_line(tmp_path, flag):
    junk = tmp_path / "junk.yaml"
    junk.write_bytes(b"\x00\xff\xfe")
    goal = [] if flag == "--batch" else ["--position", "-0.1", "0.1", "0.45", "--tangent", "0", "1", "1"]
    res = snake_head("plan", *goal, flag, str(junk))
    assert res.returncode != 0 and "Traceback" not in res.stderr
    assert res.stderr.strip().count("\n") == 0 and "junk.yaml: not UTF-8 text (byte 0xff" in res.stderr


def test_a_closed_pipe_is_not_a_traceback():
    """`snake-head plan ... | head -1`: the reader leaves early; the command exits quietly."""
    proc = subprocess.Popen([sys.executable, "-m", "snake_head_sim.cli.main", "plan", "--position", "-0.2", "0.05", "0.4",
                             "--tangent", "1", "0", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # nobody reads: the first print hits a closed pipe
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert "Traceback" not in err and proc.returncode == 0
