"""The simulation loop without ROS: physics, trajectory tracking, stability and obstacle outputs.

:class:`Simulation` owns a :class:`~snake_head_sim.core.physics.SnakeWorld`, steps it at a fixed rate with the PD +
gravity-compensation controller of :mod:`~snake_head_sim.core.control` tracking a :class:`~snake_head_planner.motion.reference.TrajectoryReference`,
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
agree up to friction moments and round-off whatever the contact jitter of single steps. The
node's window is the whole period between samples (config/sim.yaml ``stability_window: 0``):
each sample is the mean over its 40 ms. The contact solver rings for 1-4 steps when a link's
contacts change, the ZMP of one step 20-30 mm off (the CoP with it); a 2-step snapshot every
40 steps reported such a step at full size whenever it landed on one (bench/sim_zmp.py). While
stepping, a window only keeps pybullet's raw readings; :meth:`Simulation.stability_samples`
works the numbers out afterwards, in one batch.

Sim time is kept in integer nanoseconds (``step_ns`` per step) so it never drifts from the
step count. The node (:mod:`~snake_head_sim.node.sim_node`) and the bench drive this class; it never sleeps.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.judge import stability, zmp
from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.model.kinematics import chain_points_from_frames, link_centres, link_frames
from snake_head_planner.model.reasons import ReasonCode, Refusal
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray
from snake_head_planner.motion.reference import (
    JointReference,
    TrajectoryReference,
    peaks_kernel_ready,
    validated_reference,
)
from snake_head_sim.core import contact_hull, control
from snake_head_sim.core.physics import JointStates, LinkMotion, SnakeWorld
from snake_head_sim.core.sim_config import SimParams
from snake_head_sim.core.stability_window import NS_PER_S, StabilitySample, Window, envelope_distances, finish_window
from snake_head_sim.core.watchdog import SANE_EVERY, Watchdog

_POLYGON_MOVE_TOL = 1e-4  # m, ground points moving less than this keep the cached support polygon
# m, spheres farther than this from every link centre (beyond the robot's length, so the chain
# cannot reach them before the next cull) are left out of the physics; distances still count them
_CULL_MARGIN = 0.25
_RECULL_MOVE = 0.1  # m, the base moving this far since the last cull culls again
INTEGRAL_SHARE = 0.3  # of the effort limit: the most torque the integral action may add per joint
# s, the integral action forgets with this time constant (a leaky integrator, static gain
# 1 + INTEGRAL_LEAK_S / T_i over the PD's): an error the ground's friction holds (the resting
# base's yaw joints) cannot wind the integral up to its cap and pre-stress the base against that
# friction, which a later motion then slides (bench/demo_replay.py)
INTEGRAL_LEAK_S = 2.0
_EVENT_MEMORY = 1000  # trajectory events kept for a reader that drains them late (the node: every tick)
_TRIPS_BEFORE_REST = 3  # watchdog trips on consecutive steps before the reset is to the rest pose
ACCEPTED, REFUSED, EXECUTED, ABORTED = "accepted", "refused", "executed", "aborted"


@dataclass(frozen=True)
class TrajectoryEvent:
    """What the simulation did with a trajectory, named by its header stamp (ns); the fields of
    ``snake_head_msgs_py.execution_event.ExecutionEvent``, which the node sends.

    ``event``: accepted, refused, executed or aborted; ``stamp_ns``: sim time of the event;
    ``start_ns``/``end_ns`` (accepted): sim times the reference joins it and reaches its last
    point; ``late_s`` (accepted): s its first point lay in the past on arrival; ``code``
    (refused): the :class:`~snake_head_planner.model.reasons.ReasonCode` of the refusal."""

    event: str
    trajectory_stamp_ns: int
    stamp_ns: int
    message: str = ""
    start_ns: int = 0
    end_ns: int = 0
    late_s: float = 0.0
    code: str = ""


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
        self.acceptance = Acceptance(robot, max_obstacles=params.max_obstacles)
        if robot.limit_violation(q0).max() > self.acceptance.joint_limit_tol:
            raise ValueError(f"initial joint positions {np.round(q0, 4).tolist()} rad are outside the joint limits")
        base = robot.tail_frame if base_frame is None else np.asarray(base_frame, dtype=float)
        self.step_ns = int(round(params.world.time_step * NS_PER_S))
        if self.step_ns <= 0:
            raise ValueError(f"time_step must be >= 1 ns, got {params.world.time_step!r} s")
        self.world = SnakeWorld(robot, params.world, q0, base)
        contact_hull.warm()  # its compiled chain loaded now, not at the first window's end
        stability.margin_kernel_ready()  # and the windows' margins
        zmp.zmp_kernel_ready()  # and their momenta
        peaks_kernel_ready()  # and the trajectory gate's, not at the first trajectory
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
        self._trajectory_stamp_ns = 0  # header stamp of the trajectory followed
        self._events: deque[TrajectoryEvent] = deque(maxlen=_EVENT_MEMORY)
        self._reference = self._hold
        self._feedforward = np.zeros(robot.n_joints)
        self._integral = np.zeros(robot.n_joints)  # N m, the integral action's torque
        self._window: Window | None = None
        self._closed_windows: list[Window] = []
        self._last_window_end: tuple = (None, None)  # (raw links, LinkMotion) of the last finished window's end
        self.stability_errors: list[str] = []  # why windows of the last stability_samples() gave no sample
        self._stability: StabilitySample | None = None
        self._spheres: dict[int, tuple[FloatArray, float]] = {}
        self._cull_base = np.full(3, np.inf)  # link_1 position at the last cull
        self.watchdog = Watchdog(robot, q0, base)
        self._rest, self._initial_base = q0.copy(), base.copy()
        self._trips_in_a_row = 0  # watchdog trips with no passed check between them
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
    def following_ns(self) -> int | None:
        """Header stamp (ns) of the trajectory being followed; None while holding."""
        return None if self._trajectory is None else self._trajectory_stamp_ns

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
            ValueError: for a trajectory to reject (see :func:`~snake_head_planner.motion.reference.validated_reference`,
                or one that ends in the past); the active one then continues unchanged.

        Each call leaves a :class:`TrajectoryEvent` (accepted or refused, and aborted for the
        trajectory it replaces) for :meth:`drain_events`; a trajectory that arrived late (its
        first points past) is joined now (:mod:`~snake_head_planner.motion.reference`).
        """
        now, now_ns = self.time, self.time_ns
        origin = now if stamp_ns == 0 else stamp_ns / NS_PER_S
        # the reference at the time now, not the last step's (one step older): a trajectory whose
        # first point is due within the next step is joined from where the motion is
        current = self._reference_now()
        try:
            join, judged = validated_reference(
                self.robot.joint_names, names, times, positions, velocities, accelerations,
                limits=(self.robot.lower_limits, self.robot.upper_limits), limit_tol=self.acceptance.joint_limit_tol,
                origin=origin, now=now, rate_limits=(self.robot.velocity_limit, self.robot.acceleration_limit),
                start_state=current)
        except ValueError as exc:
            self._events.append(TrajectoryEvent(REFUSED, stamp_ns, now_ns,
                                                f"rejected joint trajectory, holding on: {exc}",
                                                code=getattr(exc, "code", ReasonCode.BAD_INPUT)))
            raise
        trajectory = judged if judged is not None else TrajectoryReference(
            now, origin, current, [self.robot.joint_index(n) for n in names], times, positions, velocities,
            accelerations, join_time=join)
        if self._trajectory is not None:
            self._events.append(TrajectoryEvent(ABORTED, self._trajectory_stamp_ns, now_ns,
                                                f"replaced by the trajectory stamped {stamp_ns / NS_PER_S:.3f} s"))
        self._trajectory, self._trajectory_stamp_ns = trajectory, stamp_ns
        first = origin + float(np.asarray(times, dtype=float)[0])
        text = (f"tracking {len(times)}-point trajectory of {len(names)} joints, degree {trajectory.degree}, "
                f"from t = {trajectory.start_time:.3f} s to {trajectory.end_time:.3f} s")
        late = 0.0
        if trajectory.join is not None:
            late = now - first
            text += (f", {late:.3f} s late: joined {trajectory.join[1]:.4f} rad off its own state now "
                     f"over {trajectory.join[0]:.2f} s")
        self._events.append(TrajectoryEvent(ACCEPTED, stamp_ns, now_ns, text, start_ns=round(max(first, now) * NS_PER_S),
                                            end_ns=round(trajectory.end_time * NS_PER_S), late_s=max(late, 0.0)))
        return trajectory

    def drain_events(self) -> list[TrajectoryEvent]:
        """The trajectory events since the last call, oldest first (at most the last 1,000)."""
        events = list(self._events)
        self._events.clear()
        return events

    def set_obstacles(self, spheres: Mapping[int, tuple[FloatArray, float]]) -> None:
        """Make the static sphere obstacles ``spheres``: id -> (centre (3,) m, radius m).

        A sphere that would be created inside the robot (its envelope, :meth:`.Acceptance.spheres_clear`)
        is refused with ValueError and nothing changes: the physics would fling the links out of it.
        """
        new = {int(k): (np.asarray(c, dtype=float), float(r)) for k, (c, r) in spheres.items()}
        if new:
            frames = self.world.link_motion(velocities=False).frames
            verdict = self.acceptance.spheres_clear(frames,
                                                    [{"id": k, "centre": c, "radius": r} for k, (c, r) in new.items()])
            if not verdict.ok:
                raise Refusal(verdict.code, verdict.message)
        self._spheres = new
        self._cull()

    def _cull(self) -> None:
        """Put only the spheres the robot could reach into the physics (``_CULL_MARGIN``)."""
        centres = link_centres(self.robot, self.world.link_motion(velocities=False).frames)
        self._cull_base = centres[0].copy()
        reach = float(self.robot.link_lengths.sum()) + _CULL_MARGIN
        near = {}
        for k, (c, r) in self._spheres.items():
            if np.linalg.norm(centres - c, axis=1).min() - r < reach:
                near[k] = (c, r)
        self.world.set_spheres(near)

    @property
    def physical_sphere_ids(self) -> tuple[int, ...]:
        """Ids of the spheres in the physics (the others are too far to matter)."""
        return self.world.sphere_ids

    # ---- stepping -----------------------------------------------------------------------
    def reference(self) -> JointReference:
        """The joint reference (rad, rad/s, rad/s^2) the controller tracked in the last step."""
        return self._reference

    def _reference_now(self) -> JointReference:
        """The reference at the sim time now (the last step's is one step older)."""
        return self._reference if self._trajectory is None else self._trajectory.sample(self.time)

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
                self._events.append(TrajectoryEvent(EXECUTED, self._trajectory_stamp_ns, self.time_ns,
                                                    "reached the last point"))
        js = self.world.joint_states()
        if not self._watchdog(js):
            js = self.world.joint_states()
        if self._steps % params.model_period == 0:
            self.gains = self._gains(js.positions)
            if params.gravity_compensation:
                self._feedforward = self._gravity_feedforward()
        ref = self._reference
        if params.pd_integral_time > 0.0:
            cap = INTEGRAL_SHARE * self.robot.effort_limit
            step = self.gains.kp @ (ref.positions - js.positions) * (params.world.time_step / params.pd_integral_time)
            keep = 1.0 - params.world.time_step / INTEGRAL_LEAK_S
            self._integral = np.clip(self._integral * keep + step, -cap, cap)
        torques = control.pd_torques(
            self.gains, js.positions, js.velocities, ref.positions, ref.velocities, self._feedforward + self._integral
        )
        self.world.step(torques)
        self._steps += 1
        self._stability_bookkeeping()

    # ---- watchdog -----------------------------------------------------------------------
    def _watchdog(self, js: JointStates) -> bool:
        """Check the state before a step (:mod:`~snake_head_sim.core.watchdog`); on a fault reset to the last sane
        state and return False."""
        dog = self.watchdog
        reason = dog.joint_fault(js.positions, js.velocities)
        if not reason and self._steps % self.params.model_period == 0:
            frame = self.world.base_frame()
            reason = dog.base_fault(frame, self.world.base_velocity()[0])
            if not reason and self._steps % SANE_EVERY == 0:
                dog.passed(js.positions, frame)
                if self._spheres and np.linalg.norm(frame[:3, 3] - self._cull_base) > _RECULL_MOVE:
                    self._cull()
        if not reason:
            self._trips_in_a_row = 0
            return True
        self._trips_in_a_row += 1
        rest = self._trips_in_a_row > _TRIPS_BEFORE_REST
        taken_out = self._reset_to_sane(rest)
        if rest:
            reason += f"; {self._trips_in_a_row} trips in a row: reset to the rest pose"
        if taken_out:
            reason += (f"; sphere(s) {', '.join(map(str, taken_out))} overlapping the reset robot "
                       "taken out of the world")
        dog.tripped(self.time_ns, reason)
        return False

    def _reset_to_sane(self, rest: bool = False) -> list[int]:
        """Reset (not hold): a flung or NaN state cannot be held (the PD would push with its
        full effort toward a reference the links are metres or radians away from), so the
        robot is put back at rest in the last sane state (``rest``: in the rest pose at that
        base, when resets to the sane state keep tripping) and holds it; the trajectory is
        dropped and the stability window spanning the jump discarded.

        A sphere the reset robot overlaps is taken out of the world and its id returned: the
        contact solver would push the links out of it at once, trip the watchdog again and
        reset into the same overlap on every step. The next obstacle message is judged as
        any other (:meth:`set_obstacles`)."""
        q, base = self.watchdog.sane
        if rest:
            q = self._rest.copy()
            self.watchdog.passed(q, base)
        return self._reset(q, base, "the physics watchdog reset the robot")

    def reset(self) -> list[int]:
        """Put the robot back where it started (its initial joint angles and base pose), at rest,
        holding there: the running trajectory is aborted ("reset by request"), the spheres the
        robot would then overlap leave the world (their ids are returned), sim time goes on."""
        q, base = self._rest.copy(), self._initial_base.copy()
        self.watchdog.passed(q, base)
        return self._reset(q, base, "reset by request")

    def hold(self, why: str) -> None:
        """Stop where the robot is: the running trajectory is aborted (``why``) and the reference
        angles of this instant held at rest (the JTC holds on a cancel or a path tolerance fault;
        the reference, not the measured angles, so that the resting links' tracking offsets are
        not taken as the new target and the robot does not creep)."""
        zero = np.zeros(self.robot.n_joints)
        self._hold = self._reference = JointReference(self._reference_now().positions.copy(), zero, zero.copy())
        if self._trajectory is not None:
            self._events.append(TrajectoryEvent(ABORTED, self._trajectory_stamp_ns, self.time_ns, why))
        self._trajectory = None

    def _reset(self, q: FloatArray, base: FloatArray, why: str) -> list[int]:
        self.world.reset(q, base)
        taken_out = self._overlapping_spheres()
        if taken_out:
            for k in taken_out:
                del self._spheres[k]
            self._cull()
        zero = np.zeros(self.robot.n_joints)
        self._hold = self._reference = JointReference(q.copy(), zero, zero.copy())
        if self._trajectory is not None:
            self._events.append(TrajectoryEvent(ABORTED, self._trajectory_stamp_ns, self.time_ns, why))
        self._trajectory = None
        self._window = None
        self._integral = zero.copy()
        self.gains = self._gains(q)
        return taken_out

    def _overlapping_spheres(self) -> list[int]:
        """Ids of the spheres that overlap a link envelope of the robot as it is now."""
        if not self._spheres:
            return []
        frames = self.world.link_motion(velocities=False).frames
        ids = list(self._spheres)
        spheres = np.array([[*self._spheres[k][0], self._spheres[k][1]] for k in ids])
        ds = self.acceptance.obstacle_clearances(frames, spheres)
        return [ids[k] for k in np.flatnonzero(ds.min(axis=1) <= 0.0)]

    def _gains(self, q: FloatArray) -> control.Gains:
        inertia = control.joint_space_inertia(self.world.mass_matrix(q))
        p = self.params
        return control.pd_gains(inertia, p.pd_frequency, p.pd_damping_ratio, p.pd_min_stiffness,
                                self.robot.effort_limit)

    def _gravity_feedforward(self) -> FloatArray:
        """Gravity torques of :mod:`~snake_head_sim.core.control` for the *reference* configuration.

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
        A window without a ZMP (a free fall: M g + dP_z/dt ~ 0) gives no sample; why is in
        :attr:`stability_errors` until the next call, and the other windows still count.
        """
        windows, self._closed_windows = self._closed_windows, []
        samples, self.stability_errors = [], []
        for window in windows:
            try:
                samples.append(self._finish_window(window))
            except ValueError as exc:
                self.stability_errors.append(str(exc))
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

    def _start_window(self, links: tuple | None = None) -> None:
        """Open a window now; ``links``: this step's ``read_links(velocities=True)`` if read already."""
        start = self.world.read_links(velocities=True) if links is None else links
        self._window = Window(t0_ns=self.time_ns, start=start)
        self._window_end = self._steps + self.params.stability_window
        self._next_window = self._steps + self.params.stability_period

    def _stability_bookkeeping(self) -> None:
        """Record the window's raw readings; queue it when it ends (every stability_period)."""
        window, end = self._window, None
        if window is not None:
            window.add_contacts(self.world.read_contacts())
            if self._steps == self._window_end:
                window.t1_ns = self.time_ns
                window.end = end = self.world.read_links(velocities=True)
                self._closed_windows.append(window)
                self._window = None
        if self._steps == self._next_window:
            # the node's windows span the whole period: the next one starts from the same
            # reading (one pybullet read and one decode a window fewer, _finish_window)
            self._start_window(end)

    def _finish_window(self, window: Window) -> StabilitySample:
        # a window that starts where the previous one ended (the node's: stability_window 0)
        # has its start decoded already, as that window's end
        last_raw, last_motion = self._last_window_end
        start = last_motion if window.start is last_raw else None
        sample, end = finish_window(self.robot, self.world, self._inertias, window, self.params.world.gravity,
                                    self._support_polygon, start=start)
        self._last_window_end = (window.end, end)
        return sample
