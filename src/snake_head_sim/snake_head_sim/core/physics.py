"""The pybullet world: the snake on a ground plane, torque-controlled, plus sphere obstacles.

A thin, explicit wrapper over one pybullet client (every call passes ``physicsClientId``): it
loads the URDF generated from robot.yaml with a floating base, puts the ground surface at
``robot.ground_z``, steps with a fixed time step and reads back joint, link and contact
states as numpy arrays. No ROS, no control law (see :mod:`~snake_head_sim.core.control`), no wall-clock pacing.

Index conventions: pybullet link index j (0..15) is the child link of joint j, i.e. our
``link_{j+2}``; the base (index -1) is ``link_1``. Positions in metres, world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet

from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray
from snake_head_sim.core.control import LinkState
from snake_head_sim.core.urdf import urdf_file

_GROUND_FRICTION = 1.0  # 1, the plane's own coefficient (see SnakeWorld: the links carry robot.yaml's)
_PLANE_HALF_EXTENT = 50.0  # m, visual size of the ground in the GUI (the collision plane is infinite)


@dataclass(frozen=True)
class WorldParams:
    """Physics settings (defaults in config/sim.yaml, see :mod:`~snake_head_sim.node.sim_params`).

    Attributes:
        time_step: s, fixed physics step.
        gravity: m/s^2, along -z.
        solver_iterations: pybullet's constraint solver iterations per step.
        gui: open pybullet's GUI instead of DIRECT.
    """

    time_step: float
    gravity: float
    solver_iterations: int
    gui: bool = False


@dataclass(frozen=True)
class JointStates:
    """(16,) positions rad, velocities rad/s, and last applied torques N m."""

    positions: FloatArray
    velocities: FloatArray
    efforts: FloatArray


@dataclass(frozen=True)
class LinkMotion:
    """All links' poses and velocities (world frame).

    Attributes:
        state: :class:`~snake_head_sim.core.control.LinkState` (centres of mass (17, 3) m, rotations (17, 3, 3)).
        frames: (17, 4, 4) URDF link frames (= the core's link frames), or (0, 4, 4) when not
            asked for.
        velocity: (17, 3) centre-of-mass velocities, m/s.
        omega: (17, 3) angular velocities, rad/s.
    """

    state: LinkState
    frames: FloatArray
    velocity: FloatArray
    omega: FloatArray


@dataclass(frozen=True)
class Contacts:
    """Ground contacts of the robot at one step: points (M, 3) m and normal forces (M,) N."""

    points: FloatArray
    forces: FloatArray


def quat_from_matrix(rot: FloatArray) -> tuple[float, float, float, float]:
    """pybullet quaternion (x, y, z, w) of a 3x3 rotation (Shepperd's method)."""
    m = np.asarray(rot, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s)
    return tuple(float(v) for v in q)  # type: ignore[return-value]


def contacts_from(raw: tuple) -> Contacts:
    """Decode ``getContactPoints`` output: field 6 is the position on the ground, 9 the normal force."""
    if not raw:
        return Contacts(np.zeros((0, 3)), np.zeros(0))
    return Contacts(np.array([c[6] for c in raw], dtype=float), np.array([c[9] for c in raw], dtype=float))


class SnakeWorld:
    """One pybullet client holding the ground, the snake and the obstacle spheres.

    Args:
        robot: the model (robot.yaml).
        params: :class:`WorldParams`.
        q0: (16,) initial joint angles, rad.
        base_frame: (4, 4) initial world pose of link_1's frame (robot.tail_frame for the rest
            placement).
        fixed_base: weld link_1 to the world (for kinematic checks), otherwise floating.

    Use as a context manager or call :meth:`close` (idempotent).
    """

    def __init__(
        self,
        robot: Robot,
        params: WorldParams,
        q0: FloatArray,
        base_frame: FloatArray,
        fixed_base: bool = False,
    ) -> None:
        self.robot = robot
        self.params = params
        self._half_lengths = 0.5 * robot.link_lengths[:, None]
        self._client = pybullet.connect(pybullet.GUI if params.gui else pybullet.DIRECT)
        if self._client < 0:
            raise RuntimeError("pybullet could not connect a physics client")
        cid = self._client
        try:
            pybullet.setGravity(0.0, 0.0, -params.gravity, physicsClientId=cid)
            pybullet.setPhysicsEngineParameter(
                fixedTimeStep=params.time_step,
                numSolverIterations=params.solver_iterations,
                deterministicOverlappingPairs=1,
                physicsClientId=cid,
            )
            plane = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=cid)
            plane_visual = pybullet.createVisualShape(
                pybullet.GEOM_BOX,
                halfExtents=(_PLANE_HALF_EXTENT, _PLANE_HALF_EXTENT, 1e-3),
                rgbaColor=(0.85, 0.85, 0.8, 1.0),
                visualFramePosition=(0.0, 0.0, -1e-3),
                physicsClientId=cid,
            )
            self.ground = pybullet.createMultiBody(
                baseMass=0.0,
                baseCollisionShapeIndex=plane,
                baseVisualShapeIndex=plane_visual,
                basePosition=(0.0, 0.0, robot.ground_z),
                physicsClientId=cid,
            )
            with urdf_file(robot) as path:
                self.body = pybullet.loadURDF(
                    str(path),
                    basePosition=tuple(float(v) for v in base_frame[:3, 3]),
                    baseOrientation=quat_from_matrix(base_frame[:3, :3]),
                    useFixedBase=fixed_base,
                    flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                    physicsClientId=cid,
                )
            self._joints = list(range(robot.n_joints))
            self._links = list(range(robot.n_joints))
            for link in [-1, *self._links]:
                pybullet.changeDynamics(self.body, link, lateralFriction=robot.friction, physicsClientId=cid)
            # the damping apart: pybullet keeps it for the whole body on the base, and drops the
            # whole call for a link (index >= 0) that sets it (the links then kept friction 0.5)
            pybullet.changeDynamics(self.body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
            # pybullet's contact friction is the product of the two bodies' coefficients: the
            # ground's 1 leaves robot.yaml's link-ground coefficient, the planner's value
            pybullet.changeDynamics(self.ground, -1, lateralFriction=_GROUND_FRICTION, physicsClientId=cid)
            self.reset(q0, base_frame)
            # Torque control: the URDF loader's default velocity motors would fight the torques.
            pybullet.setJointMotorControlArray(
                self.body, self._joints, pybullet.VELOCITY_CONTROL,
                forces=[0.0] * robot.n_joints, physicsClientId=cid,
            )
        except Exception:
            pybullet.disconnect(physicsClientId=cid)
            raise
        self._efforts = np.zeros(robot.n_joints)
        self._spheres: dict[int, tuple[int, float]] = {}  # id -> (pybullet body, radius)
        self._closed = False

    # ---- lifecycle ----------------------------------------------------------------------
    def __enter__(self) -> SnakeWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect the pybullet client (safe to call twice)."""
        if not getattr(self, "_closed", True):
            self._closed = True
            pybullet.disconnect(physicsClientId=self._client)

    @property
    def client(self) -> int:
        return self._client

    # ---- state --------------------------------------------------------------------------
    def reset(self, q: FloatArray, base_frame: FloatArray) -> None:
        """Put the robot at rest in joint angles ``q`` (16,) rad with link_1 at ``base_frame``."""
        cid = self._client
        # pybullet places the base by its inertial frame: the centre of link_1, l_1 / 2 along x.
        com = base_frame[:3, 3] + base_frame[:3, 0] * (0.5 * self.robot.link_lengths[0])
        pybullet.resetBasePositionAndOrientation(
            self.body, tuple(float(v) for v in com), quat_from_matrix(base_frame[:3, :3]), physicsClientId=cid
        )
        pybullet.resetBaseVelocity(self.body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=cid)
        for j in self._joints:
            pybullet.resetJointState(self.body, j, float(q[j]), 0.0, physicsClientId=cid)

    def step(self, torques: FloatArray) -> None:
        """Apply joint ``torques`` (16,) N m for one fixed step and advance the simulation."""
        self._efforts = np.asarray(torques, dtype=float).copy()
        pybullet.setJointMotorControlArray(
            self.body, self._joints, pybullet.TORQUE_CONTROL, forces=self._efforts.tolist(),
            physicsClientId=self._client,
        )
        pybullet.stepSimulation(physicsClientId=self._client)

    def joint_states(self) -> JointStates:
        """Joint positions, velocities and the torques applied in the last step."""
        states = pybullet.getJointStates(self.body, self._joints, physicsClientId=self._client)
        pos = np.fromiter((s[0] for s in states), float, len(states))
        vel = np.fromiter((s[1] for s in states), float, len(states))
        return JointStates(pos, vel, self._efforts.copy())

    def link_state(self) -> LinkState:
        """Centres of mass and rotations of all 17 links."""
        return self.link_motion(velocities=False, frames=False).state

    def read_links(self, velocities: bool = True) -> tuple:
        """pybullet's raw link states now (cheap; decode later with :meth:`link_motion_from`)."""
        cid = self._client
        base = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=cid)
        links = pybullet.getLinkStates(self.body, self._links, computeLinkVelocity=int(velocities), physicsClientId=cid)
        twist = pybullet.getBaseVelocity(self.body, physicsClientId=cid) if velocities else None
        return base, links, twist

    def link_motion_from(self, raw: tuple, frames: bool = True) -> LinkMotion:
        """Decode :meth:`read_links` output.

        Args:
            raw: from :meth:`read_links`; without velocities they come out as zeros.
            frames: build the (17, 4, 4) link frames (an empty array otherwise).
        """
        (base_pos, base_quat), links, base_twist = raw
        # Fields 0, 1: centre of mass position and orientation (x, y, z, w); 6, 7: velocities.
        com = np.array([base_pos] + [s[0] for s in links])
        to_matrix = pybullet.getMatrixFromQuaternion
        rot = np.array([to_matrix(base_quat)] + [to_matrix(s[1]) for s in links]).reshape(-1, 3, 3)
        if frames:
            # The URDF puts each inertial frame at x = l/2 of its link frame, unrotated: the
            # link frame is the centre-of-mass frame moved back by l/2 along its x axis.
            link_frames = np.zeros((self.robot.n_links, 4, 4))
            link_frames[:, :3, :3] = rot
            link_frames[:, :3, 3] = com - rot[:, :, 0] * self._half_lengths
            link_frames[:, 3, 3] = 1.0
        else:
            link_frames = np.zeros((0, 4, 4))
        if base_twist is not None:
            twist = np.array([base_twist[0] + base_twist[1]] + [s[6] + s[7] for s in links])
        else:
            twist = np.zeros((self.robot.n_links, 6))
        return LinkMotion(LinkState(com, rot), link_frames, twist[:, :3], twist[:, 3:])

    def link_motion(self, velocities: bool = True, frames: bool = True) -> LinkMotion:
        """Poses, URDF frames and (with ``velocities``) velocities of all 17 links now."""
        return self.link_motion_from(self.read_links(velocities), frames)

    def base_frame(self) -> FloatArray:
        """(4, 4) world pose of link_1's frame."""
        pos, quat = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=self._client)
        frame = np.eye(4)
        frame[:3, :3] = np.reshape(pybullet.getMatrixFromQuaternion(quat), (3, 3))
        frame[:3, 3] = np.asarray(pos) - frame[:3, 0] * self._half_lengths[0, 0]
        return frame

    def base_velocity(self) -> tuple[FloatArray, FloatArray]:
        """Linear (3,) m/s and angular (3,) rad/s velocity of link_1's centre of mass."""
        lin, ang = pybullet.getBaseVelocity(self.body, physicsClientId=self._client)
        return np.asarray(lin, dtype=float), np.asarray(ang, dtype=float)

    def mass_matrix(self, q: FloatArray) -> FloatArray:
        """(6 + 16, 6 + 16) floating-base mass matrix at joint angles ``q``, kg and kg m^2.

        pybullet orders the base coordinates first (in the base frame); the joint block is
        the last 16 rows and columns.
        """
        m = pybullet.calculateMassMatrix(self.body, [float(v) for v in q], physicsClientId=self._client)
        return np.asarray(m, dtype=float)

    def read_contacts(self) -> tuple:
        """pybullet's raw robot-ground contact points now (decode with :func:`contacts_from`)."""
        return pybullet.getContactPoints(self.body, self.ground, physicsClientId=self._client)

    def ground_contacts(self) -> Contacts:
        """Contact points of the robot on the ground plane and their normal forces, now."""
        return contacts_from(self.read_contacts())

    # ---- obstacles ----------------------------------------------------------------------
    def set_spheres(self, spheres: dict[int, tuple[FloatArray, float]]) -> None:
        """Make the static sphere bodies match ``spheres``: id -> (centre (3,) m, radius m).

        New ids are added, moved ones teleported, a changed radius rebuilds the body, missing
        ids are removed. Only the spheres the robot could touch should be passed (the
        caller culls far ones: every body costs the broadphase, 10,000 of them slowed the
        sim to 0.07x real time).
        """
        cid = self._client
        for sid in [s for s in self._spheres if s not in spheres]:
            pybullet.removeBody(self._spheres.pop(sid)[0], physicsClientId=cid)
        for sid, (centre, radius) in spheres.items():
            position = tuple(float(v) for v in centre)
            body = self._spheres.get(sid)
            if body is not None and body[1] != radius:
                pybullet.removeBody(body[0], physicsClientId=cid)
                body = None
            if body is None:
                shape = pybullet.createCollisionShape(pybullet.GEOM_SPHERE, radius=float(radius), physicsClientId=cid)
                visual = pybullet.createVisualShape(
                    pybullet.GEOM_SPHERE, radius=float(radius), rgbaColor=(0.85, 0.2, 0.15, 0.6), physicsClientId=cid
                )
                uid = pybullet.createMultiBody(
                    baseMass=0.0, baseCollisionShapeIndex=shape, baseVisualShapeIndex=visual,
                    basePosition=position, physicsClientId=cid,
                )
                self._spheres[sid] = (uid, float(radius))
            else:
                pybullet.resetBasePositionAndOrientation(body[0], position, (0.0, 0.0, 0.0, 1.0), physicsClientId=cid)

    @property
    def sphere_ids(self) -> tuple[int, ...]:
        return tuple(sorted(self._spheres))
