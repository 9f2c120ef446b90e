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
    tolerance_length: 0.0001   # m, l_t of Algorithm 1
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

from .avoidance import TOLERANCE_LENGTH, Sphere, base_chain_points, check_obstacles, to_spheres
from .backbone import PlanningError
from .config import read_yaml_file
from .plan import Plan, PlanOptions, plan_head_pose
from .robot import Robot
from .types import FloatArray

DEFAULT_MAX_JOINT_JUMP = 0.35  # rad (20°): keyframes a few centimetres apart move joints far less
_SCENARIO_KEYS = {"name", "description", "robot", "tolerance_length", "max_joint_jump", "base_points", "spheres",
                  "waypoints"}
BASE_POINT_TOL = 0.01  # m, SPEC §2: the default base reproduces the paper's base points within 1 cm
_WAYPOINT_KEYS = {"name", "position", "tangent"}
_TANGENT_MIN_NORM = 1e-9
_PLOT_TOP = 0.03  # m, top of the d_min plot's axis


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
    tolerance: float = TOLERANCE_LENGTH  # m, l_t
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


def load_spheres(path: str | Path) -> tuple[Sphere, ...]:
    """Spheres of a YAML file: a list of ``{id, centre, radius}`` or a mapping with ``spheres:``
    (a scenario file). ValueError with a one-line reason for a malformed file."""
    path = Path(path)
    doc = read_yaml_file(path, "obstacle file")
    if isinstance(doc, Mapping):
        if "spheres" not in doc:
            raise ValueError(f"{path}: expected a list of spheres or a mapping with 'spheres'")
        doc = doc["spheres"]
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
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not (
            math.isfinite(tolerance) and tolerance >= 0.0):
        raise ValueError(f"tolerance_length must be a non-negative length (m), got {tolerance!r}")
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
        tolerance=float(tolerance),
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
            check_obstacles(robot, scenario.spheres, np.array(waypoint.position), scenario.tolerance)
        except PlanningError as exc:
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
    avoidance_options = dataclasses.replace(base.avoidance, tolerance=scenario.tolerance)
    base = dataclasses.replace(base, obstacles=scenario.spheres, avoid=avoidance, avoidance=avoidance_options)
    warm = base.initial_q
    previous = None
    keyframes = []
    for index, waypoint in enumerate(scenario.waypoints):
        plan = plan_head_pose(robot, waypoint.position, waypoint.tangent, dataclasses.replace(base, initial_q=warm))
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


def keyframe_to_dict(keyframe: Keyframe) -> dict:
    """The per-keyframe numbers of ``snake-head scenario --json``."""
    plan = keyframe.plan
    disc, val, av = plan.discretization, plan.validity, plan.avoidance
    return {
        "index": keyframe.index,
        "name": keyframe.waypoint.name,
        "position": list(keyframe.waypoint.position),
        "tangent": list(keyframe.waypoint.tangent),
        "status": plan.status,
        "reason": plan.reason,
        "reason_code": plan.reason_code,
        "min_obstacle_distance": keyframe.d_min,
        "degree": keyframe.degree,
        "avoidance_iterations": keyframe.iterations,
        "discretizations": None if av is None else av.rounds + av.estimates,
        "discretization_error": None if disc is None else disc.error,
        "stability_margin": None if val is None else float(val.stability.margin),
        "valid": None if val is None else bool(val.valid),
        "joint_jump": keyframe.joint_jump,
        "joint_jump_joint": keyframe.jump_joint,
        "joint_positions": None if plan.q is None else plan.q.tolist(),
        "control_points": None if plan.backbone is None else plan.backbone.control_points.tolist(),
        "planning_ms": plan.planning_ms,
    }


def run_to_dict(run: ScenarioRun) -> dict:
    """The JSON object of ``snake-head scenario --json``."""
    d_min = run.d_min
    return {
        "scenario": run.scenario.name,
        "avoidance": run.avoidance,
        "ok": run.ok,
        "spheres": [{"id": s.id, "centre": list(s.centre), "radius": s.radius} for s in run.scenario.spheres],
        "tolerance_length": run.scenario.tolerance,
        "max_joint_jump_allowed": run.scenario.max_joint_jump,
        "max_joint_jump": run.max_joint_jump,
        "min_obstacle_distance": None if np.all(np.isnan(d_min)) else float(np.nanmin(d_min)),
        "failures": run.failures(),
        "keyframes": [keyframe_to_dict(k) for k in run.keyframes],
    }


