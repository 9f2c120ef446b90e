"""The simulation loop without ROS: physics, trajectory tracking, stability and obstacle outputs.

:class:`Simulation` owns a :class:`~.physics.SnakeWorld`, steps it at a fixed rate with the PD +
gravity-compensation controller of :mod:`.control` tracking a :class:`~.trajectory.TrajectoryReference`,
and, when asked to, measures stability over short windows of steps:

* the ZMP by the paper's momentum formulation (Eqs. 29-42): the linear and angular momentum of
  the links (Eqs. 29-33, from the simulator's link velocities, which replace the recursion of
  Eqs. 27-28) at both ends of a window of ``stability_window`` steps, their rates by the
  difference over the window, then Eqs. 41-42 with the centre of mass at the window's middle
  and the ZMP plane at the ground surface (p_z = robot.ground_z, where the contact forces act;
  the paper's p_z = 0 differs by 0.0215 m x dP_x/dt / (M g), nothing for a slow raise);
* independently, the centre of pressure of the ground contact forces (pybullet's normal forces)
  averaged over the same steps, and the hull of the contact points.

Over one window the momentum difference equals the impulse of the external forces, so the two
agree up to friction moments and round-off whatever the contact jitter of single steps. While
stepping, a window only keeps pybullet's raw readings; :meth:`Simulation.stability_samples`
works the numbers out afterwards, in one batch.

Sim time is kept in integer nanoseconds (``step_ns`` per step) so it never drifts from the
step count. The node (:mod:`.sim_node`) and the bench drive this class; it never sleeps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from snake_head_planner import stability
from snake_head_planner.acceptance import Acceptance
from snake_head_planner.clearance import segment_clearances
from snake_head_planner.discretization import rest_joint_positions
from snake_head_planner.kinematics import chain_points_from_frames, link_centres, link_frames
from snake_head_planner.robot import Robot
from snake_head_planner.types import FloatArray

from . import control
from .contact_hull import hull_ccw
from .pacer import StepPacer  # noqa: F401 - the node paces a Simulation with it
from .physics import JointStates, LinkMotion, SnakeWorld, WorldParams, contacts_from
from .trajectory import JointReference, TrajectoryReference, validate_points

NS_PER_S = 1_000_000_000
_POLYGON_MOVE_TOL = 1e-4  # m, ground points moving less than this keep the cached support polygon


@dataclass(frozen=True)
class SimParams:
    """Settings of :class:`Simulation`; defaults in config/sim.yaml (see :mod:`.params`).

    Attributes:
        world: physics settings.
        pd_frequency: Hz, natural frequency of every joint's PD loop.
        pd_damping_ratio: damping ratio of the PD loops.
        pd_min_stiffness: N m/rad, diagonal floor of the PD stiffness (see :func:`.control.pd_gains`).
        gravity_compensation: add the model/ground gravity torques of :mod:`.control`.
        contact_band: m, height above the ground below which a box corner counts as support.
        model_period: steps between updates of the gravity feedforward and the PD gain
            matrices (>= 1).
        stability_period: steps between stability samples (0: none).
        stability_window: steps over which one stability sample is measured (>= 1).
    """

    world: WorldParams
    pd_frequency: float
    pd_damping_ratio: float
    pd_min_stiffness: float
    gravity_compensation: bool
    contact_band: float
    model_period: int
    stability_period: int
    stability_window: int

    def __post_init__(self) -> None:
        if self.model_period < 1:
            raise ValueError(f"model_period must be >= 1 step, got {self.model_period}")
        if not 1 <= self.stability_window or (self.stability_period and self.stability_window > self.stability_period):
            raise ValueError(
                f"stability_window must be in 1..stability_period, got {self.stability_window} "
                f"with period {self.stability_period}"
            )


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
class _Window:
    """Raw pybullet readings of one stability window (decoded by Simulation._finish_window)."""

    t0_ns: int
    start: tuple  # read_links(velocities=True) at the window start
    contacts: list = field(default_factory=list)  # read_contacts() of every step inside it
    t1_ns: int = 0
    end: tuple | None = None  # read_links(velocities=True) at its end


class Simulation:
    """Physics + controller + outputs, stepped explicitly.

    Args:
        robot: the model.
        params: :class:`SimParams`.
        q0: (16,) initial joint angles, rad (default: the rest configuration).
        base_frame: (4, 4) initial pose of link_1 (default: ``robot.tail_frame``).

    Trajectories and sphere placements are judged by :attr:`acceptance` (the planner's
    tolerances: joint limits, l_t, the sphere-inside-the-robot test).
    """

    def __init__(
        self, robot: Robot, params: SimParams, q0: FloatArray | None = None, base_frame: FloatArray | None = None
    ) -> None:
        self.robot = robot
        self.params = params
        q0 = rest_joint_positions(robot) if q0 is None else np.asarray(q0, dtype=float)
        if q0.shape != (robot.n_joints,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"initial joint positions must be {robot.n_joints} finite angles (rad), got {q0.tolist()}")
        self.acceptance = Acceptance(robot)
        if robot.limit_violation(q0).max() > self.acceptance.joint_limit_tol:
            raise ValueError(f"initial joint positions {np.round(q0, 4).tolist()} rad are outside the joint limits")
        base = robot.tail_frame if base_frame is None else np.asarray(base_frame, dtype=float)
        self.step_ns = int(round(params.world.time_step * NS_PER_S))
        if self.step_ns <= 0:
            raise ValueError(f"time_step must be >= 1 ns, got {params.world.time_step!r} s")
        self.world = SnakeWorld(robot, params.world, q0, base)
        self._steps = 0
        self._corners = control.box_corners(robot)
        self._inertias = robot.link_inertias  # a property that builds the array: build it once
        try:
            self.gains = self._gains(q0)
        except Exception:
            self.world.close()
            raise
        zero = np.zeros(robot.n_joints)
        self._hold = JointReference(q0.copy(), zero, zero)
        self._trajectory: TrajectoryReference | None = None
        self._reference = self._hold
        self._feedforward = np.zeros(robot.n_joints)
        self._window: _Window | None = None
        self._closed_windows: list[_Window] = []
        self._stability: StabilitySample | None = None
        self._spheres: dict[int, tuple[FloatArray, float]] = {}
        self._polygon_points: FloatArray | None = None
        self._polygon = np.zeros((0, 2))
        # The first window ends at step stability_period, later ones every period after it.
        period = params.stability_period
        self._window_end = 0
        self._next_window = period - params.stability_window if period else -1
        if self._next_window == 0:
            self._start_window()

    # ---- lifecycle ----------------------------------------------------------------------
    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release the physics client (idempotent)."""
        self.world.close()

    # ---- time ---------------------------------------------------------------------------
    @property
    def steps(self) -> int:
        return self._steps

    @property
    def time_ns(self) -> int:
        """Sim time, ns (steps x step_ns)."""
        return self._steps * self.step_ns

    @property
    def time(self) -> float:
        """Sim time, s."""
        return self.time_ns / NS_PER_S

    # ---- commands -----------------------------------------------------------------------
    def accept_trajectory(
        self,
        names: Sequence[str],
        times: FloatArray,
        positions: FloatArray,
        velocities: FloatArray | None = None,
        accelerations: FloatArray | None = None,
        stamp_ns: int = 0,
    ) -> TrajectoryReference:
        """Replace the active trajectory, from the current reference, now.

        Args:
            names: (J,) joints; the others hold their current reference.
            times: (N,) s from ``stamp_ns`` (0: from now).
            positions: (N, J) rad; velocities, accelerations: (N, J) or None.

        Raises:
            ValueError: for a trajectory to reject (see :func:`~.trajectory.validate_points`,
                or one that ends in the past); the active one then continues unchanged.
        """
        now = self.time
        origin = now if stamp_ns == 0 else stamp_ns / NS_PER_S
        validate_points(self.robot.joint_names, names, times, positions, velocities, accelerations,
                        limits=(self.robot.lower_limits, self.robot.upper_limits),
                        limit_tol=self.acceptance.joint_limit_tol, origin=origin, now=now)
        index = [self.robot.joint_index(n) for n in names]
        trajectory = TrajectoryReference(
            now, origin, self._reference, index, times, positions, velocities, accelerations
        )
        self._trajectory = trajectory
        return trajectory

    def set_obstacles(self, spheres: Mapping[int, tuple[FloatArray, float]]) -> None:
        """Make the static sphere obstacles ``spheres``: id -> (centre (3,) m, radius m).

        A sphere that would be created inside the robot (its envelope, :meth:`.Acceptance.spheres_clear`)
        is refused with ValueError and nothing changes: the physics would fling the links out of it.
        """
        new = {int(k): (np.asarray(c, dtype=float), float(r)) for k, (c, r) in spheres.items()}
        if new:
            frames = self.world.link_motion_from(self.world.read_links(velocities=False)).frames
            verdict = self.acceptance.spheres_clear(frames, [{"id": k, "centre": c, "radius": r} for k, (c, r) in new.items()])
            if not verdict.ok:
                raise ValueError(verdict.message)
        self._spheres = new
        self.world.set_spheres(self._spheres)

    # ---- stepping -----------------------------------------------------------------------
    def reference(self) -> JointReference:
        """The joint reference (rad, rad/s, rad/s^2) the controller tracked in the last step."""
        return self._reference

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps (controller, physics, stability bookkeeping)."""
        for _ in range(n):
            self._step_once()

    def _step_once(self) -> None:
        params = self.params
        t = self.time
        if self._trajectory is not None:
            self._reference = self._trajectory.sample(t)
            if t >= self._trajectory.end_time:
                self._hold = self._reference
                self._trajectory = None
        js = self.world.joint_states()
        if self._steps % params.model_period == 0:
            self.gains = self._gains(js.positions)
            if params.gravity_compensation:
                self._feedforward = self._gravity_feedforward()
        ref = self._reference
        torques = control.pd_torques(
            self.gains, js.positions, js.velocities, ref.positions, ref.velocities, self._feedforward
        )
        self.world.step(torques)
        self._steps += 1
        self._stability_bookkeeping()

    def _gains(self, q: FloatArray) -> control.Gains:
        inertia = control.joint_space_inertia(self.world.mass_matrix(q))
        p = self.params
        return control.pd_gains(inertia, p.pd_frequency, p.pd_damping_ratio, p.pd_min_stiffness, self.robot.effort_limit)

    def _gravity_feedforward(self) -> FloatArray:
        """Gravity torques of :mod:`.control` for the *reference* configuration.

        Evaluated on the reference, not the measured state: supports judged from measured
        heights would close a loop (a joint lifting a link makes the model call it
        unsupported, which adds torque that lifts it further). The reference chain is placed
        at the measured planar pose of link_1 (its heading and ground position; height and
        tilt of the nominal flat base), so a base that slides or turns keeps its moment arms.
        """
        frame = self.world.base_frame()
        heading = np.arctan2(frame[1, 0], frame[0, 0])
        c, s = np.cos(heading), np.sin(heading)
        base = np.eye(4)
        base[:3, :3] = ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
        base[:2, 3] = frame[:2, 3]
        base[2, 3] = self.robot.tail_frame[2, 3]
        frames = link_frames(self.robot, self._reference.positions, base)
        state = control.LinkState(link_centres(self.robot, frames), frames[:, :3, :3])
        return control.gravity_torques(
            self.robot, state, self._corners, self.params.contact_band, self.params.world.gravity
        )

    # ---- outputs ------------------------------------------------------------------------
    def joint_states(self) -> JointStates:
        """Joint positions rad, velocities rad/s and applied efforts N m, now."""
        return self.world.joint_states()

    def link_motion(self) -> LinkMotion:
        """Link poses and velocities now."""
        return self.world.link_motion(velocities=True)

    def stability(self) -> StabilitySample | None:
        """The newest stability sample (None before the first window ends)."""
        self.stability_samples()
        return self._stability

    def stability_samples(self) -> list[StabilitySample]:
        """The stability samples of the windows that ended since the last call, oldest first.

        Windows only record pybullet's raw readings while stepping; the numbers are worked
        out here, so that a caller stepping many times between outputs (the node at a high
        real-time factor) does the numpy work in one batch instead of between physics steps.
        """
        samples = [self._finish_window(w) for w in self._closed_windows]
        self._closed_windows = []
        if samples:
            self._stability = samples[-1]
        return samples

    def link_snapshot(self) -> tuple:
        """pybullet's raw link poses now, for :meth:`min_obstacle_distance` later."""
        return self.world.read_links(velocities=False)

    def min_obstacle_distance(self, snapshot: tuple | None = None) -> float | None:
        """min over links and spheres of Algorithm 1's ds, m (None without obstacles).

        Args:
            snapshot: from :meth:`link_snapshot` (the links at that step); default now.
        """
        if not self._spheres:
            return None
        raw = self.world.read_links(velocities=False) if snapshot is None else snapshot
        frames = self.world.link_motion_from(raw).frames
        centres = np.array([c for c, _ in self._spheres.values()])
        radii = np.array([r for _, r in self._spheres.values()])
        ds = envelope_distances(
            chain_points_from_frames(self.robot, frames), centres, radii,
            self.robot.envelope_radius, self.acceptance.tolerance_length,
        )
        return float(ds.min())

    def _support_polygon(self, frames: FloatArray) -> FloatArray:
        """The core's support polygon (Eq. 25, widened by upper joints still on the ground);
        recomputed only when the set of ground points or one of them has moved."""
        points = chain_points_from_frames(self.robot, frames)
        ground = points[stability.ground_contact_mask(self.robot, points), :2]
        cached = self._polygon_points
        if cached is None or cached.shape != ground.shape or np.abs(ground - cached).max() > _POLYGON_MOVE_TOL:
            self._polygon_points = ground
            self._polygon = stability.support_polygon(self.robot, points)
        return self._polygon

    def _start_window(self) -> None:
        self._window = _Window(t0_ns=self.time_ns, start=self.world.read_links(velocities=True))
        self._window_end = self._steps + self.params.stability_window
        self._next_window = self._steps + self.params.stability_period

    def _stability_bookkeeping(self) -> None:
        """Record the window's raw readings; queue it when it ends (every stability_period)."""
        window = self._window
        if window is not None:
            window.contacts.append(self.world.read_contacts())
            if self._steps == self._window_end:
                window.t1_ns = self.time_ns
                window.end = self.world.read_links(velocities=True)
                self._closed_windows.append(window)
                self._window = None
        if self._steps == self._next_window:
            self._start_window()

    def _finish_window(self, window: _Window) -> StabilitySample:
        robot, world = self.robot, self.world
        start = world.link_motion_from(window.start, frames=False)
        end = world.link_motion_from(window.end)
        p_lin, p_ang = stability.momenta(  # Eqs. 29-33 at both ends in one batched call
            robot.link_masses, self._inertias,
            np.stack((start.state.com, end.state.com)), np.stack((start.state.rotation, end.state.rotation)),
            np.stack((start.velocity, end.velocity)), np.stack((start.omega, end.omega)),
        )
        rate = np.concatenate((p_lin[1] - p_lin[0], p_ang[1] - p_ang[0])) / ((window.t1_ns - window.t0_ns) / NS_PER_S)
        masses = robot.link_masses
        com = 0.5 * (masses @ start.state.com + masses @ end.state.com) / robot.total_mass
        zmp = stability.zmp_from_momentum_rates(
            robot.total_mass, com, rate[:3], rate[3:], g=self.params.world.gravity, p_z=robot.ground_z
        )
        polygon = self._support_polygon(end.frames)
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
