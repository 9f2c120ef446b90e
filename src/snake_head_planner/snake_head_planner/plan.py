"""One head pose in, one planned configuration out: backbone (Sec. 2.2), discretization
(Sec. 2.3) and the numbers a user needs to trust it. The façade over the core's functions.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .backbone import Backbone, PlanningError, build_backbone
from .discretization import Discretization, discretize_curvature_torsion, sample_backbone
from .kinematics import chain_points_from_frames
from .robot import Robot
from .types import FloatArray


@dataclass(frozen=True)
class PlanOptions:
    """Planner settings (defaults in ``config/planner.yaml`` for the node)."""

    k: float | None = None  # m, predefined |P4 − P3| picking the arc-length root; None = L_upper / 4
    method: str = "curvature_torsion"  # "curvature_torsion" (more methods arrive with issue 3)


@dataclass(frozen=True)
class Plan:
    """A planned head pose. ``q`` is None when planning failed (``reason`` says why)."""

    status: str  # "ok" or "error"
    reason: str  # "" when ok; else a sentence
    reason_code: str  # "" when ok; "bad_input", "unreachable", "below_ground", "no_root", ...
    goal: FloatArray | None
    tangent: FloatArray | None
    backbone: Backbone | None = None
    discretization: Discretization | None = None
    link_points: FloatArray | None = None  # (18, 3) m: tail, joints 1..16, head tip
    planning_ms: float = 0.0
    extras: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def q(self) -> FloatArray | None:
        return None if self.discretization is None else self.discretization.q

    @property
    def head_error(self) -> float | None:
        """Distance of the chain's head tip from the goal point, m."""
        if self.link_points is None or self.goal is None:
            return None
        return float(np.linalg.norm(self.link_points[-1] - self.goal))

    @property
    def head_angle_error(self) -> float | None:
        """Angle between the head link and the goal tangent, rad."""
        if self.discretization is None or self.tangent is None:
            return None
        head_axis = self.discretization.frames[-1, :3, 0]
        return float(np.arccos(np.clip(head_axis @ self.tangent, -1.0, 1.0)))


def plan_head_pose(robot: Robot, position, tangent, options: PlanOptions | None = None) -> Plan:
    """Plan the configuration that puts the head tip at ``position`` with end tangent ``tangent``.

    Never raises for bad goals: the returned Plan has ``status == "error"`` and the reason.
    """
    options = PlanOptions() if options is None else options
    start = time.perf_counter()
    try:
        if options.method != "curvature_torsion":
            raise PlanningError("bad_input", f"unknown method {options.method!r}; expected 'curvature_torsion'")
        backbone = build_backbone(robot, position, tangent, k=options.k)
        samples = sample_backbone(robot, backbone)
        disc = discretize_curvature_torsion(robot, backbone, samples)
    except PlanningError as exc:
        goal = _finite_or_none(position)
        return Plan("error", str(exc), exc.reason, goal, _finite_or_none(tangent),
                    planning_ms=(time.perf_counter() - start) * 1e3)
    points = chain_points_from_frames(robot, disc.frames)
    return Plan(
        status="ok",
        reason="",
        reason_code="",
        goal=backbone.goal,
        tangent=backbone.tangent,
        backbone=backbone,
        discretization=disc,
        link_points=points,
        planning_ms=(time.perf_counter() - start) * 1e3,
    )


def _finite_or_none(value) -> FloatArray | None:
    try:
        arr = np.asarray(value, dtype=float).reshape(3)
    except (TypeError, ValueError):
        return None
    return arr if np.all(np.isfinite(arr)) else None


def _list(a) -> list | None:
    return None if a is None else np.asarray(a, dtype=float).tolist()


def plan_to_dict(robot: Robot, plan: Plan, energy_threshold: float | None = None) -> dict:
    """The JSON object of SPEC §5 (``snake-head plan --json``); uncomputed fields are null."""
    disc, bb = plan.discretization, plan.backbone
    out = {
        "status": plan.status,
        "reason": plan.reason,
        "reason_code": plan.reason_code,
        "goal": {"position": _list(plan.goal), "tangent": _list(plan.tangent)},
        "joint_names": list(robot.joint_names),
        "joint_positions": _list(plan.q),
        "control_points": None if bb is None else bb.control_points.tolist(),
        "degree": None if bb is None else bb.degree,
        "base_arc": None if bb is None else bb.arc.as_dict(),
        "link_points": _list(plan.link_points),
        "discretization_error": None if disc is None else disc.error,
        "method": None if disc is None else disc.method,
        "local_energy": None if disc is None else disc.local_energy.tolist(),
        "energy_threshold": energy_threshold,
        "head_position_error": plan.head_error,
        "head_direction_error": plan.head_angle_error,
        "com": None,
        "support_polygon": None,
        "stable": None,
        "stability_margin": None,
        "self_collision": None,
        "min_ground_clearance": None,
        "joint_limits_ok": None if plan.q is None else bool(np.all(robot.limit_violation(plan.q) == 0)),
        "min_obstacle_distance": None,
        "planning_ms": plan.planning_ms,
    }
    out.update(plan.extras)
    return out
