"""Head paths through a field of spheres (Sec. 4.2): scenario files and their offline plan.

A scenario is a set of sphere obstacles and a sequence of head waypoints (head tip position and
end tangent, world frame). :func:`run_scenario` plans a configuration at every waypoint with
:func:`plan.plan_head_pose`, each warm-started from the previous keyframe's joint angles so
that consecutive configurations stay on one solution branch, and bounds the largest joint
jump between consecutive keyframes (a larger one is a branch flip, reported as a failure).

File format (YAML, units m and rad)::

    name: paper_obstacles
    description: free text
    robot: null                # robot file, relative to the scenario file; null: config/robot.yaml
    tolerance_length: 0.0001   # optional: m, l_t of Algorithm 1; must equal the project's (tolerances.py)
    max_joint_jump: 0.35       # rad, largest accepted |q_k − q_{k−1}| of any joint
    base_points: [[x, y, z], ...]  # optional: tail and base joints the robot must reproduce (1 cm)
    spheres:
      - {id: 1, centre: [x, y, z], radius: 0.05}
    waypoints:
      - {name: a, position: [x, y, z], tangent: [tx, ty, tz]}
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.judge.clearance import Sphere, base_chain_points, check_obstacles, to_spheres
from snake_head_planner.model.config import read_yaml_file
from snake_head_planner.model.reasons import ReasonCode, Refusal
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import TOLERANCE_LENGTH
from snake_head_planner.model.types import FloatArray
from snake_head_planner.motion.plan import Plan, PlanOptions, plan_head_pose

DEFAULT_MAX_JOINT_JUMP = 0.35  # rad (20°): keyframes a few centimetres apart move joints far less
_SCENARIO_KEYS = {"name", "description", "robot", "tolerance_length", "max_joint_jump", "base_points", "spheres",
                  "waypoints"}
BASE_POINT_TOL = 0.01  # m, SPEC §2: the default base reproduces the paper's base points within 1 cm
_WAYPOINT_KEYS = {"name", "position", "tangent"}
_TANGENT_MIN_NORM = 1e-9


@dataclass(frozen=True)
class Waypoint:
    """A head goal: tip ``position`` (m) and end ``tangent`` (unit), world frame."""

    name: str
    position: tuple[float, float, float]
    tangent: tuple[float, float, float]


@dataclass(frozen=True)
class Scenario:
    """Spheres and head waypoints, validated (see the module docstring for the file format)."""

    name: str
    description: str
    spheres: tuple[Sphere, ...]
    waypoints: tuple[Waypoint, ...]
    max_joint_jump: float = DEFAULT_MAX_JOINT_JUMP  # rad
    robot_file: Path | None = None
    base_points: FloatArray | None = None  # (n_base_links + 1, 3) m, expected tail and base joints


def _vector(value: object, what: str) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be 3 numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _positive(value: object, what: str) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{what} must be a positive number, got {value!r}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a positive number, got {value!r}") from None
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{what} must be a positive number, got {value!r}")
    return number


def spheres_from_list(entries: object, where: str = "spheres") -> tuple[Sphere, ...]:
    """Spheres from a parsed YAML list of ``{id, centre, radius}``; ValueError names the entry."""
    if not isinstance(entries, list):
        raise ValueError(f"{where} must be a list of {{id, centre, radius}} entries, got {type(entries).__name__}")
    out = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, Mapping):
            raise ValueError(f"{where}[{i}] must be a mapping {{id, centre, radius}}, got {entry!r}")
        try:
            out.extend(to_spheres([{"id": i + 1, **entry}]))
        except ValueError as exc:
            raise ValueError(f"{where}[{i}]: {exc}") from None
    try:
        return to_spheres(out)  # unique ids
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def sphere_entries(path: str | Path, name: str | None = None) -> object:
    """The sphere entries of a YAML file, unchecked: the file's list of ``{id, centre, radius}``
    or the ``spheres:`` of a mapping (a scenario file). One-line ValueError starting with
    ``name`` (default the path) when the file is neither."""
    doc = read_yaml_file(path, "obstacle file")
    if isinstance(doc, Mapping):
        if "spheres" not in doc:
            raise ValueError(f"{path if name is None else name}: expected a list of spheres or a mapping with 'spheres'")
        doc = doc["spheres"]
    return doc


def load_spheres(path: str | Path) -> tuple[Sphere, ...]:
    """Spheres of a YAML file: a list of ``{id, centre, radius}`` or a mapping with ``spheres:``
    (a scenario file). ValueError with a one-line reason for a malformed file."""
    path = Path(path)
    doc = sphere_entries(path)
    try:
        return spheres_from_list(doc)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def scenario_from_dict(doc: object, base_dir: Path | None = None) -> Scenario:
    """Validate a parsed scenario document; ValueError with a one-line reason naming the entry."""
    if not isinstance(doc, Mapping):
        raise ValueError("a scenario must be a mapping with 'spheres' and 'waypoints'")
    unknown = set(doc) - _SCENARIO_KEYS
    if unknown:
        raise ValueError(f"unknown scenario keys {sorted(unknown)}; expected {sorted(_SCENARIO_KEYS)}")
    for key in ("spheres", "waypoints"):
        if key not in doc:
            raise ValueError(f"missing '{key}'")
    spheres = spheres_from_list(doc["spheres"])
    entries = doc["waypoints"]
    if not isinstance(entries, list):
        raise ValueError(f"'waypoints' must be a list of {{name, position, tangent}} entries, got {type(entries).__name__}")
    if not entries:
        raise ValueError("'waypoints' is empty: give at least one head waypoint")
    waypoints = []
    for i, entry in enumerate(entries):
        where = f"waypoints[{i}]"
        if not isinstance(entry, Mapping):
            raise ValueError(f"{where} must be a mapping {{name, position, tangent}}, got {entry!r}")
        name = str(entry.get("name", i + 1))
        where = f"waypoints[{i}] ({name!r})"
        unknown = set(entry) - _WAYPOINT_KEYS
        if unknown:
            raise ValueError(f"{where}: unknown keys {sorted(unknown)}")
        for key in ("position", "tangent"):
            if key not in entry:
                raise ValueError(f"{where}: missing '{key}'")
        position = _vector(entry["position"], f"{where}: position")
        tangent = _vector(entry["tangent"], f"{where}: tangent")
        norm = math.sqrt(sum(c * c for c in tangent))
        if norm < _TANGENT_MIN_NORM:
            raise ValueError(f"{where}: tangent {list(tangent)} has zero length")
        waypoints.append(Waypoint(name, position, tuple(c / norm for c in tangent)))  # type: ignore[arg-type]
    names = [w.name for w in waypoints]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"waypoint names must be unique, {dup} repeated")
    tolerance = doc.get("tolerance_length", TOLERANCE_LENGTH)
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or tolerance != TOLERANCE_LENGTH:
        raise ValueError(f"tolerance_length is l_t of Algorithm 1, {TOLERANCE_LENGTH:g} m for the whole suite "
                         f"(snake_head_planner.model.tolerances); got {tolerance!r}: leave it out or give that value")
    jump = _positive(doc.get("max_joint_jump", DEFAULT_MAX_JOINT_JUMP), "max_joint_jump (rad)")
    base_points = doc.get("base_points")
    if base_points is not None:
        try:
            base_points = np.asarray(base_points, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"base_points must be a list of [x, y, z] points, got {doc['base_points']!r}") from None
        if base_points.ndim != 2 or base_points.shape[1] != 3 or not np.all(np.isfinite(base_points)):
            raise ValueError(f"base_points must be a list of [x, y, z] points, got {doc['base_points']!r}")
    robot_file = doc.get("robot")
    if robot_file is not None:
        if not isinstance(robot_file, str):
            raise ValueError(f"robot must be a file path or null, got {robot_file!r}")
        robot_file = Path(robot_file)
        if base_dir is not None and not robot_file.is_absolute():
            robot_file = base_dir / robot_file
    return Scenario(
        name=str(doc.get("name", "scenario")),
        description=str(doc.get("description", "")).strip(),
        spheres=spheres,
        waypoints=tuple(waypoints),
        max_joint_jump=jump,
        robot_file=robot_file,
        base_points=base_points,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; ValueError ``"<path>: <reason>"`` when malformed."""
    path = Path(path)
    doc = read_yaml_file(path, "scenario file")
    try:
        return scenario_from_dict(doc, base_dir=path.parent)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def check_scenario(robot: Robot, scenario: Scenario) -> None:
    """ValueError naming what no plan can get around: a robot whose base is not where the
    scenario's ``base_points`` put it, a sphere overlapping the base part, or one containing a
    waypoint's goal point."""
    if scenario.base_points is not None:
        have = base_chain_points(robot)
        if scenario.base_points.shape != have.shape:
            raise ValueError(f"base_points has {scenario.base_points.shape[0]} points, the robot's base chain "
                             f"{have.shape[0]} (tail and joints 1..{robot.n_base_links})")
        off = np.linalg.norm(scenario.base_points - have, axis=1)
        k = int(np.argmax(off))
        if off[k] > BASE_POINT_TOL:
            where = "the tail point" if k == 0 else f"joint {k}"
            raise ValueError(f"the robot's base is {off[k]:.4f} m from base_points at {where}: the spheres are "
                             f"placed for another base (more than {BASE_POINT_TOL} m)")
    for waypoint in scenario.waypoints:
        try:
            check_obstacles(robot, scenario.spheres, np.array(waypoint.position))
        except Refusal as exc:
            text = str(exc)
            if "goal point" in text:
                text = text.replace("the goal point", f"the goal point of waypoint {waypoint.name!r}")
            raise ValueError(text) from None


