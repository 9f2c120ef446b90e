"""The judge's kernel: every decision "may the robot be here / move like this?", written once.

Each condition is one comparison of a measured number with its threshold, and nothing else in
the code base writes that comparison again. The measuring is done where the geometry lives
(forward kinematics, FCL, hulls, Algorithm 1's distances); the answer is given here:

====================  ===============================  ==================================
condition             number (measured elsewhere)      accepted when
====================  ===============================  ==================================
joint limits          violation beyond a limit, rad    ``violation <= tol``
self-collision        signed box distance, m           ``distance >= -tol``
ground                upper part above the ground, m   ``clearance >= -tol``
support (CoM/ZMP)     margin inside the polygon, m     ``margin > need``
obstacles             d_min of Algorithm 1, m          ``d_min > clearance``
head pose             tip miss (m), angle (rad)        both ``<=`` their tolerances
base friction         predicted base slip (m, where    ``slip <= tol``
                      the friction use > 1 / safety)
====================  ===============================  ==================================

The ground drag of a resting link is decided in :func:`~snake_head_planner.judge.ground_contact.slides` (it needs the
contact model's hysteresis); the rate limits of a timed motion in :mod:`~snake_head_planner.motion.timing`.

Two paths over the same comparisons, as MoveIt's ``PlanningScene`` checks with or without a
contact report: :func:`first_failure` (the cheap one: a code for each state, conditions
tested in :data:`ORDER` and only on the states still accepted) and :func:`failures` (the
explaining one: every condition of every state). The sentences a refusal says are the
``*_sentence`` functions below, used by every caller that refuses.

:class:`~snake_head_planner.judge.acceptance.Acceptance` is the judge's face: it holds the tolerances and margins,
measures states and motions, and asks this kernel. The functions take numpy arrays of any
shape (or floats) and return bool arrays of that shape (or bools).

No ROS, no geometry here: numpy and the reason codes only (the sim's trajectory gate imports it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.model.tolerances import CONTACT_TOL, JOINT_LIMIT_TOL

# ---- the comparisons --------------------------------------------------------------------------


def limits_ok(violation, tol: float = JOINT_LIMIT_TOL):
    """Joint angles within their limits: ``violation`` (rad beyond a limit, 0 inside) <= ``tol``."""
    return np.less_equal(violation, tol)


def self_free(distance, tol: float = CONTACT_TOL):
    """Two link boxes may touch, not penetrate: signed ``distance`` (m) >= ``-tol``."""
    return np.greater_equal(distance, -tol)


def ground_ok(clearance, tol: float = CONTACT_TOL):
    """The upper part above the ground: its lowest ``clearance`` (m) >= ``-tol``."""
    return np.greater_equal(clearance, -tol)


def support_ok(margin, need: float = 0.0):
    """A point (CoM, ZMP) inside the support polygon by more than ``need``: ``margin`` (m) > need."""
    return np.greater(margin, need)


def obstacle_ok(d_min, clearance: float = 0.0):
    """Clear of every sphere: d_min (m) of Algorithm 1 > ``clearance`` (Sec. 4.2: collision at <= 0)."""
    return np.greater(d_min, clearance)


def friction_ok(slip, tol: float):
    """The resting base holds against the links a motion drags: the ``slip`` (m) the friction
    model of :mod:`~snake_head_planner.judge.friction` predicts is at most ``tol``."""
    return np.less_equal(slip, tol)


def head_ok(tip_error: float, angle_error: float, tolerance: float, angle_tolerance: float) -> bool:
    """The head on its goal pose: tip miss (m) and head-link angle to r_a (rad) within tolerance."""
    return bool(tip_error <= tolerance and angle_error <= angle_tolerance)


# ---- the two paths over a batch of measured states ------------------------------------------

# The order in which a state's failures are named (the first gives the code): a collision with a
# sphere first (it is what the avoidance could not fix), then the configuration's own faults.
ORDER = (ReasonCode.OBSTACLE, ReasonCode.JOINT_LIMITS, ReasonCode.SELF_COLLISION, ReasonCode.GROUND,
         ReasonCode.UNSTABLE)

# the number each condition of ORDER judges, by the name Verdict.values gives it
NUMBERS = {ReasonCode.OBSTACLE: "min_obstacle_distance", ReasonCode.JOINT_LIMITS: "max_limit_violation",
           ReasonCode.SELF_COLLISION: "min_self_distance", ReasonCode.GROUND: "upper_min_clearance",
           ReasonCode.UNSTABLE: "com_margin"}


def _passes(code: ReasonCode, value, thresholds: Mapping[str, float]):
    if code is ReasonCode.OBSTACLE:
        return obstacle_ok(value, thresholds["obstacle_clearance"])
    if code is ReasonCode.JOINT_LIMITS:
        return limits_ok(value, thresholds["joint_limit_tol"])
    if code is ReasonCode.SELF_COLLISION:
        return self_free(value, thresholds["self_tol"])
    if code is ReasonCode.GROUND:
        return ground_ok(value, thresholds["ground_tol"])
    return support_ok(value, thresholds["com_margin"])


def failures(numbers: Mapping[str, object], thresholds: Mapping[str, float]) -> dict[ReasonCode, np.ndarray]:
    """The explaining path: for every condition of :data:`ORDER` whose number is given
    (``numbers[NUMBERS[code]]``, arrays of one shape), where it fails (bool array).

    ``thresholds``: ``obstacle_clearance``, ``joint_limit_tol``, ``self_tol``, ``ground_tol``,
    ``com_margin`` (m, rad)."""
    return {code: ~np.asarray(_passes(code, numbers[NUMBERS[code]], thresholds), dtype=bool)
            for code in ORDER if NUMBERS[code] in numbers}


def first_failure(numbers: Mapping[str, object], thresholds: Mapping[str, float]) -> np.ndarray:
    """The cheap path: the code of each state's first failed condition in :data:`ORDER`
    (``ReasonCode.OK`` where none fails), each condition judged only on the states that are
    still accepted. An object array of :class:`ReasonCode` of the numbers' shape."""
    shape = np.shape(next(iter(numbers.values()))) if numbers else ()
    codes = np.full(shape, ReasonCode.OK, dtype=object)
    live = np.ones(shape, dtype=bool)
    for code in ORDER:
        name = NUMBERS[code]
        if name not in numbers or not live.any():
            continue
        value = np.asarray(numbers[name], dtype=float)
        fail = np.zeros(shape, dtype=bool)
        fail[live] = ~np.asarray(_passes(code, value[live], thresholds), dtype=bool)
        codes[fail] = code
        live &= ~fail
    return codes


