"""One stability sample of the simulation: the readings of a window of physics steps and the
numbers worked out from them (see :mod:`~snake_head_sim.core.simulation`, which records the windows while
stepping and decodes them here in one batch). No ROS; world frame, metres, ns.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from snake_head_planner.judge import stability
from snake_head_planner.judge.clearance import segment_distances
from snake_head_planner.judge.zmp import momenta, zmp_from_momentum_rates
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray
from snake_head_sim.core.contact_hull import hull_ccw
from snake_head_sim.core.physics import LinkMotion, SnakeWorld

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
    (``clearance.segment_distances``: ``segment_clearances``' ds) for link end points (L + 1, 3),
    centres (S, 3), radii (S,)."""
    spheres = np.column_stack((np.asarray(centres, dtype=float).reshape(-1, 3), np.asarray(radii, dtype=float)))
    return segment_distances(chain_points[:-1], chain_points[1:], spheres, envelope_radius, tolerance)


@dataclass
class Window:
    """pybullet's readings of one stability window (worked out by :func:`finish_window`).

    The contacts of every step are kept as three flat arrays of doubles (ground x, y of each
    contact point, m, and its normal force, N, in pybullet's order, step after step), not as
    pybullet's tuples: 40 steps of ~30 contacts are ~35,000 tuples, which made the cyclic
    garbage collector run every few steps and traverse them all (a step's contact reading
    cost 114 us on average kept as tuples, 72 us decoded at once; bench/sim_rtf.py). numpy
    reads the arrays without a copy when the window is worked out.
    """

    t0_ns: int
    start: tuple  # read_links(velocities=True) at the window start
    contact_x: array = field(default_factory=lambda: array("d"))
    contact_y: array = field(default_factory=lambda: array("d"))
    contact_force: array = field(default_factory=lambda: array("d"))
    t1_ns: int = 0
    end: tuple | None = None  # read_links(velocities=True) at its end

    def add_contacts(self, raw: tuple) -> None:
        """Record one step's ``SnakeWorld.read_contacts()`` (field 6: the point on the ground, 9: the normal force)."""
        xs, ys, fs = self.contact_x, self.contact_y, self.contact_force
        for c in raw:
            p = c[6]
            xs.append(p[0])
            ys.append(p[1])
            fs.append(c[9])


def finish_window(robot: Robot, world: SnakeWorld, inertias: FloatArray, window: Window, gravity: float,
                  support_polygon: Callable[[FloatArray], FloatArray], start: LinkMotion | None = None
                  ) -> tuple[StabilitySample, LinkMotion]:
    """The stability sample of one closed window (module docstring): ZMP from the momentum
    rates over the window (Eqs. 29-42), CoM, their margins to ``support_polygon(frames)`` at
    the window's end, and the contact forces' centre of pressure; and the window's end decoded
    (the next window's ``start`` when it begins at the same reading: ``window.start`` decoded
    already, frames or not)."""
    if start is None:
        start = world.link_motion_from(window.start, frames=False)
    end = world.link_motion_from(window.end)
    p_lin, p_ang = momenta(  # Eqs. 29-33 at both ends in one batched call
        robot.link_masses, inertias,
        np.stack((start.state.com, end.state.com)), np.stack((start.state.rotation, end.state.rotation)),
        np.stack((start.velocity, end.velocity)), np.stack((start.omega, end.omega)), compiled=True,
    )
    rate = np.concatenate((p_lin[1] - p_lin[0], p_ang[1] - p_ang[0])) / ((window.t1_ns - window.t0_ns) / NS_PER_S)
    masses = robot.link_masses
    com = 0.5 * (masses @ start.state.com + masses @ end.state.com) / robot.total_mass
    zmp = zmp_from_momentum_rates(
        robot.total_mass, com, rate[:3], rate[3:], g=gravity, p_z=robot.ground_z
    )
    polygon = support_polygon(end.frames)
    margins = stability.signed_margin(polygon, np.stack((zmp, com[:2])), compiled=True)
    zmp_margin, com_margin = (float(m) for m in margins)
    points = np.column_stack((np.frombuffer(window.contact_x), np.frombuffer(window.contact_y)))
    forces = np.frombuffer(window.contact_force)
    contact_polygon = hull_ccw(points)
    if forces.sum() > 0.0 and contact_polygon.shape[0] > 0:
        cop = forces @ points / forces.sum()
        cop_margin = float(stability.signed_margin(contact_polygon, cop, compiled=True))
    else:
        cop, cop_margin = np.full(2, np.nan), float("nan")
    sample = StabilitySample(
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
    return sample, end
