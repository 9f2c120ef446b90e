"""Reason codes: why a goal, a state or a motion is refused, one enum for the whole suite
(the JSON ``reason_code`` of ``snake-head plan``/``trajectory``, the plan status's
``values["reason_code"]``, :class:`~snake_head_planner.judge.acceptance.Verdict`, :class:`Refusal`).
"""

from __future__ import annotations

import enum


class ReasonCode(enum.StrEnum):
    """Why a goal, a state or a motion is refused ("" when it is not). The values are what
    ``reason_code`` says in the JSON output and the plan status."""

    OK = ""
    BAD_INPUT = "bad_input"  # malformed goal, start state, parameter, sphere
    UNREACHABLE = "unreachable"  # goal farther than the upper part can reach
    BELOW_GROUND = "below_ground"  # goal point under the ground surface
    NO_ROOT = "no_root"  # no arc-length root of the backbone (Eq. 15)
    JOINT_LIMITS = "joint_limits"
    SELF_COLLISION = "self_collision"
    GROUND = "ground"  # the upper part through the ground
    UNSTABLE = "unstable"  # centre of mass or planned ZMP not inside the support polygon
    OBSTACLE = "obstacle"  # a link envelope touches a sphere (d_min below the clearance)
    HEAD_UNREACHABLE = "head_unreachable"  # the chain cannot put the head on the goal pose
    JOINT_JUMP = "joint_jump"  # scenario keyframes too far apart in joint space
    TIMING = "timing"  # no timing within the joint rate limits
    NO_PATH = "no_path"  # no joint-space path within the planning budget
    NO_STATE = "no_state"  # no (fresh) joint state of the robot to plan from
    EXECUTOR_REFUSED = "executor_refused"  # the robot refused the trajectory, and its replan too
    NO_EXECUTOR = "no_executor"  # no action server took the trajectory within action_timeout
    CORE_ERROR = "core_error"  # a bug in the planning core, reported instead of raised


class Refusal(ValueError):
    """The one exception of a refusal: a goal, a state, a motion or an input the suite refuses,
    with its ``code`` (a :class:`ReasonCode`) and a sentence (``str(exc)``). A ValueError, so
    that a caller that only needs "bad input or not" catches it as one."""

    def __init__(self, code: ReasonCode | str, message: str):
        super().__init__(message)
        self.code = ReasonCode(code)


class Outcome:
    """What a result with a ``reason_code`` says about itself: :attr:`ok`, and :attr:`status`,
    the JSON's word for it (a mixin of the plan and trajectory results)."""

    reason_code: ReasonCode

    @property
    def ok(self) -> bool:
        return self.reason_code is ReasonCode.OK

    @property
    def status(self) -> str:
        """"ok" or "error"."""
        return "ok" if self.ok else "error"


def in_words(exc: BaseException) -> str:
    """An exception in words for a one-line message: its first line, without the class name
    (a KeyError's key is "missing 'key'")."""
    text = str(exc).splitlines()[0] if str(exc) else ""
    if isinstance(exc, KeyError):
        return f"missing {text}" if text else "a missing key"
    return text or "no reason given"
