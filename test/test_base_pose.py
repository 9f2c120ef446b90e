"""The measured base pose: goals and spheres aimed from where the base is.

Checked against forward kinematics run from the measured link_1 frame: the offset must take
every world point of a robot whose base slipped onto the point of the modelled robot.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_head_msgs_py import base_pose_from_msg, base_pose_to_msg
from snake_head_planner.judge.clearance import Sphere
from snake_head_planner.model.kinematics import chain_points, link_frames
from snake_head_planner.motion.plan import plan_head_pose
from snake_head_planner.node.base_pose import MAX_TILT, BaseOffset

GOAL = ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])  # the README's goal


def _slipped(robot, yaw: float, shift, pivot=(0.0, 0.0)):
    """link_1's frame after the whole robot turned by ``yaw`` about the vertical through
    ``pivot`` and moved by ``shift`` (x, y), m."""
    c, s = math.cos(yaw), math.sin(yaw)
    turn = np.eye(4)
    turn[:2, :2] = [[c, -s], [s, c]]
    turn[:2, 3] = np.asarray(pivot) - turn[:2, :2] @ pivot + np.asarray(shift)
    return turn @ robot.tail_frame


@pytest.mark.parametrize("yaw, shift, pivot", [(0.02, (0.003, -0.001), (0.0, 0.0)),
                                               (-0.3, (0.1, 0.05), (-0.2, 0.1)),
                                               (math.pi - 0.01, (0.0, 0.0), (1.0, 2.0))])
def test_the_offset_takes_the_slipped_robot_onto_the_modelled_one(robot, yaw, shift, pivot):
    q = np.random.default_rng(3).uniform(robot.lower_limits, robot.upper_limits) * 0.3
    measured = _slipped(robot, yaw, shift, pivot)
    world = chain_points(robot, q, measured)  # where the slipped robot's points are
    offset = BaseOffset.of_robot(robot, measured)
    np.testing.assert_allclose(offset.points(world), chain_points(robot, q), atol=1e-12)
    np.testing.assert_allclose(offset.points_to_world(chain_points(robot, q)), world, atol=1e-12)
    axes_world = link_frames(robot, q, measured)[:, :3, 0]
    np.testing.assert_allclose(offset.vectors(axes_world), link_frames(robot, q)[:, :3, 0], atol=1e-12)
    assert offset.yaw == pytest.approx(-yaw)
    assert offset.shift == pytest.approx(np.linalg.norm(measured[:2, 3] - robot.tail_frame[:2, 3]))


def test_a_goal_through_the_offset_puts_the_slipped_robot_s_head_on_it(robot):
    measured = _slipped(robot, math.radians(3.0), (0.004, -0.002))
    offset = BaseOffset.of_robot(robot, measured)
    plan = plan_head_pose(robot, offset.points(GOAL[0]), offset.vectors(GOAL[1]))
    assert plan.ok, plan.reason
    tip = chain_points(robot, plan.q, measured)[-1]  # the slipped robot, in the world
    assert np.linalg.norm(tip - GOAL[0]) <= 1e-3
    # without it the head misses by the slip: 3 deg about the world origin, 0.14 m from the goal, and 4.5 mm
    unaware = plan_head_pose(robot, *GOAL)
    assert np.linalg.norm(chain_points(robot, unaware.q, measured)[-1] - GOAL[0]) > 5e-3


def test_spheres_keep_radius_and_id_and_move_with_the_frame(robot):
    measured = _slipped(robot, 0.1, (0.02, 0.0))
    offset = BaseOffset.of_robot(robot, measured)
    out = offset.spheres([Sphere((0.1, 0.2, 0.3), 0.05, 7)])
    assert out[0].radius == 0.05 and out[0].id == 7
    np.testing.assert_allclose(out[0].centre, offset.points([0.1, 0.2, 0.3]), atol=0)
    assert out[0].centre[2] == 0.3  # planar: heights do not change


def test_identity_without_a_measured_pose_and_for_the_modelled_one(robot):
    assert BaseOffset.of_robot(robot, None).is_identity
    offset = BaseOffset.of_robot(robot, robot.tail_frame)
    assert offset.is_identity and offset.shift == 0.0
    p = np.array([[0.1, -0.2, 0.3]])
    np.testing.assert_array_equal(offset.points(p), p)


def test_a_tilted_or_broken_base_pose_is_refused_in_one_line(robot):
    tilted = robot.tail_frame.copy()
    a = MAX_TILT + 0.05
    tilted[:3, :3] = tilted[:3, :3] @ np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)],
                                                [0, math.sin(a), math.cos(a)]])
    with pytest.raises(ValueError, match="tilted .* not lying on the ground"):
        BaseOffset.of_robot(robot, tilted)
    broken = robot.tail_frame.copy()
    broken[0, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        BaseOffset.of_robot(robot, broken)


def test_the_base_pose_message_round_trips_and_checks_its_frame(robot):
    measured = _slipped(robot, -0.7, (0.3, -0.2))
    msg = base_pose_to_msg(measured, 1_500_000_000)
    assert msg.header.frame_id == "world" and msg.header.stamp.sec == 1
    np.testing.assert_allclose(base_pose_from_msg(msg), measured, atol=1e-12)
    with pytest.raises(ValueError, match="frame"):
        base_pose_from_msg(base_pose_to_msg(measured, 0, "map"))
    msg.pose.orientation.w = float("nan")
    with pytest.raises(ValueError):
        base_pose_from_msg(msg)
