"""One stability sample of the simulation: the readings of a window of physics steps and the
numbers worked out from them (see :mod:`~snake_head_sim.core.simulation`, which records the windows while
stepping and decodes them here in one batch). No ROS; world frame, metres, ns.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from snake_head_planner.judge import stability
from snake_head_planner.judge.clearance import segment_clearances
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray
from snake_head_sim.core.contact_hull import hull_ccw
from snake_head_sim.core.physics import SnakeWorld, contacts_from

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class StabilitySample:
    """One stability measurement (world frame, m); field meanings as StabilityReport's.

    Attributes:
        stamp_ns: sim time at the end of the window, ns.
        zmp: (2,) Eqs. 41-42. com: (2,) centre-of-mass ground projection.
        zmp_margin, com_margin: signed distances to ``support_polygon`` (> 0 inside).
        stable: both margins > 0 (the paper's criterion, Sec. 2.4).
        support_polygon: (K, 2) the core's support polygon, CCW: Eq. 25's base joints, widened
            by upper joints still lying on the ground.
        cop: (2,) centre of pressure of the contact forces (NaN without contact).
        cop_margin: signed distance of ``cop`` to ``contact_polygon`` (NaN without contact).
        contact_polygon: (M, 2) hull of the contact points, CCW.
    """

    stamp_ns: int
    zmp: FloatArray
    com: FloatArray
    zmp_margin: float
    com_margin: float
    stable: bool
    support_polygon: FloatArray
    cop: FloatArray
    cop_margin: float
    contact_polygon: FloatArray


def envelope_distances(
    chain_points: FloatArray, centres: FloatArray, radii: FloatArray, envelope_radius: float, tolerance: float
) -> FloatArray:
    """Algorithm 1's ds(i, j) = |c_i - p(i, j)| - r_i - R - l_t for every sphere i and link j:
    (S, L) m (< 0: the envelope overlaps the sphere), the planner's own computation
    (``avoidance.segment_clearances``) for link end points (L + 1, 3), centres (S, 3), radii (S,)."""
    spheres = np.column_stack((np.asarray(centres, dtype=float).reshape(-1, 3), np.asarray(radii, dtype=float)))
    return segment_clearances(chain_points[:-1], chain_points[1:], spheres, envelope_radius, tolerance).ds


@dataclass
class Window:
    """Raw pybullet readings of one stability window (decoded by Simulation._finish_window)."""

    t0_ns: int
    start: tuple  # read_links(velocities=True) at the window start
    contacts: list = field(default_factory=list)  # read_contacts() of every step inside it
    t1_ns: int = 0
    end: tuple | None = None  # read_links(velocities=True) at its end



def finish_window(robot: Robot, world: SnakeWorld, inertias: FloatArray, window: Window, gravity: float,
                  support_polygon: Callable[[FloatArray], FloatArray]) -> StabilitySample:
    """The stability sample of one closed window (module docstring): ZMP from the momentum
    rates over the window (Eqs. 29-42), CoM, their margins to ``support_polygon(frames)`` at
    the window's end, and the contact forces' centre of pressure."""
    start = world.link_motion_from(window.start, frames=False)
    end = world.link_motion_from(window.end)
    p_lin, p_ang = stability.momenta(  # Eqs. 29-33 at both ends in one batched call
        robot.link_masses, inertias,
        np.stack((start.state.com, end.state.com)), np.stack((start.state.rotation, end.state.rotation)),
        np.stack((start.velocity, end.velocity)), np.stack((start.omega, end.omega)),
    )
    rate = np.concatenate((p_lin[1] - p_lin[0], p_ang[1] - p_ang[0])) / ((window.t1_ns - window.t0_ns) / NS_PER_S)
    masses = robot.link_masses
    com = 0.5 * (masses @ start.state.com + masses @ end.state.com) / robot.total_mass
    zmp = stability.zmp_from_momentum_rates(
        robot.total_mass, com, rate[:3], rate[3:], g=gravity, p_z=robot.ground_z
    )
    polygon = support_polygon(end.frames)
    zmp_margin, com_margin = (float(m) for m in stability.signed_margin(polygon, np.stack((zmp, com[:2]))))
    contacts = [contacts_from(raw) for raw in window.contacts]
    points = np.concatenate([c.points for c in contacts])
    forces = np.concatenate([c.forces for c in contacts])
    contact_polygon = hull_ccw(points[:, :2])
    if forces.sum() > 0.0 and contact_polygon.shape[0] > 0:
        cop = forces @ points[:, :2] / forces.sum()
        cop_margin = float(stability.signed_margin(contact_polygon, cop))
    else:
        cop, cop_margin = np.full(2, np.nan), float("nan")
    return StabilitySample(
        stamp_ns=window.t1_ns,
        zmp=zmp,
        com=com[:2].copy(),
        zmp_margin=zmp_margin,
        com_margin=com_margin,
        stable=zmp_margin > 0.0 and com_margin > 0.0,
        support_polygon=polygon,
        cop=cop,
        cop_margin=cop_margin,
        contact_polygon=contact_polygon,
    )
