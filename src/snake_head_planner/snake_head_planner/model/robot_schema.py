"""The schema of ``config/robot.yaml``: every key, its type, its allowed range and why.

:func:`check_robot_document` validates a parsed robot file as a whole before anything is built
from it (the planner, the URDF the sim hands to pybullet, the stability model), so that a bad
file is refused once, at load, in one line naming the key, the value and the rule, e.g.::

    robot.module_mass = -0.2: must be a number in [0.001, 100] kg

It returns the document's values as plain Python numbers, lists and strings. Unknown keys are
refused too: a misspelt key would otherwise leave its default or fail later as a missing one.

Bounds (closed unless written open) and their reasons:

- ``modules`` in [2, 1000]: the chain has ``modules + 1`` links (tail and head links are half
  modules), needs a base link and an upper part of two links; 1,000 bounds the per-link arrays
  and the self-distance pairs (~0.5 M) any node computes each cycle.
- lengths (``module_length``, every ``link_lengths`` entry) in [0.001, 10] m, the section's
  sides in [0.001, 1] m: far above the planner's 1e-9 m arc-length tolerance and pybullet's
  collision margin, far below anything whose squares lose precision; Table I's module is 0.0865 m.
- ``module_mass`` in [0.001, 100] kg: pybullet needs positive masses (a negative one fails
  inside its URDF loader); 100 kg is 500 x Table I's 0.2 kg.
- ``joint_limit_deg`` in (0, 180] deg: a revolute joint's symmetric limit.
- ``joint_effort_limit`` in (0, 1000] N m: the sim clips its torques at it (Table I's robot needs
  up to 4.2 N m).
- ``joint_velocity_limit`` in (0, 20] rad/s and ``joint_acceleration_limit`` in (0, 500] rad/s^2:
  the planner's own parameter ranges for these limits (it can plan no faster); at the sim's 1 kHz
  step 20 rad/s is 0.02 rad a step.
- ``link_envelope_radius`` in [half the section's larger side, 1] m: the avoidance cylinder
  around a link axis (Sec. 4.2) must reach the link box's faces, or a sphere could touch a link
  that the clearance reports as clear (a negative radius let a sphere sit inside link_1).
- ``base.central_angle`` in (0, 2 pi] rad: the base arc's angle (Eq. 7, r = l / theta); beyond a
  full turn the base lies on itself.
- ``ground.surface_z`` in [-1, 0] m: the ground is at or below the base centre line (z = 0).
- ``ground.friction`` in (0, 10]: the Coulomb coefficient between a link and the ground, the
  one value the planner's slip check (:mod:`~snake_head_planner.judge.friction`) and the sim's
  contacts use; without friction (or with a negative one) nothing holds
  the base, and beyond 10 no real floor.
- ``rest_joint_positions``: null, or one angle per joint within the joint limit.
- every other number (positions, headings, axes) finite; axes not zero.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

MAX_MODULES = 1000
LENGTH_RANGE = (1e-3, 10.0)  # m, module and link lengths
SECTION_RANGE = (1e-3, 1.0)  # m, box cross-section sides
MASS_RANGE = (1e-3, 100.0)  # kg, one module
JOINT_LIMIT_DEG_MAX = 180.0  # deg
EFFORT_LIMIT_MAX = 1000.0  # N m
VELOCITY_LIMIT_MAX = 20.0  # rad/s, the planner's joint_velocity_limit range
ACCELERATION_LIMIT_MAX = 500.0  # rad/s^2, the planner's joint_acceleration_limit range
ENVELOPE_RADIUS_MAX = 1.0  # m
GROUND_Z_RANGE = (-1.0, 0.0)  # m
FRICTION_MAX = 10.0  # 1, link-ground Coulomb coefficient (rubber on concrete is ~1)
JOINT_TYPES = ("pitch", "yaw")
MASS_MODELS = ("linear_density",)
DEFAULT_ACCELERATION_LIMIT = 30.0  # rad/s^2, when robot.yaml omits joint_acceleration_limit

_ROBOT_KEYS = {
    "name", "modules", "module_mass", "module_length", "module_section", "link_lengths", "mass_model",
    "base_links", "joint_limit_deg", "joint_effort_limit", "joint_velocity_limit", "joint_acceleration_limit",
    "joint_types", "axes", "link_envelope_radius",
}
_OPTIONAL_ROBOT_KEYS = {"name", "mass_model", "joint_acceleration_limit"}
_BASE_KEYS = {"tail_position", "tail_link_heading_deg", "turn", "central_angle"}
_GROUND_KEYS = {"surface_z", "friction"}
_TOP_KEYS = {"robot", "base", "ground", "rest_joint_positions"}


def _fmt(x: float) -> str:
    return f"{x:g}"


def _interval(low: float, high: float, low_open: bool, high_open: bool, unit: str) -> str:
    text = f"{'(' if low_open else '['}{_fmt(low)}, {_fmt(high)}{')' if high_open else ']'}"
    return f"{text} {unit}" if unit else text


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def number(value: object, key: str, low: float = -math.inf, high: float = math.inf, unit: str = "",
           low_open: bool = False, high_open: bool = False) -> float:
    """``value`` as a float if it is a finite number in the interval; ValueError naming ``key``."""
    if math.isinf(low) and math.isinf(high):
        rule = f"must be a finite number{' (' + unit + ')' if unit else ''}"
    else:
        rule = f"must be a number in {_interval(low, high, low_open, high_open, unit)}"
    if not _is_number(value) or not math.isfinite(float(value)):  # type: ignore[arg-type]
        raise ValueError(f"{key} = {value!r:.60}: {rule}")
    x = float(value)  # type: ignore[arg-type]
    if x < low or x > high or (low_open and x == low) or (high_open and x == high):
        raise ValueError(f"{key} = {value!r}: {rule}")
    return x


def integer(value: object, key: str, low: int, high: int, why: str = "") -> int:
    """``value`` as an int in [low, high]; ValueError naming ``key``."""
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise ValueError(f"{key} = {value!r:.60}: must be an integer in [{low}, {high}]{why}")
    return int(value)


def numbers(value: object, key: str, n: int, what: str, **bounds) -> list[float]:
    """``value`` as ``n`` floats each passing :func:`number`; ValueError naming ``key``."""
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"{key} = {value!r:.60}: must be a list of {n} {what}")
    if len(value) != n:
        raise ValueError(f"{key} has {len(value)} entries: must have {n} ({what})")
    return [number(v, f"{key}[{i}]", **bounds) for i, v in enumerate(value)]


def _section(doc: Mapping, name: str, known: set[str], optional: set[str] = frozenset()) -> Mapping:
    section = doc.get(name)
    if not isinstance(section, Mapping):
        raise ValueError(f"{name}: must be a mapping of {', '.join(sorted(known))}, got {section!r:.60}")
    unknown = sorted(str(k) for k in section if k not in known)
    if unknown:
        raise ValueError(f"{name}.{unknown[0]}: unknown key (known: {', '.join(sorted(known))})")
    missing = sorted(known - optional - set(section))
    if missing:
        raise ValueError(f"{name}.{missing[0]}: missing key")
    return section


def _choice(value: object, key: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ValueError(f"{key} = {value!r:.60}: must be one of {', '.join(choices)}")
    return str(value)


def check_robot_document(doc: object) -> dict:
    """The values of a parsed robot file, validated as a whole (module docstring).

    Returns ``{"robot": {...}, "base": {...}, "ground": {...}, "rest_joint_positions": list | None}``
    with every number a float (counts ints) and ``link_lengths`` of ``modules + 1`` entries.

    Raises:
        ValueError: one line naming the first bad key, its value and the rule.
    """
    if not isinstance(doc, Mapping):
        raise ValueError(f"expected a mapping with keys {', '.join(sorted(_TOP_KEYS))}, got {doc!r:.60}")
    unknown = sorted(str(k) for k in doc if k not in _TOP_KEYS)
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown top-level key (known: {', '.join(sorted(_TOP_KEYS))})")
    r = _section(doc, "robot", _ROBOT_KEYS, _OPTIONAL_ROBOT_KEYS)
    base = _section(doc, "base", _BASE_KEYS)
    ground = _section(doc, "ground", _GROUND_KEYS)

    name = r.get("name", "snake_head")
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"robot.name = {name!r:.60}: must be a non-empty string")
    modules = integer(r["modules"], "robot.modules", 2, MAX_MODULES,
                      " (the chain needs a base link and an upper part of two links)")
    n_links = modules + 1
    out_r: dict = {"name": name, "modules": modules}
    out_r["module_mass"] = number(r["module_mass"], "robot.module_mass", *MASS_RANGE, unit="kg")
    out_r["module_length"] = number(r["module_length"], "robot.module_length", *LENGTH_RANGE, unit="m")
    out_r["module_section"] = numbers(r["module_section"], "robot.module_section", 2,
                                      "width along y and height along z, m", low=SECTION_RANGE[0],
                                      high=SECTION_RANGE[1], unit="m")
    out_r["link_lengths"] = numbers(r["link_lengths"], "robot.link_lengths", n_links,
                                    f"modules + 1 = {n_links} link lengths, tail .. head, m",
                                    low=LENGTH_RANGE[0], high=LENGTH_RANGE[1], unit="m")
    out_r["mass_model"] = _choice(r.get("mass_model", MASS_MODELS[0]), "robot.mass_model", MASS_MODELS)
    out_r["base_links"] = integer(r["base_links"], "robot.base_links", 1, n_links - 2,
                                  f" (links 1..base_links form the base, at least two of the {n_links} are above it)")
    out_r["joint_limit_deg"] = number(r["joint_limit_deg"], "robot.joint_limit_deg", 0.0, JOINT_LIMIT_DEG_MAX,
                                      unit="deg", low_open=True)
    out_r["joint_effort_limit"] = number(r["joint_effort_limit"], "robot.joint_effort_limit", 0.0,
                                         EFFORT_LIMIT_MAX, unit="N m", low_open=True)
    out_r["joint_velocity_limit"] = number(r["joint_velocity_limit"], "robot.joint_velocity_limit", 0.0,
                                           VELOCITY_LIMIT_MAX, unit="rad/s", low_open=True)
    out_r["joint_acceleration_limit"] = number(
        r.get("joint_acceleration_limit", DEFAULT_ACCELERATION_LIMIT), "robot.joint_acceleration_limit", 0.0,
        ACCELERATION_LIMIT_MAX, unit="rad/s^2", low_open=True)
    types = r["joint_types"]
    if not isinstance(types, (list, tuple)) or not 1 <= len(types) <= n_links - 1:
        raise ValueError(f"robot.joint_types = {types!r:.60}: must be a list of 1..{n_links - 1} of "
                         f"{', '.join(JOINT_TYPES)} (repeated along the chain)")
    out_r["joint_types"] = [_choice(t, f"robot.joint_types[{i}]", JOINT_TYPES) for i, t in enumerate(types)]
    axes = r["axes"]
    if not isinstance(axes, Mapping):
        raise ValueError(f"robot.axes = {axes!r:.60}: must map each joint type to an axis [x, y, z]")
    out_r["axes"] = {}
    for t in sorted(set(out_r["joint_types"])):
        if t not in axes:
            raise ValueError(f"robot.axes.{t}: missing key (the axis of the {t} joints)")
        axis = numbers(axes[t], f"robot.axes.{t}", 3, "x, y, z in the parent link frame")
        if math.hypot(*axis) < 1e-9:
            raise ValueError(f"robot.axes.{t} = {axis!r}: must not be the zero vector")
        out_r["axes"][t] = axis
    half_side = max(out_r["module_section"]) / 2.0
    out_r["link_envelope_radius"] = number(r["link_envelope_radius"], "robot.link_envelope_radius", half_side,
                                           ENVELOPE_RADIUS_MAX, unit="m (at least half the section's larger side)")

    out_b = {
        "tail_position": numbers(base["tail_position"], "base.tail_position", 3, "x, y, z in m"),
        "tail_link_heading_deg": number(base["tail_link_heading_deg"], "base.tail_link_heading_deg", unit="deg"),
        "turn": _choice(base["turn"], "base.turn", ("left", "right")),
        "central_angle": number(base["central_angle"], "base.central_angle", 0.0, 2.0 * math.pi, unit="rad",
                                low_open=True),
    }
    out_g = {"surface_z": number(ground["surface_z"], "ground.surface_z", *GROUND_Z_RANGE, unit="m"),
             "friction": number(ground["friction"], "ground.friction", 0.0, FRICTION_MAX, low_open=True)}
    rest = doc.get("rest_joint_positions")
    if rest is not None:
        limit = math.radians(out_r["joint_limit_deg"])
        rest = numbers(rest, "rest_joint_positions", n_links - 1, "one angle per joint, rad, or null",
                       low=-limit, high=limit, unit="rad (the joint limit)")
    return {"robot": out_r, "base": out_b, "ground": out_g, "rest_joint_positions": rest}
