"""The head path of a motion and its keyframes (steps 1-2 of :func:`~snake_head_planner.motion.trajectory.plan_trajectory`).

From the head pose of the start configuration to the goal the tip moves on a straight line
and the tangent turns by spherical interpolation; a keyframe every ``keyframe_spacing`` m or
``keyframe_angle`` rad, whichever asks for more (the intermediate backbone states of the
paper's Fig. 21). Each keyframe is a planned configuration (:func:`~snake_head_planner.motion.plan.plan_head_pose`,
warm-started from the previous one) judged by the trajectory's
:class:`~snake_head_planner.judge.acceptance.Acceptance`: joint limits, self-collision, ground, the centre of mass
``zmp_margin`` inside the support polygon, obstacle clearance. An intermediate keyframe that
fails is dropped (the spline bridges it and the dense check judges the bridge); the goal
keyframe must pass.

Units: m, rad; world frame (z up, base centre line in z = 0).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from snake_head_planner.judge import ground_contact
from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.model.kinematics import chain_points_from_frames, link_frames
from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray, JointVector, Points, Vec3
from snake_head_planner.motion.plan import Plan, PlanOptions, plan_head_pose

_PARALLEL_TOL = 1e-9  # |sin| of the angle between two tangents below which they are (anti)parallel


def head_pose(robot: Robot, q: JointVector) -> tuple[Vec3, Vec3]:
    """Head tip (3,) m and head link direction (3,) unit of configuration ``q`` (16,) rad."""
    frames = link_frames(robot, q)
    return chain_points_from_frames(robot, frames)[-1], frames[-1, :3, 0].copy()


def slerp(a: Vec3, b: Vec3, u: FloatArray) -> Points:
    """(N, 3) unit vectors from unit ``a`` to unit ``b`` at fractions ``u`` (N,) of the turn.

    For opposite vectors the turn goes through the perpendicular nearest +z (raising the
    head), or +x when ``a`` is vertical.
    """
    u = np.asarray(u, dtype=float)[:, None]
    cos = float(np.clip(a @ b, -1.0, 1.0))
    angle = math.acos(cos)
    if math.sin(angle) < _PARALLEL_TOL:
        if cos > 0.0:
            return np.broadcast_to(a, (u.shape[0], 3)).copy()
        helper = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        perp = helper - (helper @ a) * a
        perp /= np.linalg.norm(perp)
        return np.cos(math.pi * u) * a + np.sin(math.pi * u) * perp
    out = (np.sin((1.0 - u) * angle) * a + np.sin(u * angle) * b) / math.sin(angle)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def head_path(
    start_tip: Vec3, start_tangent: Vec3, goal: Vec3, goal_tangent: Vec3, spacing: float, angle_step: float
) -> tuple[Points, Points]:
    """Keyframe head poses after the start, goal last: ((K, 3) tips m, (K, 3) unit tangents).

    Straight line for the tip, slerp for the tangent, K = max(1, ⌈distance / spacing⌉,
    ⌈angle / angle_step⌉) evenly spaced keyframes.
    """
    start_tangent = start_tangent / np.linalg.norm(start_tangent)
    goal_tangent = goal_tangent / np.linalg.norm(goal_tangent)
    distance = float(np.linalg.norm(goal - start_tip))
    angle = math.acos(float(np.clip(start_tangent @ goal_tangent, -1.0, 1.0)))
    count = max(1, math.ceil(distance / spacing), math.ceil(angle / angle_step))
    u = np.arange(1, count + 1) / count
    tips = start_tip + u[:, None] * (goal - start_tip)
    tips[-1] = goal
    tangents = slerp(start_tangent, goal_tangent, u)
    tangents[-1] = goal_tangent
    return tips, tangents


def plan_keyframe(robot: Robot, position: Vec3, tangent: Vec3, options: PlanOptions, initial_q: JointVector | None,
                  obstacles, acceptance: Acceptance) -> Plan:
    """The façade's plan of one keyframe, warm-started, judged by ``acceptance`` (obstacles
    None: planned and judged without them)."""
    if initial_q is not None:
        options = dataclasses.replace(options, initial_q=np.asarray(initial_q, dtype=float))
    try:
        return plan_head_pose(robot, position, tangent, options, obstacles=obstacles, acceptance=acceptance)
    except ValueError as exc:  # the façade promises not to raise; say so instead of crashing
        return Plan(ReasonCode.CORE_ERROR, f"planning core failed: {exc}", None, None)


@dataclass(frozen=True)
class Keyframes:
    """The keyframes of a head path: ``points`` (K + 1, 16) rad, the start first and the goal
    configuration last; the head path's tips (K, 3) m and tangents (K, 3) after the start;
    why each dropped intermediate keyframe failed; ``given_up``: why the path was given up
    early ("" if not) off a start resting on the ground, where no timing of the keyframes
    could mend it (see :func:`plan_keyframes`; a ``ground`` refusal, which the joint-space
    motion answers)."""

    points: FloatArray
    tips: Points
    tangents: Points
    dropped: tuple[str, ...]
    given_up: str = ""


_DRAG_STEP = 0.05  # rad, the keyframes' straight segments sampled this finely for the drag check


def _drag(robot: Robot, keyframes: list[JointVector]) -> str:
    """Why the straight segments through ``keyframes`` drag a resting point ("" if not)."""
    dense = [keyframes[0][None]]
    for a, b in zip(keyframes[:-1], keyframes[1:]):
        count = max(1, math.ceil(float(np.abs(b - a).max()) / _DRAG_STEP))
        dense.append(a + (b - a) * (np.arange(1, count + 1)[:, None] / count))
    slide = ground_contact.slides(robot, np.concatenate(dense))
    if slide is None:
        return ""
    return (f"{ground_contact.point_name(robot, slide[0])} rests on the ground and would be dragged "
            f"{slide[1] * 1e3:.1f} mm along it by the head path's keyframes (lift it first)")


def plan_keyframes(robot: Robot, start_q: JointVector, goal_plan: Plan, config, obstacles,
                   acceptance: Acceptance) -> Keyframes:
    """Keyframes from ``start_q`` along the head path to ``goal_plan`` (an accepted plan);
    ``config`` gives ``keyframe_spacing``, ``keyframe_angle`` and ``plan_options``.

    Given up early (the joint-space motion lifts the resting links first) when a start with
    links resting on the ground (:mod:`~snake_head_planner.judge.ground_contact`)

    * cannot plan the first keyframe, the path's first step off it: the next keyframe would be
      reached by a joint interpolation through shapes nobody planned. From rest this is every
      goal (bench/reach.py, 50 of 50: the paper's shape a few cm from the rest tip lifts the flat
      upper part while it lies beyond the base, CoM 35-61 mm outside the support, or sinks a
      link into the ground), and each further keyframe cost a modified fit for nothing;
    * or its keyframes drag a resting link along the ground, which no timing of them mends.
    """
    tip, head_tangent = head_pose(robot, start_q)
    tips, tangents = head_path(tip, head_tangent, goal_plan.goal, goal_plan.tangent,
                               config.keyframe_spacing, config.keyframe_angle)
    keyframes, dropped, previous = [np.asarray(start_q, dtype=float)], [], start_q
    resting = ground_contact.any_resting(robot, start_q)
    for i in range(tips.shape[0] - 1):
        p = plan_keyframe(robot, tips[i], tangents[i], config.plan_options, previous, obstacles, acceptance)
        if p.ok:
            keyframes.append(p.q)
            previous = p.q
            dragged = _drag(robot, keyframes[-2:]) if ground_contact.any_resting(robot, keyframes[-2]) else ""
            if dragged:
                return Keyframes(np.array(keyframes), tips, tangents, tuple(dropped), dragged)
        else:
            dropped.append(f"keyframe {i + 1}/{tips.shape[0]}: {p.reason}")
            if resting and i == 0:
                return Keyframes(np.array([keyframes[0], goal_plan.q]), tips, tangents, tuple(dropped),
                                 f"its first keyframe off a start resting on the ground is refused: {p.reason}")
    keyframes.append(goal_plan.q)
    return Keyframes(np.array(keyframes), tips, tangents, tuple(dropped))
