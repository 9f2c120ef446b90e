"""The generated URDF: everything from robot.yaml, and pybullet's kinematics equal the core's FK."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pybullet
import pytest

from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.model.robot import load_robot
from snake_head_sim.core.physics import quat_from_matrix
from snake_head_sim.core.urdf import robot_urdf, urdf_file

FK_TOL = 1e-6  # m and (rotation-matrix entries) 1, the bound; pybullet stores float32-ish poses


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def fixed_chain(robot):
    """pybullet DIRECT client with the URDF welded at the core's tail frame."""
    client = pybullet.connect(pybullet.DIRECT)
    try:
        with urdf_file(robot) as path:
            body = pybullet.loadURDF(
                str(path),
                basePosition=tuple(robot.tail_frame[:3, 3]),
                baseOrientation=quat_from_matrix(robot.tail_frame[:3, :3]),
                useFixedBase=True,
                flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=client,
            )
        yield client, body
    finally:
        pybullet.disconnect(physicsClientId=client)


def test_urdf_restates_nothing(robot):
    root = ET.fromstring(robot_urdf(robot))
    links = root.findall("link")
    joints = root.findall("joint")
    assert [link.get("name") for link in links] == list(robot.link_names)
    assert [j.get("name") for j in joints] == list(robot.joint_names)
    for i, link in enumerate(links):
        length = robot.link_lengths[i]
        assert float(link.find("inertial/mass").get("value")) == robot.link_masses[i]
        inertia = link.find("inertial/inertia")
        for key, (a, b) in {"ixx": (0, 0), "iyy": (1, 1), "izz": (2, 2)}.items():
            assert float(inertia.get(key)) == robot.link_inertias[i, a, b]
        for tag in ("inertial", "visual", "collision"):
            origin = [float(v) for v in link.find(f"{tag}/origin").get("xyz").split()]
            assert origin == [0.5 * length, 0.0, 0.0]
        for tag in ("visual", "collision"):
            size = [float(v) for v in link.find(f"{tag}/geometry/box").get("size").split()]
            assert size == [length, *robot.section]
    for i, joint in enumerate(joints):
        assert joint.get("type") == "revolute"
        assert joint.find("parent").get("link") == robot.link_names[i]
        assert joint.find("child").get("link") == robot.link_names[i + 1]
        assert [float(v) for v in joint.find("origin").get("xyz").split()] == [robot.link_lengths[i], 0.0, 0.0]
        assert [float(v) for v in joint.find("axis").get("xyz").split()] == list(robot.joint_axes[i])
        limit = joint.find("limit")
        assert float(limit.get("lower")) == robot.lower_limits[i]
        assert float(limit.get("upper")) == robot.upper_limits[i]
        assert float(limit.get("effort")) == robot.effort_limit
        assert float(limit.get("velocity")) == robot.velocity_limit


def test_temporary_file_is_removed(robot, tmp_path):
    with urdf_file(robot, tmp_path) as path:
        assert path.read_text() == robot_urdf(robot)
    assert not path.exists()


def test_pybullet_model_matches_yaml(robot, fixed_chain):
    client, body = fixed_chain
    assert pybullet.getNumJoints(body, physicsClientId=client) == robot.n_joints
    for j in range(robot.n_joints):
        info = pybullet.getJointInfo(body, j, physicsClientId=client)
        assert info[1].decode() == robot.joint_names[j]
        assert info[12].decode() == robot.link_names[j + 1]
        assert info[8:12] == pytest.approx(
            (robot.lower_limits[j], robot.upper_limits[j], robot.effort_limit, robot.velocity_limit)
        )
        assert info[13] == pytest.approx(tuple(robot.joint_axes[j]))
        dyn = pybullet.getDynamicsInfo(body, j, physicsClientId=client)
        assert dyn[0] == pytest.approx(robot.link_masses[j + 1])
        assert dyn[2] == pytest.approx(np.diag(robot.link_inertias[j + 1]))


def test_pybullet_fk_equals_core_fk(robot, fixed_chain):
    client, body = fixed_chain
    rng = np.random.default_rng(20240601)
    for q in rng.uniform(robot.lower_limits, robot.upper_limits, size=(25, robot.n_joints)):
        for j in range(robot.n_joints):
            pybullet.resetJointState(body, j, float(q[j]), physicsClientId=client)
        links = list(range(robot.n_joints))
        states = pybullet.getLinkStates(body, links, computeForwardKinematics=1, physicsClientId=client)
        expected = link_frames(robot, q)
        positions = np.array([s[4] for s in states])
        rotations = np.array([pybullet.getMatrixFromQuaternion(s[5]) for s in states]).reshape(-1, 3, 3)
        np.testing.assert_allclose(positions, expected[1:, :3, 3], rtol=0.0, atol=FK_TOL)
        np.testing.assert_allclose(rotations, expected[1:, :3, :3], rtol=0.0, atol=FK_TOL)
        # Centres of mass sit at x = l/2 of each link frame.
        coms = np.array([s[0] for s in states])
        mid = expected[1:, :3, 3] + expected[1:, :3, 0] * (0.5 * robot.link_lengths[1:, None])
        np.testing.assert_allclose(coms, mid, rtol=0.0, atol=FK_TOL)


def test_quaternion_round_trip():
    rng = np.random.default_rng(7)
    for _ in range(50):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(-math.pi, math.pi)
        rot = np.array(pybullet.getMatrixFromQuaternion(pybullet.getQuaternionFromAxisAngle(axis, angle))).reshape(3, 3)
        quat = quat_from_matrix(rot)
        back = np.reshape(pybullet.getMatrixFromQuaternion(quat), (3, 3))
        np.testing.assert_allclose(back, rot, atol=1e-12)
