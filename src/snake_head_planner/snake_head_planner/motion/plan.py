"""One head pose in, one planned configuration out: backbone (Sec. 2.2), discretization
(Sec. 2.3), obstacle avoidance (Sec. 4.1) and the numbers a user needs to trust it. The façade
over the core's functions.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from snake_head_planner.avoidance.elevation import Avoidance, avoid_obstacles
from snake_head_planner.avoidance.obstacle_model import AvoidanceOptions
from snake_head_planner.curves.backbone import Backbone, build_backbone
from snake_head_planner.discretize.discretization import Discretization, discretize_curvature_torsion, sample_backbone
from snake_head_planner.discretize.modified import ModifiedOptions, ModifiedResult, discretize_modified
from snake_head_planner.judge.acceptance import Acceptance, Verdict
from snake_head_planner.judge.clearance import Sphere, check_obstacles, sphere_array, to_spheres
from snake_head_planner.judge.validity import ConfigurationValidity
from snake_head_planner.model.kinematics import chain_points_from_frames
from snake_head_planner.model.reasons import Outcome, ReasonCode, Refusal
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray, JointVector

METHODS = ("auto", "curvature_torsion", "modified")


@dataclass(frozen=True)
class PlanOptions:
    """Planner settings (defaults in ``config/planner.yaml`` for the node).

    ``method``: "auto" is the paper's rule (curvature–torsion unless a local energy exceeds
    E_t, then the modified method from that link on); "curvature_torsion" never optimises;
    "modified" optimises from the first upper link even below the threshold.
    """

    k: float | None = None  # m, predefined |P4 − P3| picking the arc-length root; None = L_upper / 4
    method: str = "auto"
    # with modified.head_constraint the head pose is a constraint of cold-started plans (the CLI
    # and the planner node turn it on; the scenario's keyframes keep the weighted pull of Fig. 21)
    modified: ModifiedOptions = field(default_factory=ModifiedOptions)
    initial_q: JointVector | None = None  # (16,) rad, warm start (previous keyframe)
    # sphere obstacles (world frame): Sphere objects, anything with centre/radius, or (M, 4) rows
    obstacles: tuple[Sphere, ...] = ()
    avoid: bool = True  # plan around the obstacles (Algorithm 1); False only measures d_min
    avoidance: AvoidanceOptions = field(default_factory=AvoidanceOptions)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; expected one of {', '.join(METHODS)}")
        object.__setattr__(self, "obstacles", to_spheres(self.obstacles))


@dataclass(frozen=True)
class Plan(Outcome):
    """A planned head pose: the judge's verdict (``reason_code``, ``reason``) and what it judged.
    ``q`` is None when no configuration was computed (``reason`` says why)."""

    reason_code: ReasonCode  # ReasonCode.OK ("") when the judge accepts the plan
    reason: str  # "" when ok; else its sentences, "; "-joined
    goal: FloatArray | None
    tangent: FloatArray | None
    backbone: Backbone | None = None
    discretization: Discretization | None = None
    modified: ModifiedResult | None = None
    validity: ConfigurationValidity | None = None
    link_points: FloatArray | None = None  # (18, 3) m: tail, joints 1..16, head tip
    planning_ms: float = 0.0
    obstacles: tuple[Sphere, ...] = ()  # the spheres planned around
    obstacle_clearance: FloatArray | None = None  # (M, 17) ds of every sphere and link, m
    avoidance: Avoidance | None = None  # what the avoidance did (None: no obstacles or avoid=False)
    verdict: Verdict | None = None  # the judge's answer for the configuration (head pose included)

    @property
    def min_obstacle_distance(self) -> float | None:
        """d_min of Sec. 4.2: the smallest ``d − r_i − R − l_t`` over spheres and links, m."""
        if self.obstacle_clearance is None or self.obstacle_clearance.size == 0:
            return None
        return float(self.obstacle_clearance.min())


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


def plan_head_pose(robot: Robot, position, tangent, options: PlanOptions | None = None, obstacles=None,
                   acceptance: Acceptance | None = None) -> Plan:
    """Plan the configuration that puts the head tip at ``position`` with end tangent ``tangent``.

    ``obstacles`` (spheres, as for ``PlanOptions.obstacles``) replaces ``options.obstacles``
    when given. With obstacles the quartic is checked against them and, if a link comes
    within its envelope, reshaped by degree elevation (:mod:`~snake_head_planner.avoidance.elevation`). ``acceptance``
    judges the configuration (default: a plain :class:`~snake_head_planner.judge.acceptance.Acceptance`, centre of
    mass strictly inside the support polygon; callers that plan often pass their own, which
    also owns the collision model).

    Never raises for bad goals: the returned Plan has ``status == "error"`` and the reason —
    bad input, no backbone (unreachable, below the ground, no arc-length root), a
    configuration the robot cannot take (joint limits, self-collision, ground, unstable), or
    obstacles that could not be cleared; the numbers are still filled in for inspection.
    """
    options = PlanOptions() if options is None else options
    start = time.perf_counter()
    acceptance = Acceptance(robot) if acceptance is None else acceptance
    avoidance = None

    last: dict = {}  # the last discretization, by curve and warm start: the estimate may be the real one

    def accepts(q: JointVector, frames: FloatArray) -> bool:
        """The judge on a configuration the search of the head pose found, with the spheres
        planned around: among those meeting the head pose it prefers one the judge accepts."""
        return acceptance.state(q, spheres, frames=frames).ok

    def discretize(bb: Backbone, warm: JointVector | None, estimate: bool = False):
        """The plan's discretization; ``estimate``: the modified method's chain from one fit of
        all upper links (no windows, no refit), for the avoidance to aim its moves with: the
        same chain within a few mm (bench/avoidance.py) at 40 % of the time."""
        settings = options.modified
        if estimate and options.method != "curvature_torsion":
            settings = dataclasses.replace(settings, window=robot.n_links - robot.n_base_links, global_refine=False)
        key = (bb.control_points.tobytes(), None if warm is None else np.asarray(warm).tobytes(), settings)
        if last.get("key") == key:
            return last["value"]
        samples = sample_backbone(robot, bb)
        if options.method == "curvature_torsion":
            value = discretize_curvature_torsion(robot, bb, samples), None
        else:
            value = discretize_modified(robot, bb, samples, settings, initial_q=warm, gate=options.method == "auto",
                                        accepts=accepts)
        last.update(key=key, value=value)
        return value

    try:
        try:
            spheres = options.obstacles if obstacles is None else to_spheres(obstacles)
        except ValueError as exc:
            raise Refusal(ReasonCode.BAD_INPUT, str(exc)) from None
        backbone = build_backbone(robot, position, tangent, k=options.k)
        check_obstacles(robot, spheres, backbone.goal, acceptance.tolerance_length)
        if spheres and options.avoid:
            avoidance = avoid_obstacles(robot, backbone, spheres, discretize, options.avoidance, options.initial_q,
                                        acceptance)
            backbone, disc, modified = avoidance.backbone, avoidance.discretization, avoidance.modified
            clearance = avoidance.clearance
        else:
            disc, modified = discretize(backbone, options.initial_q)
            clearance = acceptance.obstacle_clearances(disc.frames, sphere_array(spheres)) if spheres else None
    except Refusal as exc:
        return Plan(exc.code, str(exc), _finite_or_none(position), _finite_or_none(tangent),
                    planning_ms=(time.perf_counter() - start) * 1e3)
    verdict = acceptance.state(disc.q, spheres, frames=disc.frames, obstacle_ds=clearance)
    obstacle = dict(verdict.reasons).get(ReasonCode.OBSTACLE)
    if obstacle is not None:  # say what the avoidance did, or that it was off
        verdict = verdict.reworded(ReasonCode.OBSTACLE,
                                   avoidance.message if avoidance is not None else f"{obstacle} (avoidance off)")
    reshaped = avoidance is not None and avoidance.backbone.degree > 4
    if _head_constrained(options, reshaped) and modified is not None:
        m = options.modified
        verdict = acceptance.head(verdict, modified.head_error, modified.head_angle_error, m.head_tolerance,
                                  m.head_angle_tolerance, modified.head_search)
    return Plan(
        reason_code=verdict.code,
        reason=verdict.message,
        goal=backbone.goal,
        tangent=backbone.tangent,
        backbone=backbone,
        discretization=disc,
        modified=modified,
        validity=verdict.details,
        link_points=chain_points_from_frames(robot, disc.frames),
        planning_ms=(time.perf_counter() - start) * 1e3,
        obstacles=spheres,
        obstacle_clearance=clearance,
        avoidance=avoidance,
        verdict=verdict,
    )


def _head_constrained(options: PlanOptions, reshaped: bool) -> bool:
    """Whether the plan holds the head pose as a constraint: the modified method with
    ``head_constraint``, from a cold start (a keyframe warm-started from the previous one is an
    intermediate pose), and not a curve reshaped around spheres (the avoidance's candidates are
    warm-started fits with the weighted pull: their head error is reported, not refused)."""
    return (options.method != "curvature_torsion" and options.modified.head_constraint
            and options.initial_q is None and not reshaped)


def _finite_or_none(value) -> FloatArray | None:
    try:
        arr = np.asarray(value, dtype=float).reshape(3)
    except (TypeError, ValueError):
        return None
    return arr if np.all(np.isfinite(arr)) else None


def _list(a) -> list | None:
    return None if a is None else np.asarray(a, dtype=float).tolist()


def _closest_obstacle(robot: Robot, plan: Plan) -> dict | None:
    """The link and sphere that attain d_min, with the per-link minima (17 values, m)."""
    ds = plan.obstacle_clearance
    if ds is None or ds.size == 0:
        return None
    si, lj = divmod(int(np.argmin(ds)), robot.n_links)
    return {"link": robot.link_names[lj], "sphere": plan.obstacles[si].id, "per_link": ds.min(axis=0).tolist()}


def _avoidance_dict(avoidance: Avoidance | None) -> dict | None:
    if avoidance is None:
        return None
    return {"success": avoidance.success, "degree": avoidance.degree, "iterations": avoidance.iterations,
            "discretizations": avoidance.rounds, "message": avoidance.message}


def plan_to_dict(robot: Robot, plan: Plan, energy_threshold: float | None = None) -> dict:
    """The JSON object of SPEC §5 (``snake-head plan --json``); uncomputed fields are null."""
    disc, bb, val, mod = plan.discretization, plan.backbone, plan.validity, plan.modified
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
        "discretization_error_stm": None if mod is None else mod.error_stm,
        "s_tm": None if mod is None else mod.s_tm,
        "method": None if disc is None else disc.method,
        "first_optimized_link": None if mod is None else mod.first_link,
        "local_energy": None if disc is None else disc.local_energy.tolist(),
        "energy_threshold": energy_threshold,
        "head_position_error": plan.head_error,
        "head_direction_error": plan.head_angle_error,
        "joint_limits_ok": None if val is None else val.joint_limits.ok,
        "joints_over_limit": None if val is None else list(val.joint_limits.violating_joints),
        "joints_at_limit": None if mod is None else list(mod.at_limit),
        "com": None if val is None else val.stability.com.tolist(),
        "support_polygon": None if val is None else val.stability.polygon.tolist(),
        "stable": None if val is None else bool(val.stability.stable),
        "stability_margin": None if val is None else float(val.stability.margin),
        "self_collision": None if val is None else bool(val.self_collision.self_collision),
        "min_self_distance": None if val is None else float(val.self_collision.min_distance),
        "min_ground_clearance": None if val is None else float(val.ground.upper_min_clearance),
        "valid": None if val is None else plan.ok,  # the judge's verdict: a refused plan is not valid
        "min_obstacle_distance": plan.min_obstacle_distance,
        "obstacle_closest": _closest_obstacle(robot, plan),
        "avoidance": _avoidance_dict(plan.avoidance),
        "planning_ms": plan.planning_ms,
    }
    return out
