"""config/robot.yaml (Table I) and forward kinematics against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from paper import REFERENCE  # noqa: E402 - test/data/paper_reference.yaml
from snake_head_planner.model.config import default_robot_file
from snake_head_planner.model.kinematics import chain_points, chain_points_from_frames, link_frames
from snake_head_planner.model.robot import load_robot, robot_from_dict


def test_table_one(robot):
    assert robot.n_links == 17 and robot.n_joints == 16
    assert robot.link_lengths[0] == pytest.approx(0.0405)
    assert robot.link_lengths[-1] == pytest.approx(0.046)
    np.testing.assert_allclose(robot.link_lengths[1:-1], 0.0865)
    assert robot.total_length == pytest.approx(1.384)
    assert robot.base_length == pytest.approx(0.646)
    assert robot.upper_length == pytest.approx(0.738)
    assert robot.total_mass == pytest.approx(3.2)
    np.testing.assert_allclose(robot.link_masses[1:-1], 0.2)
    assert robot.joint_types[0] == "pitch" and robot.joint_types[1] == "yaw"
    assert all(t == ("pitch" if i % 2 == 0 else "yaw") for i, t in enumerate(robot.joint_types))
    np.testing.assert_allclose(robot.upper_limits, math.radians(99))
    np.testing.assert_allclose(robot.lower_limits, -math.radians(99))
    assert robot.joint_names == tuple(f"joint_{i}" for i in range(1, 17))


def test_straight_chain_is_along_tail_heading(robot):
    points = chain_points(robot, np.zeros(16))
    heading = np.array([math.cos(robot.tail_heading), math.sin(robot.tail_heading), 0.0])
    expected = robot.tail_position + np.outer(np.concatenate(([0.0], np.cumsum(robot.link_lengths))), heading)
    np.testing.assert_allclose(points, expected, atol=1e-12)


def test_joint_signs(robot):
    """Positive pitch raises the child (nose up); positive yaw turns it left."""
    q = np.zeros(16)
    q[8] = 0.3  # joint_9, pitch
    pts = chain_points(robot, q)
    assert pts[-1, 2] > 0.1
    q = np.zeros(16)
    q[9] = 0.3  # joint_10, yaw
    pts = chain_points(robot, q)
    heading = np.array([math.cos(robot.tail_heading), math.sin(robot.tail_heading), 0.0])
    left = np.cross([0.0, 0.0, 1.0], heading)
    assert (pts[-1] - pts[10]) @ left > 0.05
    np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, 16, elements=st.floats(-1.7, 1.7)))
def test_consecutive_points_are_link_lengths_apart(q):
    robot = load_robot()
    pts = chain_points(robot, q)
    np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), robot.link_lengths, atol=1e-12)
    frames = link_frames(robot, q)
    rot = frames[:, :3, :3]
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12)


@pytest.mark.parametrize("compiled", [True, False])
def test_fk_matches_hand_rotation_chain(robot, compiled):
    """FK (the kernel and its numpy twin) against an independent product of elementary
    rotations built in the test."""
    rng = np.random.default_rng(7)
    q = rng.uniform(-1.5, 1.5, 16)

    def rot_y(a):  # about -y for pitch (config: axis [0, -1, 0])
        c, s = math.cos(-a), math.sin(-a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rot_z(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    r = robot.tail_rotation.copy()
    p = robot.tail_position.copy()
    pts = [p.copy()]
    for i in range(16):
        p = p + r[:, 0] * robot.link_lengths[i]
        pts.append(p.copy())
        r = r @ (rot_y(q[i]) if i % 2 == 0 else rot_z(q[i]))
    pts.append(p + r[:, 0] * robot.link_lengths[-1])
    np.testing.assert_allclose(chain_points_from_frames(robot, link_frames(robot, q, compiled=compiled)), np.array(pts),
                               atol=1e-12)


def test_batched_fk_equals_single(robot):
    q = np.random.default_rng(3).uniform(-1, 1, (5, 16))
    batched = chain_points(robot, q)
    for i in range(5):
        np.testing.assert_allclose(batched[i], chain_points(robot, q[i]), atol=1e-14)


def test_the_compiled_frames_match_the_numpy_twin(robot):
    """model/kinematics_kernel.py against link_frames' numpy steps: 1,200 seeded states (limits
    and beyond), as one batch, as a (3, 400) batch and one by one, with the tail frame, one
    moved base and a base per state; frames orthonormal and agreeing to rounding."""
    rng = np.random.default_rng(31)
    q = rng.uniform(-3.5, 3.5, (1200, 16))
    moved = np.eye(4)
    moved[:3, :3] = Rotation.from_rotvec([0.3, -0.2, 1.1]).as_matrix()
    moved[:3, 3] = [0.4, -0.7, 0.05]
    per_state = np.tile(np.eye(4), (1200, 1, 1))
    per_state[:, :3, :3] = Rotation.from_rotvec(rng.normal(size=(1200, 3))).as_matrix()
    per_state[:, :3, 3] = rng.normal(size=(1200, 3))
    for base in (None, moved, per_state):
        got, want = link_frames(robot, q, base), link_frames(robot, q, base, compiled=False)
        np.testing.assert_allclose(got, want, rtol=0, atol=2e-15)
        np.testing.assert_array_equal(got[:, :, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], got[:, :, 3].shape))
    shaped = link_frames(robot, q.reshape(3, 400, 16))
    np.testing.assert_array_equal(shaped.reshape(1200, 17, 4, 4), link_frames(robot, q))
    for i in range(0, 1200, 97):  # one state a call: the same kernel, the same numbers
        np.testing.assert_array_equal(link_frames(robot, q[i]), link_frames(robot, q[i : i + 1])[0])
        np.testing.assert_array_equal(link_frames(robot, q[i], per_state[i]), link_frames(robot, q, per_state)[i])


def test_reference_table_matches_config(robot):
    ref = REFERENCE["robot"]
    assert robot.total_length == pytest.approx(ref["total_length"])
    assert robot.total_mass == pytest.approx(ref["total_mass"])
    assert robot.envelope_radius == pytest.approx(ref["link_envelope_radius"])


@pytest.mark.parametrize(
    "mutate, needle",
    [
        (lambda d: d["robot"].pop("link_lengths"), "link_lengths"),
        (lambda d: d["robot"].__setitem__("link_lengths", [0.1, -0.2, 0.3]), "link_lengths"),
        (lambda d: d["base"].__setitem__("turn", "up"), "turn"),
        (lambda d: d["base"].__setitem__("tail_position", [0, "x", 0]), "tail_position"),
        (lambda d: d["robot"].__setitem__("joint_types", ["roll"]), "joint_types"),
    ],
)
def test_malformed_robot_file_names_the_key(mutate, needle):
    doc = yaml.safe_load(open(default_robot_file()))
    mutate(doc)
    with pytest.raises(ValueError, match=needle):
        robot_from_dict(doc)


def test_robot_file_not_yaml(tmp_path):
    bad = tmp_path / "robot.yaml"
    bad.write_text("robot: [unclosed")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_robot(bad)


def test_axis_rotations_are_the_rotations_about_their_axes():
    # kinematics.axis_rotations (the cached-matrix Rodrigues form) against scipy's rotation
    # vectors, for arbitrary axes, angles and batch shapes
    from scipy.spatial.transform import Rotation

    from snake_head_planner.model.kinematics import axis_rotations

    rng = np.random.default_rng(3)
    axes = rng.normal(size=(40, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = rng.uniform(-4.0, 4.0, (7, 40))
    got = axis_rotations(axes, angles)
    assert got.shape == (7, 40, 3, 3)
    want = Rotation.from_rotvec((angles[..., None] * axes).reshape(-1, 3)).as_matrix().reshape(7, 40, 3, 3)
    np.testing.assert_allclose(got, want, atol=1e-14)
    np.testing.assert_allclose(got @ np.swapaxes(got, -1, -2), np.broadcast_to(np.eye(3), got.shape), atol=1e-14)
    np.testing.assert_allclose(got @ axes[:, :, None], np.broadcast_to(axes[:, :, None], (7, 40, 3, 1)), atol=1e-15)


def test_frames_recomputed_after_a_joint_equal_the_whole_chain_bit_for_bit(robot):
    # kinematics.link_frames_after (the modified fit's FK): joints before `first` as in `fixed`
    from snake_head_planner.model.kinematics import link_frames_after

    rng = np.random.default_rng(8)
    for first in (0, 7, 8, 15):
        q0 = rng.uniform(robot.lower_limits, robot.upper_limits)
        q = q0.copy()
        q[first:] = rng.uniform(robot.lower_limits[first:], robot.upper_limits[first:])
        got = link_frames_after(robot, q, link_frames(robot, q0, compiled=False), first)
        np.testing.assert_array_equal(got, link_frames(robot, q, compiled=False))
