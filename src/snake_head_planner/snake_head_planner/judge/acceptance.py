"""One answer to "may the robot be here / move like this?" — states, motions, sphere placements.

:class:`Acceptance` is built once from the robot (``config/robot.yaml``) and the planner's
margins, and owns every tolerance of :mod:`~snake_head_planner.model.tolerances` and every margin:

* ``joint_limit_tol`` (rad): angles on a limit land a few ulp beyond it;
* ``contact_tol`` (m): a configuration may touch the ground or itself, not penetrate;
* ``ground_graze`` (m): a sampled *motion* may dip this far where it lifts a link lying flat;
* ``contact_height`` (m): a chain point this close to the base plane rests on the ground;
* ``contact_hold`` (m): ... and one of a *measured* start this close keeps its support while it
  rises less than ``contact_height`` (the hysteresis of the one contact model, sized to the
  sim: :mod:`~snake_head_planner.model.tolerances`);
* ``tolerance_length`` (m): l_t of Algorithm 1 in every d_min;
* ``com_margin`` (m): a state's centre of mass must lie more than this inside the support
  polygon (0 for a plan's static validity, the planner's ``zmp_margin`` for its keyframes);
* ``zmp_margin`` (m): the planned ZMP's smallest distance inside the support polygon;
* ``obstacle_clearance`` (m): the smallest accepted d_min (Sec. 4.2: collision when <= 0);
* ``max_obstacles``: the most spheres a set may hold (a setting, like the margins).

The planning façade, the trajectory's keyframes and dense check, the obstacle avoidance, the
sim's trajectory gate and sphere placement, and a sampling planner's validity checker all ask
it. Answers are :class:`Verdict` objects: ``ok``, a :class:`ReasonCode`, a sentence and the
numbers. It owns its :class:`~snake_head_planner.judge.collision.SelfCollisionModel` (locked: one check at a time).

No ROS here. Angles in rad, lengths in m, world frame (z up, base centre line in z = 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from snake_head_planner.discretize.head_search import HeadSearch
from snake_head_planner.judge import friction, ground_contact, kernel as judge
from snake_head_planner.judge.clearance import link_clearances, sphere_array, to_spheres
from snake_head_planner.judge.collision import SelfCollisionModel
from snake_head_planner.judge.fast_validity import FastValidity
from snake_head_planner.judge.validity import ConfigurationValidity, check_configuration, link_ground_clearance
from snake_head_planner.model import tolerances
from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray, JointVector


@dataclass(frozen=True)
class Verdict:
    """The answer of an :class:`Acceptance` check.

    Attributes:
        code: :attr:`ReasonCode.OK` when accepted, else the first failed condition.
        message: one sentence per failed condition ("; "-joined), "" when accepted.
        values: the numbers behind it (m, rad, s), e.g. ``min_self_distance``,
            ``upper_min_clearance``, ``com_margin``, ``max_limit_violation``,
            ``min_obstacle_distance``; for a motion also ``t`` of the first failure.
        details: the full :class:`~snake_head_planner.judge.validity.ConfigurationValidity` of a state, if computed.
        reasons: ``(code, sentence)`` of every failed condition, in the order named.
    """

    code: ReasonCode
    message: str = ""
    values: Mapping[str, float] = field(default_factory=dict)
    details: ConfigurationValidity | None = None
    reasons: tuple[tuple[ReasonCode, str], ...] = ()

    @property
    def ok(self) -> bool:
        return self.code is ReasonCode.OK

    def reworded(self, code: ReasonCode, text: str) -> Verdict:
        """The same verdict with the sentence of failed condition ``code`` replaced by ``text``
        (a caller that knows more about it, e.g. what the avoidance tried)."""
        reasons = tuple((c, text if c is code else t) for c, t in self.reasons)
        return Verdict(self.code, "; ".join(t for _, t in reasons), self.values, self.details, reasons)


def as_sphere_array(spheres: object) -> FloatArray:
    """(M, 4) ``[x, y, z, radius]`` rows (m) from an (M, 4) array or anything
    :func:`~snake_head_planner.judge.clearance.to_spheres` takes; ValueError for a malformed sphere."""
    if isinstance(spheres, np.ndarray) and spheres.ndim == 2 and spheres.shape[1] == 4:
        return spheres.astype(float, copy=False)
    return sphere_array(to_spheres(spheres))


def _sphere_ids(spheres: object, arr: FloatArray) -> list[int]:
    """Ids of the spheres (1, 2, ... for plain rows), for messages."""
    if isinstance(spheres, np.ndarray):
        return list(range(1, arr.shape[0] + 1))
    return [s.id for s in to_spheres(spheres)]


DEFAULT_MAX_OBSTACLES = 256  # spheres; planner.yaml / sim.yaml max_obstacles
# spheres, the highest max_obstacles accepts: a 17-s trajectory among 1,024 far spheres took 41 s
# to plan on a 2-core machine (256: 13 s, 3: 2.7 s), so a larger set is work no goal can wait for
MAX_OBSTACLES_LIMIT = 1024



class Acceptance:
    """The acceptance of states and motions (module docstring); build once, ask often.

    Args:
        robot: the model.
        com_margin, zmp_margin, obstacle_clearance: the margins (m), see the module docstring.
        model: a :class:`SelfCollisionModel` of ``robot`` to share; default a new one.
    """

    joint_limit_tol = tolerances.JOINT_LIMIT_TOL
    contact_tol = tolerances.CONTACT_TOL
    ground_graze = tolerances.GROUND_GRAZE
    contact_height = tolerances.CONTACT_HEIGHT
    contact_hold = tolerances.CONTACT_HOLD
    tolerance_length = tolerances.TOLERANCE_LENGTH
    friction_safety = friction.FRICTION_SAFETY

    def __init__(self, robot: Robot, com_margin: float = 0.0, zmp_margin: float = 0.0,
                 obstacle_clearance: float = 0.0, model: SelfCollisionModel | None = None,
                 max_obstacles: int = DEFAULT_MAX_OBSTACLES) -> None:
        for name, value in (("com_margin", com_margin), ("zmp_margin", zmp_margin),
                            ("obstacle_clearance", obstacle_clearance)):
            if not math.isfinite(value):
                raise ValueError(f"{name} must be a finite length (m), got {value!r}")
        if isinstance(max_obstacles, bool) or not isinstance(max_obstacles, (int, np.integer)) or max_obstacles < 0:
            raise ValueError(f"max_obstacles must be a whole number >= 0, got {max_obstacles!r}")
        if model is not None and model.robot is not robot:
            raise ValueError("the collision model belongs to another robot")
        self.robot = robot
        self.com_margin = float(com_margin)
        self.zmp_margin = float(zmp_margin)
        self.obstacle_clearance = float(obstacle_clearance)
        self.max_obstacles = int(max_obstacles)
        self.model = SelfCollisionModel(robot) if model is None else model
        self._fast: FastValidity | None = None

    def with_margins(self, **margins: float) -> Acceptance:
        """A copy with other margins (``com_margin=``, ...), sharing the collision model."""
        current = {"com_margin": self.com_margin, "zmp_margin": self.zmp_margin,
                   "obstacle_clearance": self.obstacle_clearance}
        unknown = set(margins) - set(current)
        if unknown:
            raise ValueError(f"unknown margins {sorted(unknown)}")
        return Acceptance(self.robot, **{**current, **margins}, model=self.model, max_obstacles=self.max_obstacles)

    def tolerances(self) -> dict[str, float]:
        """Every tolerance and margin by name (m or rad)."""
        names = ("joint_limit_tol", "contact_tol", "ground_graze", "contact_height", "contact_hold", "tolerance_length",
                 "com_margin", "zmp_margin", "obstacle_clearance")
        return {n: float(getattr(self, n)) for n in names}

    # ---- obstacles ----------------------------------------------------------------------------
    def obstacle_clearances(self, frames: FloatArray, spheres: FloatArray) -> FloatArray:
        """(..., M, 17) Algorithm 1's ``d − r_i − R − l_t`` of every sphere and link, m."""
        return link_clearances(self.robot, frames, as_sphere_array(spheres), self.tolerance_length).ds

    def d_min(self, frames: FloatArray, spheres: FloatArray) -> FloatArray:
        """(...) smallest clearance over spheres and links for frames (..., 17, 4, 4), m;
        +inf without spheres."""
        arr = as_sphere_array(spheres)
        frames = np.asarray(frames, dtype=float)
        if arr.shape[0] == 0:
            return np.full(frames.shape[:-3], np.inf)
        return self.obstacle_clearances(frames, arr).min(axis=(-2, -1))

    def obstacle_ok(self, d_min: float) -> bool:
        """d_min above the clearance (Sec. 4.2: the robot collides when d_min <= 0)."""
        return bool(judge.obstacle_ok(d_min, self.obstacle_clearance))

    def spheres_clear(self, frames: FloatArray | None, spheres: object) -> Verdict:
        """May these spheres be placed with the robot at link ``frames`` (17, 4, 4)? Refused
        (``bad_input``) when a sphere overlaps a link envelope (d_min <= 0): the physics would
        fling the links out of it, and no plan could start. Refused too: more than
        ``max_obstacles`` spheres (the planner's checks and the sim's distances scale with
        their number). The planner and the sim both place spheres through this one check.
        ``frames`` None (no measured state yet): only the count is judged."""
        arr = as_sphere_array(spheres)
        if arr.shape[0] > self.max_obstacles:
            return Verdict(ReasonCode.BAD_INPUT, f"{arr.shape[0]} spheres exceed max_obstacles = {self.max_obstacles}: "
                                                 f"the set is refused", {"n_obstacles": float(arr.shape[0])})
        if arr.shape[0] == 0 or frames is None:
            return Verdict(ReasonCode.OK)
        ds = self.obstacle_clearances(frames, arr)
        k, j = np.unravel_index(int(np.argmin(ds)), ds.shape)
        if judge.obstacle_ok(ds[k, j]):
            return Verdict(ReasonCode.OK, values={"min_obstacle_distance": float(ds[k, j])})
        return Verdict(ReasonCode.BAD_INPUT, f"sphere {_sphere_ids(spheres, arr)[k]} would overlap {self.robot.link_names[j]} by "
                                             f"{-ds[k, j] * 1e3:.1f} mm: obstacles cannot be placed inside the robot",
                       {"min_obstacle_distance": float(ds[k, j])})

    # ---- states -------------------------------------------------------------------------------
    def state(self, q: JointVector, spheres: object = (), frames: FloatArray | None = None,
              obstacle_ds: FloatArray | None = None) -> Verdict:
        """Every condition of one configuration ``q`` (16,) rad: joint limits, self-collision,
        ground, the centre of mass more than ``com_margin`` inside the support polygon, and
        d_min above ``obstacle_clearance`` for ``spheres``.

        ``frames`` (17, 4, 4) and ``obstacle_ds`` (M, 17) may be passed when the caller has
        them already (a discretization carries its frames)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.n_joints,) or not np.all(np.isfinite(q)):
            return Verdict(ReasonCode.BAD_INPUT,
                           f"expected {self.robot.n_joints} finite joint angles, got {q.tolist()}")
        frames = link_frames(self.robot, q) if frames is None else frames
        v = check_configuration(self.robot, q, model=self.model, frames=frames)
        margin = v.stability.margin
        values = {"max_limit_violation": v.joint_limits.max_violation,
                  "min_self_distance": v.self_collision.min_distance,
                  "upper_min_clearance": v.ground.upper_min_clearance, "com_margin": margin}
        arr = as_sphere_array(spheres)
        ds = None
        if arr.shape[0]:
            ds = self.obstacle_clearances(frames, arr) if obstacle_ds is None else np.asarray(obstacle_ds)
            values["min_obstacle_distance"] = float(ds.min())
        failed = [code for code, fails in judge.failures(values, self.thresholds()).items() if fails]
        if not failed:
            return Verdict(ReasonCode.OK, values=values, details=v)
        reasons = tuple((c, text) for c in failed for text in self._sentences(c, v, values, spheres, arr, ds))
        return Verdict(reasons[0][0], "; ".join(text for _, text in reasons), values, v, reasons)

    def head(self, verdict: Verdict, tip_error: float, angle_error: float, tolerance: float,
             angle_tolerance: float, search: HeadSearch | None = None) -> Verdict:
        """``verdict`` of a configuration with its head pose judged too (:func:`~snake_head_planner.judge.kernel.head_ok`:
        tip miss ``tip_error`` m within ``tolerance``, head link ``angle_error`` rad off the goal
        tangent within ``angle_tolerance``): a head off its pose refuses it first
        (``head_unreachable``), whatever else failed. ``search``: the search of the head pose
        alone run before giving up; its closest miss (or how far out of reach the pose lies)
        is what the sentence states."""
        if judge.head_ok(tip_error, angle_error, tolerance, angle_tolerance):
            return verdict
        if search is not None and search.beyond > 0.0:
            upper = f"{self.robot.link_names[self.robot.n_base_links]}..{self.robot.link_names[-2]}"
            sentence = judge.head_beyond_sentence(search.beyond, tolerance, angle_tolerance, upper)
        elif search is not None and search.starts:
            sentence = judge.head_sentence(tip_error, angle_error, tolerance, angle_tolerance, search.starts,
                                           (search.tip_error, search.angle_error))
        else:
            sentence = judge.head_sentence(tip_error, angle_error, tolerance, angle_tolerance)
        reasons = ((ReasonCode.HEAD_UNREACHABLE, sentence), *verdict.reasons)
        return Verdict(ReasonCode.HEAD_UNREACHABLE, "; ".join(t for _, t in reasons), verdict.values, verdict.details,
                       reasons)

    def thresholds(self, ground_tol: float | None = None) -> dict[str, float]:
        """The thresholds of :func:`~snake_head_planner.judge.kernel.failures` for a state (``ground_tol`` m: the ground's,
        default ``contact_tol``)."""
        return {"obstacle_clearance": self.obstacle_clearance, "joint_limit_tol": self.joint_limit_tol,
                "self_tol": self.contact_tol, "ground_tol": self.contact_tol if ground_tol is None else ground_tol,
                "com_margin": self.com_margin}

    def _sentences(self, code: ReasonCode, v: ConfigurationValidity, values: Mapping[str, float], spheres: object,
                   arr: FloatArray, ds: FloatArray | None) -> list[str]:
        """The judge's sentences of one failed condition of a state."""
        robot = self.robot
        if code is ReasonCode.JOINT_LIMITS:
            return [judge.limit_sentence(name, v.joint_limits.violation[robot.joint_index(name)])
                    for name in v.joint_limits.violating_joints]
        if code is ReasonCode.SELF_COLLISION:
            pairs = v.self_collision.colliding_pairs or ((*v.self_collision.closest_pair,
                                                          v.self_collision.min_distance),)
            return [judge.self_collision_sentence(a, b, d) for a, b, d in pairs]
        if code is ReasonCode.GROUND:
            return [judge.ground_sentence(v.ground.upper_lowest_link, v.ground.upper_min_clearance)]
        if code is ReasonCode.UNSTABLE:
            return [judge.support_sentence(values["com_margin"], self.com_margin)]
        si, lj = divmod(int(np.argmin(ds)), robot.n_links)
        return [judge.obstacle_sentence(robot.link_names[lj], _sphere_ids(spheres, arr)[si], values["min_obstacle_distance"],
                                        self.obstacle_clearance)]

    def fast(self, motion: bool = True, ground_allowance: float = 0.0, clear_height: float | None = None) -> FastValidity:
        """The cheap path for a sampling planner's inner loop: a
        :class:`~snake_head_planner.judge.fast_validity.FastValidity` with these tolerances and margins (its own caches
        and collision model: one per thread). It never calls a state valid that :meth:`state`
        refuses (test_fast_validity: 10,000 boundary-heavy states). Its states are those of a
        motion (a sampling planner's path): the ground may be grazed by ``ground_graze``, as
        the dense check of a motion allows, so a measured start with the sim's contact noise
        is not refused; ``motion=False`` judges a state as :meth:`state` does (contact only).
        ``clear_height`` (m): links 10-17 must be that far off the ground (a motion in the air).
        (``contact_tol`` is added to the graze: the fast kinematics and :func:`start_penetration`
        round a sunk start's depth differently in the last bits.)"""
        return FastValidity(self.robot, com_margin=self.com_margin, clear_height=clear_height,
                            ground_tolerance=self.ground_graze + ground_allowance + self.contact_tol if motion else self.contact_tol,
                            joint_limit_tolerance=self.joint_limit_tol, obstacle_clearance=self.obstacle_clearance,
                            obstacle_tolerance=self.tolerance_length)

    def state_ok(self, q: JointVector, spheres: FloatArray | None = None) -> bool:
        """:meth:`state`'s answer alone, by :meth:`fast` (built on first use); ``spheres`` as
        an (M, 4) array."""
        if self._fast is None:
            self._fast = self.fast(motion=False)
        return self._fast.is_valid(q, None if spheres is None else as_sphere_array(spheres))

    # ---- motions ------------------------------------------------------------------------------
    def slip(self, q: FloatArray, frames: FloatArray | None = None) -> tuple[int | None, float, float]:
        """The quasi-static friction check of a sampled motion ``q`` (T, 16) rad
        (:mod:`~snake_head_planner.judge.friction`): ``(index of the first sample by which the base may have slid more
        than SLIDE_TOL, or None; that slide (m, the whole motion's when None); the largest
        friction use)``. The slide counts the dragged links' travel where their friction needs
        more than ``1 / friction_safety`` of what the resting base can put up: the safety factor
        covers the model's underestimate of link 9's load. A motion whose joints 1-7 move no
        base point (tail, joints 1-8) farther than ``tolerances.BASE_SETTLE`` (a measured base
        settling onto the planned arc) is judged with them held at its first sample."""
        q = np.asarray(q, dtype=float)
        nb = self.robot.n_base_links
        base = slice(0, nb - 1)  # joints 1-7: the base arc's own joints
        if q.shape[0] > 1 and np.any(q[:, base] != q[:1, base]):
            points = (link_frames(self.robot, q) if frames is None else np.asarray(frames))[:, : nb + 1, :3, 3]
            settle = float(np.linalg.norm(points - points[:1], axis=-1).max())
            if settle <= tolerances.BASE_SETTLE:  # False for NaN: judged as it is
                q = q.copy()
                q[:, base] = q[:1, base]
                frames = None
        use = friction.friction_use(self.robot, q, frames=frames)
        if use.use.size == 0:
            return None, 0.0, 0.0
        travel = friction.slip_travel(use, 1.0 / self.friction_safety)
        bad = np.flatnonzero(~judge.friction_ok(travel, tolerances.SLIDE_TOL))
        if bad.size:
            return int(bad[0]) + 1, float(travel[bad[0]]), float(use.use.max())
        return None, float(travel[-1]), float(use.use.max())

    def motion(self, t: FloatArray, q: FloatArray, spheres: object = (), frames: FloatArray | None = None,
               ground_allowance: float = 0.0) -> Verdict:
        """A sampled motion: joint limits, self-collision, the upper part no more than
        ``ground_graze`` below the ground, no resting link dragged along it
        (:func:`~snake_head_planner.judge.ground_contact.slides`), no slip of the resting base under the links the motion
        drags (link 9 turned by joint 8: :meth:`slip`), and d_min above ``obstacle_clearance``, at every
        sample ``q`` (T, 16) rad at times ``t`` (T,) s. (The ZMP is judged by the timing,
        which slows a motion down until it keeps ``zmp_margin``.) The first failing sample
        refuses it, with its time. ``ground_allowance`` (m) deepens the graze for a motion that
        starts from a measured state already that far below the ground (see
        :func:`start_penetration`)."""
        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        robot = self.robot
        if q.ndim != 2 or q.shape[1] != robot.n_joints or q.shape[0] == 0 or not np.all(np.isfinite(q)) \
                or t.shape != q.shape[:1] or not np.all(np.isfinite(t)):
            return Verdict(ReasonCode.BAD_INPUT, f"expected finite times (T,) and joint angles (T >= 1, {robot.n_joints}), "
                                                 f"got shapes {t.shape} and {q.shape}")
        frames = link_frames(robot, q) if frames is None else np.asarray(frames, dtype=float)
        violation = robot.limit_violation(q).max(axis=-1)
        upper = link_ground_clearance(robot, frames)[:, robot.n_base_links :].min(axis=-1)
        free, smallest = self.model.sweep(frames)  # the smallest self distance from FCL at a few samples
        values = {"min_self_distance": smallest, "upper_min_clearance": float(upper.min())}
        bad = ~judge.limits_ok(violation, self.joint_limit_tol)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            return Verdict(ReasonCode.JOINT_LIMITS, f"the motion leaves the joint limits by "
                           f"{violation[i]:.3g} rad at t = {t[i]:.2f} s", {**values, "t": float(t[i])})
        bad = ~free
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            depth = float(self.model.min_distances(frames[i]))
            return Verdict(ReasonCode.SELF_COLLISION, f"self-collision ({depth:.3g} m) at "
                           f"t = {t[i]:.2f} s", {**values, "t": float(t[i])})
        bad = ~judge.ground_ok(upper, self.ground_graze + ground_allowance)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            return Verdict(ReasonCode.GROUND, f"the upper part goes {-upper[i]:.3g} m below the "
                           f"ground at t = {t[i]:.2f} s", {**values, "t": float(t[i])})
        slide = ground_contact.slides(self.robot, q, frames)
        if slide is not None:
            k, distance, i = slide
            return Verdict(ReasonCode.GROUND, f"{ground_contact.point_name(self.robot, k)} rests on the ground and would "
                           f"be dragged {distance * 1e3:.1f} mm along it from t = {t[i]:.2f} s (lift it first)",
                           {**values, "t": float(t[i]), "slide": distance})
        i, slip, use = self.slip(q, frames)
        values.update(friction_use=use, base_slip=slip)
        if i is not None:
            return Verdict(ReasonCode.GROUND, f"the base would slip {slip * 1e3:.1f} mm on the ground by t = {t[i]:.2f} s: "
                           f"the links the motion drags along it need up to {use:.0%} of the friction the resting "
                           f"base can put up (accepted up to {1.0 / self.friction_safety:.0%})",
                           {**values, "t": float(t[i])})
        arr = as_sphere_array(spheres)
        if arr.shape[0]:
            d = self.d_min(frames, arr)
            values["min_obstacle_distance"] = float(d.min())
            bad = ~judge.obstacle_ok(d, self.obstacle_clearance)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                return Verdict(ReasonCode.OBSTACLE, f"a link comes within {d[i]:.3g} m of an obstacle at "
                               f"t = {t[i]:.2f} s (needs > {self.obstacle_clearance:.3g} m)",
                               {**values, "t": float(t[i])})
        return Verdict(ReasonCode.OK, values=values)


def start_penetration(acceptance: Acceptance, q: JointVector) -> float:
    """How far (m, >= 0) the upper part of a measured start ``q`` (16,) lies below the ground
    surface beyond the motion's graze, by the planner's kinematics: the sim's contacts sink
    under load (0.5-0.7 mm measured under a raised head) and the planner cannot see the base's
    real pose. A motion from there may not go deeper than that (plus the graze), and is not
    refused for starting where the robot already is."""
    clearance = link_ground_clearance(acceptance.robot, link_frames(acceptance.robot, q))
    return max(0.0, -float(clearance[acceptance.robot.n_base_links:].min()) - acceptance.ground_graze)