# ---- the sentences of a refusal -----------------------------------------------------------------


def limit_sentence(joint: str, violation: float) -> str:
    return f"{joint} exceeds its limit by {violation:.3g} rad"


def self_collision_sentence(link_a: str, link_b: str, distance: float) -> str:
    return f"self-collision {link_a}/{link_b} ({distance:.3g} m)"


def ground_sentence(link: str, clearance: float) -> str:
    return f"upper part below the ground by {-clearance:.3g} m at {link}"


def support_sentence(margin: float, need: float = 0.0, what: str = "centre of mass") -> str:
    if need > 0.0:
        return f"{what} {margin:.3g} m inside the support polygon (needs > {need:.3g} m)"
    if margin < 0.0:
        return f"{what} {-margin:.3g} m outside the support polygon"
    return f"{what} on the boundary of the support polygon"


def obstacle_sentence(link: str, sphere: int, d_min: float, clearance: float = 0.0) -> str:
    if d_min <= 0.0:
        return f"{link} is {-d_min * 1e3:.1f} mm inside the envelope of sphere {sphere}"
    return f"d_min {d_min * 1e3:.2f} mm (needs > {clearance * 1e3:.2f} mm)"


def head_missed(tip_error: float, angle_error: float, tolerance: float, angle_tolerance: float) -> str:
    """Which of the head pose's tolerances a miss exceeds: "position tolerance", "angle
    tolerance", "position and angle tolerances" (or "" when :func:`head_ok`)."""
    missed = [name for name, over in (("position", tip_error > tolerance), ("angle", angle_error > angle_tolerance))
              if over]
    return " and ".join(missed) + (" tolerances" if len(missed) == 2 else " tolerance" if missed else "")


def _head_misses(tip_error: float, angle_error: float, tolerance: float, angle_tolerance: float) -> str:
    return (f"the tip by {tip_error * 1e3:.2f} mm (tolerance {tolerance * 1e3:.2f} mm) and the head link the tangent "
            f"by {math.degrees(angle_error):.2f} deg (tolerance {math.degrees(angle_tolerance):.2f} deg)")


def head_sentence(tip_error: float, angle_error: float, tolerance: float, angle_tolerance: float,
                  searched: int = 0, closest: tuple[float, float] | None = None) -> str:
    """A refused head pose. ``tip_error`` (m) and ``angle_error`` (rad): the returned
    configuration's misses. ``searched``: fits of the head pose alone run before giving up,
    ``closest`` (tip m, angle rad) the misses of the one that came closest — how far the goal
    is from reachable, the tolerance(s) named being the ones it still misses."""
    if searched and closest is not None:
        which = head_missed(*closest, tolerance, angle_tolerance)
        return (f"the chain cannot put the head on the goal pose: the closest of {searched} fits of the head pose "
                f"alone (joint_8..joint_16 within their limits) misses "
                f"{_head_misses(*closest, tolerance, angle_tolerance)}, outside the {which}; the "
                f"configuration returned (the curve fit) misses the tip by {tip_error * 1e3:.2f} mm and the "
                f"tangent by {math.degrees(angle_error):.2f} deg")
    which = head_missed(tip_error, angle_error, tolerance, angle_tolerance)
    return (f"the chain cannot put the head on the goal pose: it misses "
            f"{_head_misses(tip_error, angle_error, tolerance, angle_tolerance)}, outside the {which}")


def head_beyond_sentence(beyond: float, tolerance: float, angle_tolerance: float, upper: str) -> str:
    """A head pose out of the upper links' reach (``beyond`` m,
    :func:`~snake_head_planner.discretize.head_search.head_out_of_reach`): with the head link
    within ``angle_tolerance`` of the tangent the tip stays more than ``beyond + tolerance`` from
    the goal (the wrist cannot come closer to it than ``beyond`` +
    the slack that angle and ``tolerance`` allow), so the position tolerance is what is missed."""
    return (f"the chain cannot put the head on the goal pose: it lies {beyond * 1e3:.1f} mm beyond the reach of "
            f"{upper} with the head link within {math.degrees(angle_tolerance):.2f} deg of the tangent, so the tip "
            f"misses it by more than {(beyond + tolerance) * 1e3:.1f} mm (tolerance {tolerance * 1e3:.2f} mm), "
            f"outside the position tolerance; no fit run")
