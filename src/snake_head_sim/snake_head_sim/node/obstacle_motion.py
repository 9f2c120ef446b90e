"""Sphere obstacles that may move: the obstacle node's core (no ROS).

Obstacle file (YAML, metres and seconds, world frame): a scenario file (its ``spheres:``) or a
plain list of spheres, each ``{id, centre, radius}`` plus at most one motion::

    - {id: 1, centre: [0.1, 0.2, 0.3], radius: 0.05}                           # still
    - {id: 2, centre: [0.0, 0.3, 0.3], radius: 0.04, velocity: [0.0, -0.05, 0]}  # m/s, straight on
    - {id: 3, centre: [-0.2, 0.1, 0.4], radius: 0.05,
       waypoints: [[-0.2, 0.3, 0.4], [-0.1, 0.3, 0.4]], period: 6.0}            # closed loop, s per lap

A ``waypoints`` sphere runs round the closed polyline centre → waypoints → centre at constant
speed, one lap per ``period``; at t = 0 every sphere is at its ``centre``. A sphere that
overlaps the robot's base part (which lies fixed on the ground) anywhere on its loop, or at
its start when it has a velocity, is refused: no head motion can avoid it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from snake_head_planner.avoidance.elevation import Sphere, base_chain_points, chain_clearances, sphere_array
from snake_head_planner.model.robot import Robot
from snake_head_planner.studies.scenario import sphere_entries, spheres_from_list

_MOTION_KEYS = ("velocity", "waypoints", "period")
_LOOP_SAMPLES = 50  # points per loop segment at which the base overlap is checked


@dataclass(frozen=True)
class MovingSphere:
    """A sphere and its motion: ``velocity`` (3,) m/s, or a closed ``loop`` (K, 3) m of centre
    and waypoints run once per ``period`` s; neither = still."""

    sphere: Sphere
    velocity: tuple[float, float, float] | None = None
    loop: tuple[tuple[float, float, float], ...] = ()
    period: float = 0.0

    @property
    def moves(self) -> bool:
        return (self.velocity is not None and any(self.velocity)) or bool(self.loop)

    def centre_at(self, t: float) -> np.ndarray:
        """(3,) centre at ``t`` s after the start, m."""
        centre = np.array(self.sphere.centre)
        if self.velocity is not None:
            return centre + t * np.array(self.velocity)
        if not self.loop:
            return centre
        points = np.array(self.loop + (self.loop[0],))
        lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
        total = lengths.sum()
        if total == 0.0:
            return centre
        s = (t % self.period) / self.period * total
        k = min(int(np.searchsorted(np.cumsum(lengths), s, side="right")), len(lengths) - 1)
        s0 = lengths[:k].sum()
        frac = 0.0 if lengths[k] == 0.0 else (s - s0) / lengths[k]
        return points[k] + frac * (points[k + 1] - points[k])

    def at(self, t: float) -> Sphere:
        """The sphere where it is ``t`` s after the start."""
        return Sphere(tuple(self.centre_at(t)), self.sphere.radius, self.sphere.id)


def _vector3(value: object, what: str) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        arr = np.array([])
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _motion(entry: Mapping, sphere: Sphere, where: str) -> MovingSphere:
    has_velocity, has_waypoints = "velocity" in entry, "waypoints" in entry
    if has_velocity and has_waypoints:
        raise ValueError(f"{where}: give velocity or waypoints, not both")
    if "period" in entry and not has_waypoints:
        raise ValueError(f"{where}: period needs waypoints")
    if has_velocity:
        return MovingSphere(sphere, velocity=_vector3(entry["velocity"], f"{where} velocity"))
    if not has_waypoints:
        return MovingSphere(sphere)
    points = entry["waypoints"]
    if not isinstance(points, Sequence) or isinstance(points, str) or not points:
        raise ValueError(f"{where}: waypoints must be a non-empty list of [x, y, z], got {points!r}")
    loop = (sphere.centre, *(_vector3(p, f"{where} waypoints[{i}]") for i, p in enumerate(points)))
    period = entry.get("period")
    if isinstance(period, bool) or not isinstance(period, (int, float)) or not (math.isfinite(period) and period > 0):
        raise ValueError(f"{where}: waypoints need a period > 0 s, got {period!r}")
    return MovingSphere(sphere, loop=loop, period=float(period))


def obstacles_from_list(entries: object, where: str = "spheres") -> tuple[MovingSphere, ...]:
    """Moving spheres from a parsed list (module docstring); ValueError naming the entry."""
    if not isinstance(entries, list):
        raise ValueError(f"{where} must be a list of {{id, centre, radius}} entries, got {type(entries).__name__}")
    still = [{k: v for k, v in e.items() if k not in _MOTION_KEYS} if isinstance(e, Mapping) else e for e in entries]
    spheres = spheres_from_list(still, where)  # ids, centres, radii, unknown keys, duplicates
    return tuple(_motion(e, s, f"{where}[{i}] (sphere {s.id})") for i, (e, s) in enumerate(zip(entries, spheres)))


def check_clear_of_base(robot: Robot, obstacles: Sequence[MovingSphere]) -> None:
    """ValueError naming the first sphere that overlaps the base part's link envelope at its start
    or anywhere on its loop."""
    base = base_chain_points(robot)
    for ob in obstacles:
        times = [0.0]
        if ob.loop:
            times = list(np.linspace(0.0, ob.period, _LOOP_SAMPLES * len(ob.loop), endpoint=False))
        arr = sphere_array([ob.at(t) for t in times])
        ds = chain_clearances(robot, base, arr).ds[:, : robot.n_base_links]  # (times, links)
        k, j = np.unravel_index(int(np.argmin(ds)), ds.shape)
        if ds[k, j] < 0.0:
            when = f" at t = {times[k]:.2f} s of its loop" if ob.loop else ""
            raise ValueError(f"sphere {ob.sphere.id} overlaps the base part{when}: {-ds[k, j] * 1e3:.1f} mm inside "
                             f"the envelope of {robot.link_names[j]} (the base lies fixed on the ground)")


def load_obstacles(path: str | Path, robot: Robot) -> tuple[MovingSphere, ...]:
    """The moving spheres of an obstacle or scenario file, checked against the robot's base;
    one-line ValueError naming the file and the entry."""
    path = Path(path)
    doc = sphere_entries(path, f"obstacle file {path}")
    try:
        obstacles = obstacles_from_list(doc)
        check_clear_of_base(robot, obstacles)
    except ValueError as exc:
        raise ValueError(f"obstacle file {path}: {exc}") from None
    return obstacles


def spheres_at(obstacles: Sequence[MovingSphere], t: float) -> list[Sphere]:
    """Every sphere where it is ``t`` s after the start."""
    return [ob.at(t) for ob in obstacles]