# ---- planning the waypoints -----------------------------------------------------------------


@dataclass(frozen=True)
class Keyframe:
    """One planned waypoint.

    ``joint_jump`` is the largest ``|q_k − q_{k−1}|`` over the joints (rad), at joint
    ``jump_joint``, against the previous keyframe with a configuration (None for the first).
    """

    index: int
    waypoint: Waypoint
    plan: Plan
    joint_jump: float | None
    jump_joint: str | None
    jump_ok: bool

    @property
    def d_min(self) -> float | None:
        """m, Sec. 4.2's d_min of the keyframe's chain (None without spheres or configuration)."""
        return self.plan.min_obstacle_distance

    @property
    def degree(self) -> int | None:
        return None if self.plan.backbone is None else self.plan.backbone.degree

    @property
    def iterations(self) -> int:
        return 0 if self.plan.avoidance is None else self.plan.avoidance.iterations

    @property
    def ok(self) -> bool:
        return self.plan.ok and self.jump_ok

    @property
    def reason_code(self) -> ReasonCode:
        """Why the keyframe is refused: the plan's code, else ``joint_jump`` for a branch flip."""
        if not self.plan.ok:
            return self.plan.reason_code
        return ReasonCode.OK if self.jump_ok else ReasonCode.JOINT_JUMP


