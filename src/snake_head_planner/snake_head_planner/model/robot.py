"""The robot of Table I, read from ``config/robot.yaml`` (the single source of truth).

Nothing else in the code base states a link length, a mass or a limit: the planner, the URDF
generator of the sim, the stability model and the tests all take a :class:`Robot`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from snake_head_planner.model.config import default_robot_file, read_yaml_file
from snake_head_planner.model.robot_schema import check_robot_document
from snake_head_planner.model.types import FloatArray


@dataclass(frozen=True)
class Robot:
    """A serial snake of ``n_links`` box links joined by single-axis revolute joints.

    All arrays are read-only. Lengths in metres, masses in kilograms, angles in radians.
    """

    name: str
    link_lengths: FloatArray  # (17,) m, link_1 (tail) .. link_17 (head)
    link_masses: FloatArray  # (17,) kg
    section: tuple[float, float]  # (width along y, height along z) of every link box, m
    n_base_links: int  # links 1..n_base_links form the base part
    joint_types: tuple[str, ...]  # (16,) "pitch" / "yaw"
    joint_axes: FloatArray  # (16, 3) unit axis of joint i in the frame of link i
    lower_limits: FloatArray  # (16,) rad
    upper_limits: FloatArray  # (16,) rad
    effort_limit: float  # N m, every joint
    velocity_limit: float  # rad/s, every joint
    envelope_radius: float  # m, avoidance cylinder around each link axis (Sec. 4.2)
    tail_position: FloatArray  # (3,) m, world position of the tail tip
    tail_heading: float  # rad, direction of link_1 from +x about +z
    turn_sign: float  # +1: base arc turns left (CCW seen from +z), -1: right
    base_central_angle: float  # rad, Eq. (7): pi
    ground_z: float  # m, ground surface height (the base centre line is at z = 0)
    friction: float  # 1, Coulomb coefficient between a link and the ground (planner and sim)
    rest_positions: FloatArray | None = field(default=None)  # (16,) rad or None = computed
    acceleration_limit: float = 30.0  # rad/s^2, every joint (robot.yaml joint_acceleration_limit)

    # ---- derived quantities -------------------------------------------------------------
    @property
    def n_links(self) -> int:
        return int(self.link_lengths.shape[0])

    @property
    def n_joints(self) -> int:
        return self.n_links - 1

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(f"joint_{i}" for i in range(1, self.n_joints + 1))

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(f"link_{i}" for i in range(1, self.n_links + 1))

    @property
    def total_length(self) -> float:
        return float(self.link_lengths.sum())

    @property
    def base_length(self) -> float:
        """Arc length of the base part, m (links 1..n_base_links, 0.646 m)."""
        return float(self.link_lengths[: self.n_base_links].sum())

    @property
    def upper_length(self) -> float:
        """Arc length of the upper part, m (links n_base_links+1..17, 0.738 m)."""
        return float(self.link_lengths[self.n_base_links :].sum())

    @property
    def total_mass(self) -> float:
        return float(self.link_masses.sum())

    @property
    def box_radius(self) -> float:
        """Radius of the cylinder (capsule) around each link box: half its section diagonal, m."""
        return 0.5 * math.hypot(*self.section)

    @property
    def joint_arclengths(self) -> FloatArray:
        """(18,) arc length s_i of the chain points: tail (0), joints 1..16, head tip."""
        return np.concatenate(([0.0], np.cumsum(self.link_lengths)))

    @property
    def link_inertias(self) -> FloatArray:
        """(17, 3, 3) inertia tensor of each uniform box link about its centre, link frame."""
        w, h = self.section
        lengths, m = self.link_lengths, self.link_masses
        out = np.zeros((self.n_links, 3, 3))
        out[:, 0, 0] = m * (w**2 + h**2) / 12.0
        out[:, 1, 1] = m * (lengths**2 + h**2) / 12.0
        out[:, 2, 2] = m * (lengths**2 + w**2) / 12.0
        return out

    @property
    def tail_rotation(self) -> FloatArray:
        """(3, 3) world rotation of the tail link frame: x along the heading, z up."""
        c, s = math.cos(self.tail_heading), math.sin(self.tail_heading)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    @property
    def tail_frame(self) -> FloatArray:
        """(4, 4) world pose of the tail link frame (origin at the tail tip)."""
        frame = np.eye(4)
        frame[:3, :3] = self.tail_rotation
        frame[:3, 3] = self.tail_position
        return frame

    def joint_index(self, name: str) -> int:
        """0-based index of a joint name; ValueError for an unknown one."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise ValueError(f"unknown joint name {name!r}; expected joint_1..joint_{self.n_joints}") from None

    def limit_violation(self, q: FloatArray) -> FloatArray:
        """(..., 16) rad by which each joint exceeds its limit (0 inside the limits)."""
        q = np.asarray(q, dtype=float)
        return np.maximum(q - self.upper_limits, 0.0) + np.maximum(self.lower_limits - q, 0.0)


def robot_from_dict(doc: object, where: str = "robot file") -> Robot:
    """Build a :class:`Robot` from the parsed YAML document, validated as a whole first
    (:func:`~snake_head_planner.model.robot_schema.check_robot_document`); one-line ValueError ``"<where>:
    <key> = <value>:
    <rule>"`` for a bad one, so a bad file never reaches the planner or pybullet."""
    try:
        v = check_robot_document(doc)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    r, base = v["robot"], v["base"]
    lengths = np.array(r["link_lengths"], dtype=float)
    n_joints = lengths.size - 1
    density = r["module_mass"] / r["module_length"]  # kg/m, mass_model linear_density
    pattern = r["joint_types"]
    types = tuple(pattern[i % len(pattern)] for i in range(n_joints))
    axes = np.array([r["axes"][t] for t in types], dtype=float)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    limit = math.radians(r["joint_limit_deg"])
    rest = v["rest_joint_positions"]
    robot = Robot(
        name=r["name"],
        link_lengths=lengths,
        link_masses=density * lengths,
        section=tuple(r["module_section"]),  # type: ignore[arg-type]
        n_base_links=r["base_links"],
        joint_types=types,
        joint_axes=axes,
        lower_limits=np.full(n_joints, -limit),
        upper_limits=np.full(n_joints, limit),
        effort_limit=r["joint_effort_limit"],
        velocity_limit=r["joint_velocity_limit"],
        acceleration_limit=r["joint_acceleration_limit"],
        envelope_radius=r["link_envelope_radius"],
        tail_position=np.array(base["tail_position"], dtype=float),
        tail_heading=math.radians(base["tail_link_heading_deg"]),
        turn_sign=1.0 if base["turn"] == "left" else -1.0,
        base_central_angle=base["central_angle"],
        ground_z=v["ground"]["surface_z"],
        friction=v["ground"]["friction"],
        rest_positions=None if rest is None else np.array(rest, dtype=float),
    )
    for arr in (robot.link_lengths, robot.link_masses, robot.joint_axes, robot.lower_limits,
                robot.upper_limits, robot.tail_position):
        arr.setflags(write=False)
    return robot


def load_robot(path: str | Path | None = None) -> Robot:
    """Read ``config/robot.yaml`` (or ``path``); one-line ValueError naming the file and the bad
    key for a file that cannot be read or breaks the schema (:mod:`~snake_head_planner.model.robot_schema`)."""
    path = Path(path) if path is not None else default_robot_file()
    return robot_from_dict(read_yaml_file(path, "robot file"), f"robot file {path}")
