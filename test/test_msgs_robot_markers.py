"""Robot markers codec: link boxes where FK puts them, quaternions equal to the frames' rotations."""

from __future__ import annotations

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from snake_head_msgs_py import robot_markers_from_msg, robot_markers_to_msg
from snake_head_msgs_py.robot_markers import _quaternions_batched, quaternion_from_matrix, quaternions_from_matrices
from snake_head_planner.model.kinematics import axis_rotations, link_centres, link_frames
from snake_head_planner.model.robot import load_robot


def _matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of (x, y, z, w), the textbook formula (independent of the encoder)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_quaternions_round_trip_random_rotations_including_half_turns():
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(500, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = rng.uniform(-np.pi, np.pi, 500)
    angles[:50] = np.pi  # trace = -1: the w candidate vanishes
    rot = axis_rotations(axes, angles)
    q = quaternions_from_matrices(rot)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    for r, qi in zip(rot, q):
        np.testing.assert_allclose(_matrix(qi), r, atol=1e-12)


def test_one_matrix_takes_the_scalar_path_with_the_batched_answer():
    """quaternion_from_matrix (one matrix, the sim's base pose and TF root) equals the batched
    path to rounding on 2,000 seeded rotations, half turns about every axis included (each of the
    four candidates of Shepperd's method chosen)."""
    rng = np.random.default_rng(11)
    axes = rng.normal(size=(2000, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = rng.uniform(-np.pi, np.pi, 2000)
    angles[:200] = np.pi
    axes[:30] = np.eye(3)[np.arange(30) % 3]
    rot = axis_rotations(axes, angles)
    batched = _quaternions_batched(rot)
    scalar = np.array([quaternion_from_matrix(r) for r in rot])
    np.testing.assert_allclose(scalar, batched, rtol=0.0, atol=1e-15)
    np.testing.assert_array_equal(quaternions_from_matrices(rot[5]), quaternion_from_matrix(rot[5]))
    picked = {int(np.argmax(np.abs(q))) for q in batched[:30]}
    assert picked == {0, 1, 2}  # the x, y and z candidates of the half turns, w by the others


def test_link_boxes_sit_on_the_fk_link_centres():
    robot = load_robot()
    q = np.random.default_rng(3).uniform(-1.0, 1.0, robot.n_joints)
    frames = link_frames(robot, q)
    msg = robot_markers_to_msg(frames, robot.link_lengths, robot.section, 123, n_base_links=robot.n_base_links,
                               zmp=[0.1, -0.2], support_polygon=[[0, 0], [1, 0], [0, 1]], ground_z=robot.ground_z)
    assert msg.markers[0].action == Marker.DELETEALL
    decoded = robot_markers_from_msg(msg)
    np.testing.assert_allclose(decoded.centres, link_centres(robot, frames), atol=1e-12)
    for qi, f in zip(decoded.quaternions, frames):
        np.testing.assert_allclose(_matrix(qi), f[:3, :3], atol=1e-12)
    np.testing.assert_allclose(decoded.sizes[:, 0], robot.link_lengths)
    assert decoded.zmp.tolist() == [0.1, -0.2, robot.ground_z]
    assert decoded.support_polygon.shape == (4, 3) and decoded.support_polygon[-1].tolist()[:2] == [0, 0]
    assert all(m.header.stamp.nanosec == 123 for m in msg.markers)


def test_zmp_and_polygon_are_optional_and_bad_input_is_refused():
    robot = load_robot()
    frames = link_frames(robot, np.zeros(robot.n_joints))
    decoded = robot_markers_from_msg(robot_markers_to_msg(frames, robot.link_lengths, robot.section))
    assert decoded.zmp is None and decoded.support_polygon is None
    with pytest.raises(ValueError, match="link lengths"):
        robot_markers_to_msg(frames, robot.link_lengths[:-1], robot.section)
    with pytest.raises(ValueError):
        robot_markers_to_msg(np.full_like(frames, np.nan), robot.link_lengths, robot.section)
    msg = robot_markers_to_msg(frames, robot.link_lengths, robot.section)
    msg.markers[3].type = Marker.SPHERE
    with pytest.raises(ValueError, match="CUBE"):
        robot_markers_from_msg(msg)
    msg = robot_markers_to_msg(frames, robot.link_lengths, robot.section, frame_id="map")
    with pytest.raises(ValueError):
        robot_markers_from_msg(msg)