def format_run(run: ScenarioRun) -> str:
    """A per-keyframe table: d_min, degree, moves, E_nm, stability margin, joint jump."""
    mode = "with avoidance" if run.avoidance else "without avoidance"
    lines = [f"scenario {run.scenario.name!r} {mode}: {len(run.keyframes)} keyframes, "
             f"{len(run.scenario.spheres)} spheres",
             f"{'#':>3} {'name':<8} {'status':<14} {'d_min mm':>9} {'degree':>6} {'moves':>5} {'E_nm':>8} "
             f"{'margin mm':>9} {'jump deg':>8} {'ms':>6}"]
    for k in run.keyframes:
        plan = k.plan
        val, disc = plan.validity, plan.discretization
        status = "ok" if k.ok else (plan.reason_code or "joint_jump")
        lines.append(
            f"{k.index:>3} {k.waypoint.name:<8} {status:<14} "
            f"{_num(k.d_min, 1e3, '.2f'):>9} {_num(k.degree, 1, 'd'):>6} {k.iterations:>5} "
            f"{_num(None if disc is None else disc.error, 1, '.5f'):>8} "
            f"{_num(None if val is None else val.stability.margin, 1e3, '.1f'):>9} "
            f"{_num(None if k.joint_jump is None else math.degrees(k.joint_jump), 1, '.1f'):>8} {plan.planning_ms:>6.0f}")
    d_min = run.d_min
    jump = run.max_joint_jump
    lines.append(f"d_min over the run: {_num(None if np.all(np.isnan(d_min)) else float(np.nanmin(d_min)), 1e3, '.2f')} mm; "
                 f"largest joint jump: {_num(None if jump is None else math.degrees(jump), 1, '.1f')} deg "
                 f"(bound {math.degrees(run.scenario.max_joint_jump):.1f} deg)")
    return "\n".join(lines)


def _num(value, scale: float, fmt: str) -> str:
    return "-" if value is None else format(value * scale if scale != 1 else value, fmt)


def plot_runs(with_avoidance: ScenarioRun, without_avoidance: ScenarioRun, path: str | Path) -> None:
    """d_min per keyframe with and without avoidance (the offline Fig. 22) as a PNG.

    The y axis stops at _PLOT_TOP (the far keyframes of an approach would flatten the region
    around zero that matters); keyframes above it are marked at the top with their value.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [k.waypoint.name for k in with_avoidance.keyframes]
    x = np.arange(len(names))
    on = with_avoidance.d_min * 1e3
    off = without_avoidance.d_min * 1e3
    low = min(-2.0, float(np.nanmin(np.concatenate((on, off)))) * 1.15)
    top = _PLOT_TOP * 1e3
    fig, ax = plt.subplots(figsize=(max(6.4, 0.3 * len(names) + 2.5), 4.2), dpi=120)
    ax.axhspan(low, 0.0, color="#d62728", alpha=0.07, lw=0)
    ax.axhline(0.0, color="#d62728", lw=1.0, ls="--", label="collision: $d_{min} \\leq 0$")
    ax.plot(x, np.minimum(off, top), "o-", color="#7f7f7f", ms=4, lw=1.4, label="without avoidance (quartic)")
    ax.plot(x, np.minimum(on, top), "s-", color="#1f77b4", ms=4, lw=1.8, label="with avoidance (degree elevation)")
    for k in with_avoidance.keyframes:
        if k.degree is not None and k.degree > 4 and k.d_min is not None:
            ax.annotate(f"deg {k.degree}", (k.index, min(k.d_min * 1e3, top)), textcoords="offset points",
                        xytext=(0, 7), ha="center", fontsize=7, color="#1f77b4")
    for i in np.flatnonzero(np.nan_to_num(on, nan=-np.inf) > top):
        ax.annotate(f"{on[i]:.0f}", (i, top), textcoords="offset points", xytext=(0, -12), ha="center",
                    fontsize=7, color="#555555")
    ax.set_ylim(low, top * 1.08)
    ax.set_xlim(-0.6, len(names) - 0.4)
    ax.set_xticks(x)
    ax.set_xticklabels(names, rotation=0 if len(names) <= 30 else 90, fontsize=8)
    ax.set_xlabel("keyframe (head waypoint)")
    ax.set_ylabel("$d_{min}$ (mm)")
    ax.set_title(f"{with_avoidance.scenario.name}: smallest link–sphere clearance $d_{{min}}$ per keyframe "
                 f"(axis cut at {top:.0f} mm)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
