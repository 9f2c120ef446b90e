"""Links resting on the ground may rise or stay put, never be dragged along it.

A link of the upper part that rests on the ground carries part of the robot's weight; moving
it sideways drags it with Coulomb friction, and the friction force pushes the base. Measured in
the sim (bench/reach.py, part track): a joint-space motion that swung the flat upper part over
the base with the yaw joints slid the base 280-440 mm (p50 337 mm) and left the head 66-294 mm
from its goal; with frictionless upper links the same motions slid it 0.6 mm. So a motion is
refused where a resting link slides, and the joint-space planner lifts such links first, moves
in the air and sets them down last (:mod:`~snake_head_planner.motion.joint_space`).

* **Resting:** a chain point (a joint or the head tip, on the links' centre line, z = 0 for a
  link lying flat) within ``CONTACT_HOLD`` (5 mm) of the base plane. The sim's contacts sink
  0.5-0.7 mm under load and its joints sag, so a point planned a few tenths of a millimetre up
  is in contact in the sim (links 10-11 planned 0.05-0.7 mm up carry 24 N of the robot's 31 N
  when a motion drags them).
* **Sliding:** over consecutive samples on which a point rests, its horizontal path adds up to
  more than ``SLIDE_TOL``. A flat link pivoting up about its proximal joint moves that joint
  not at all and its far end by ``l (1 - cos θ)``: 0.14 mm by the time it is 5 mm up, so
  lifting is never sliding.
* **Joint 9 is exempt** (and the base's points, which do not move): link 9 joins the base at
  joint 8, a yaw joint, and always lies on the ground; every head pose turns it about joint 8.
  With everything beyond joint 9 lifted, that pivot slid the base 0.3-1.1 mm in the sim.

No ROS. Lengths in m, world frame (z up).
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model.kinematics import chain_points, chain_points_from_frames, link_frames
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import CONTACT_HOLD, SLIDE_TOL
from snake_head_planner.model.types import FloatArray, JointVector


def first_free_point(robot: Robot) -> int:
    """Index of the first chain point that may be lifted off the ground: joint 10 (chain
    points: tail, joints 1-16, head tip), the far end of the first upper link after joint 9."""
    return robot.n_base_links + 2


def resting_points(robot: Robot, q: JointVector) -> FloatArray:
    """(..., 8) bool: which chain points from joint 10 to the head tip of ``q`` (..., 16) rad
    rest on the ground (within ``CONTACT_HOLD`` of the base plane)."""
    return chain_points(robot, q)[..., first_free_point(robot):, 2] <= CONTACT_HOLD


def any_resting(robot: Robot, q: JointVector) -> bool:
    """Whether a chain point that may be lifted (joint 10 .. head tip) rests on the ground."""
    return bool(resting_points(robot, q).any())


def slides(robot: Robot, q: FloatArray, frames: FloatArray | None = None) -> tuple[int, float, int] | None:
    """The first resting chain point a sampled motion ``q`` (T, 16) rad drags along the ground:
    ``(chain point index, slide m, sample index where the slide passes SLIDE_TOL)``, or None.

    ``frames`` (T, 17, 4, 4): the samples' link frames when the caller has them."""
    q = np.asarray(q, dtype=float)
    if q.shape[0] < 2:
        return None
    frames = link_frames(robot, q) if frames is None else np.asarray(frames, dtype=float)
    first = first_free_point(robot)
    points = chain_points_from_frames(robot, frames)[:, first:]  # (T, P, 3)
    low = points[:, :, 2] <= CONTACT_HOLD
    moved = np.linalg.norm(np.diff(points[:, :, :2], axis=0), axis=-1)  # (T-1, P)
    both = low[:-1] & low[1:]
    worst = None
    for k in np.flatnonzero(both.any(axis=0)):
        # the slide since the point last left the ground: a cumulative sum that restarts
        total = np.cumsum(np.where(both[:, k], moved[:, k], 0.0))
        total -= np.maximum.accumulate(np.where(both[:, k], 0.0, total))
        over = np.flatnonzero(total > SLIDE_TOL)
        if over.size and (worst is None or over[0] < worst[2]):
            worst = (first + int(k), float(total.max()), int(over[0]) + 1)
    return worst


def point_name(robot: Robot, index: int) -> str:
    """"joint_10", ..., "head tip" for a chain point index."""
    return "head tip" if index == robot.n_links else robot.joint_names[index - 1]