@dataclass(frozen=True)
class ScenarioRun:
    """The keyframes of one scenario, planned with or without avoidance."""

    scenario: Scenario
    avoidance: bool
    keyframes: tuple[Keyframe, ...]

    @property
    def ok(self) -> bool:
        return all(k.ok for k in self.keyframes)

    @property
    def max_joint_jump(self) -> float | None:
        jumps = [k.joint_jump for k in self.keyframes if k.joint_jump is not None]
        return max(jumps) if jumps else None

    @property
    def d_min(self) -> FloatArray:
        """(K,) d_min per keyframe, m (NaN where nothing was planned)."""
        return np.array([np.nan if k.d_min is None else k.d_min for k in self.keyframes])

    def failures(self) -> list[str]:
        """One sentence per failed keyframe."""
        out = []
        for k in self.keyframes:
            label = f"keyframe {k.index} ({k.waypoint.name!r})"
            if not k.plan.ok:
                out.append(f"{label}: {k.plan.reason}")
            if not k.jump_ok:
                out.append(f"{label}: {k.jump_joint} jumps {math.degrees(k.joint_jump):.1f} deg from the previous "
                           f"keyframe, more than the {math.degrees(self.scenario.max_joint_jump):.1f} deg allowed")
        return out


def run_scenario(robot: Robot, scenario: Scenario, avoidance: bool = True,
                 options: PlanOptions | None = None) -> ScenarioRun:
    """Plan every waypoint of ``scenario`` in order, each warm-started from the previous
    keyframe's configuration (``options.initial_q`` seeds the first).

    Raises ValueError (:func:`check_scenario`) for spheres no plan can get around.
    """
    check_scenario(robot, scenario)
    base = PlanOptions() if options is None else options
    base = dataclasses.replace(base, obstacles=scenario.spheres, avoid=avoidance)
    warm = base.initial_q
    previous = None
    keyframes = []
    acceptance = Acceptance(robot)
    for index, waypoint in enumerate(scenario.waypoints):
        plan = plan_head_pose(robot, waypoint.position, waypoint.tangent, dataclasses.replace(base, initial_q=warm),
                              acceptance=acceptance)
        jump = jump_joint = None
        if plan.q is not None:
            if previous is not None:
                delta = np.abs(plan.q - previous)
                j = int(np.argmax(delta))
                jump, jump_joint = float(delta[j]), robot.joint_names[j]
            previous = warm = plan.q
        keyframes.append(Keyframe(index, waypoint, plan, jump, jump_joint,
                                  jump is None or jump <= scenario.max_joint_jump))
    return ScenarioRun(scenario, avoidance, tuple(keyframes))
