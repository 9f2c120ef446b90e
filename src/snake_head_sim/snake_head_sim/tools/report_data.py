"""What ``snake-head report`` reads from a bag and recomputes from it (no live nodes, no rclpy).

The bag is read by the suite's own bag reader (:mod:`.bag.reader`), so that the report sees the
messages ``bag-info`` and ``replay`` see (a truncated file up to its cut, damaged chunks
skipped, each said in :attr:`RunData.notes`); the messages are decoded with the independent
``rosbags`` CDR deserializer (Jazzy type store) and duck-typed into the ``snake_head_msgs_py``
decoders, which only read fields. Times: every series is on the sim clock (ns), taken from the
messages' own stamps; messages without a stamp (``Float64``, ``MarkerArray`` edits, trajectories
as received) get the sim time at their bag log time, interpolated from the joint states' (log
time, header stamp) pairs (identity when the bag has no joint states).

Recomputed from the recorded joint states, with the chain placed at the recorded base pose
(``/snake_head/base_pose``, link_1's measured frame, published with each joint state; the robot's
modelled tail frame for a joint state without one, e.g. a bag from an older sim):

* d_min per sphere: Algorithm 1's ``ds = |c − p| − r − R − l_t`` of the link envelope
  (``clearance.link_clearances``), min over links;
* the commanded joint reference: the recorded ``JointTrajectory`` messages sampled exactly as the
  sim samples them (:class:`~snake_head_planner.motion.reference.TrajectoryReference`, each accepted at
  its receive time, starting from the reference then in force);
* the head tip path: forward kinematics (``kinematics.chain_points``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from snake_head_msgs_py import topics
from snake_head_msgs_py.geometry import base_pose_from_msg
from snake_head_msgs_py.joint_state import joint_state_from_msg
from snake_head_msgs_py.joint_trajectory import joint_trajectory_from_msg
from snake_head_msgs_py.obstacles import apply_obstacle_markers
from snake_head_msgs_py.stability_report import StabilityReport, stability_from_msg
from snake_head_planner.judge.clearance import link_clearances, sphere_array, to_spheres
from snake_head_planner.model.kinematics import chain_points_from_frames, link_frames
from snake_head_planner.model.reasons import in_words
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import JOINT_LIMIT_TOL, TOLERANCE_LENGTH
from snake_head_planner.motion.reference import JointReference, TrajectoryReference, validate_points

NS_PER_S = 1_000_000_000
# The topics the report reads, by role, as named in a bag recorded in the default namespace; a
# bag of nodes started in /robot1 has them under it (read_run's ``namespace``).
REPORT_TOPICS = {
    "joint_states": topics.JOINT_STATES,
    "joint_trajectory": topics.JOINT_TRAJECTORY,
    "stability": topics.STABILITY,
    "obstacles": topics.OBSTACLES,
    "min_obstacle_distance": topics.MIN_OBSTACLE_DISTANCE,
    "plan_status": topics.PLAN_STATUS,
}
# Read when present: without it the chain is placed at the modelled base pose.
BASE_POSE_TOPIC = topics.BASE_POSE
# Read when present: the trajectories the sim rejected (its gate judged them on arrival, which a
# bag's log times can only estimate), skipped in the commanded reference.
SIM_STATUS_TOPIC = topics.SIM_STATUS
_LEVEL_NAMES = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


@dataclass
class RunData:
    """One recorded run, decoded. Times in ns on the sim clock, angles rad, lengths m.

    Attributes:
        counts: messages per topic in the bag (all topics).
        js_t: (N,) joint-state stamps; js_q: (N, J) positions in the robot's joint order.
        js_log: (N,) their bag log times.
        js_base: (N, 4, 4) link_1's frame at each joint state: the newest base pose stamped at
            or before it (the sim sends one with each joint state; the last joint state of a bag
            may have lost its pair), the modelled one before the first; base_measured: how many
            joint states had a base pose of their own stamp.
        rejected: header stamps (ns) of the trajectories the sim said it rejected (``sim_status``).
        trajectories: (sim receive time ns, decoded trajectory) in bag order.
        stability: decoded stability reports in stamp order.
        spheres: the last obstacle set of the bag, as core spheres.
        sim_dmin_t, sim_dmin: (K,) the sim's own min obstacle distance and its sim times.
        statuses: plan statuses as dicts (goal, level, message, values).
        skipped: messages that failed to decode, per topic (bad input is counted, not fatal);
        first_error: the first decode error of each such topic.
        notes: what the bag reader could not read (an incomplete file, damaged chunks).
        report_topics: the names the report topics have in this bag (its namespace's).
    """

    counts: dict[str, int]
    js_t: np.ndarray
    js_q: np.ndarray
    js_log: np.ndarray
    js_base: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    base_measured: int = 0
    rejected: set = field(default_factory=set)
    trajectories: list = field(default_factory=list)
    stability: list[StabilityReport] = field(default_factory=list)
    spheres: tuple = ()
    sim_dmin_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sim_dmin: np.ndarray = field(default_factory=lambda: np.zeros(0))
    statuses: list[dict] = field(default_factory=list)
    skipped: dict[str, int] = field(default_factory=dict)
    first_error: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    report_topics: tuple[str, ...] = tuple(REPORT_TOPICS.values())

    @property
    def missing(self) -> list[str]:
        """Report topics that have no message in the bag."""
        return [t for t in self.report_topics if not self.counts.get(t)]

    def sim_time(self, log_ns: np.ndarray | int) -> np.ndarray:
        """Sim time (ns) at bag log times ``log_ns`` (interpolated from the joint states)."""
        if self.js_t.size < 2:
            return np.asarray(log_ns, dtype=float)
        return np.interp(np.asarray(log_ns, dtype=float), self.js_log, self.js_t)


def _ts(stamp) -> int:
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def _plan_status(msg) -> dict:
    values = {}
    for kv in msg.values:
        try:
            values[kv.key] = float(kv.value)
        except ValueError:
            values[kv.key] = kv.value
    level = msg.level if isinstance(msg.level, int) else int.from_bytes(bytes(msg.level), "little")
    return {"goal": msg.hardware_id, "level": _LEVEL_NAMES.get(level, str(level)), "message": msg.message,
            "values": values}


def _base_at(bases: dict[int, np.ndarray], stamps: list[int], modelled: np.ndarray) -> np.ndarray:
    """(N, 4, 4) the newest of ``bases`` (stamp ns -> frame) at or before each stamp; ``modelled`` before any."""
    if not bases:
        return np.broadcast_to(modelled, (len(stamps), 4, 4)).copy()
    keys = np.array(sorted(bases), dtype=np.int64)
    frames = np.concatenate(([modelled], [bases[k] for k in keys]))
    return frames[np.searchsorted(keys, np.asarray(stamps, dtype=np.int64), side="right")]


def read_run(path: str | Path, robot: Robot, namespace: str = "/") -> RunData:
    """Decode the report topics of the rosbag2 bag (directory, or a bare ``.mcap``) at ``path``,
    recorded from nodes in ``namespace`` (``/robot1``: ``/robot1/joint_states``, ...).

    Raises:
        ValueError: the bag cannot be opened or read, or a bad ``namespace`` (one line).
    """
    from rosbags.serde import SerdeError
    from rosbags.typesys import Stores, TypesysError, get_typestore

    from snake_head_sim.bag.reader import READ_ERRORS, iter_messages, open_bag

    store = get_typestore(Stores.ROS2_JAZZY)
    name = {role: topics.in_namespace(t, namespace) for role, t in
            {**REPORT_TOPICS, "base_pose": BASE_POSE_TOPIC, "sim_status": SIM_STATUS_TOPIC}.items()}
    wanted = set(name.values())
    counts: dict[str, int] = {}
    skipped: dict[str, int] = {}
    first_error: dict[str, str] = {}
    js: list[tuple[int, int, np.ndarray]] = []
    raw_trajectories, reports, dmin, statuses = [], [], [], []
    bases: dict[int, np.ndarray] = {}  # stamp ns -> link_1 frame
    rejected: set[int] = set()  # header stamps (ns) of the trajectories the sim rejected
    obstacles: dict = {}
    try:
        bag = open_bag(path)
    except ValueError as exc:
        raise ValueError(f"cannot read bag {path}: {exc}") from None
    try:
        counts = {t.name: t.message_count for t in bag.metadata.topics}
        present = sorted(wanted & {name for name, n in counts.items() if n})
        for m in iter_messages(bag, present) if present else ():
            topic, log_ns = m.topic, m.log_time_ns
            try:
                msg = store.deserialize_cdr(m.data, m.type)
                if topic == name["joint_states"]:
                    q, _ = joint_state_from_msg(msg, robot.joint_names)
                    js.append((_ts(msg.header.stamp), log_ns, q))
                elif topic == name["joint_trajectory"]:
                    raw_trajectories.append((log_ns, joint_trajectory_from_msg(msg)))
                elif topic == name["stability"]:
                    reports.append(stability_from_msg(msg))
                elif topic == name["obstacles"]:
                    obstacles = apply_obstacle_markers(obstacles, msg, None)
                elif topic == name["min_obstacle_distance"]:
                    dmin.append((log_ns, float(msg.data)))
                elif topic == name["plan_status"]:
                    statuses.append(_plan_status(msg))
                elif topic == name["base_pose"]:
                    bases[_ts(msg.header.stamp)] = base_pose_from_msg(msg)
                elif topic == name["sim_status"]:
                    values = {kv.key: kv.value for kv in msg.values}  # snake_head_msgs_py.execution_event's layout
                    if values.get("event") == "refused":
                        rejected.add(int(values["trajectory_stamp_ns"]))
            except (ValueError, KeyError, TypeError, AttributeError, IndexError, SerdeError,
                    TypesysError) as exc:  # a bad message is counted, not fatal
                skipped[topic] = skipped.get(topic, 0) + 1
                first_error.setdefault(topic, in_words(exc))
    except READ_ERRORS as exc:  # a chunk that cannot be read after all (the file changed under us)
        raise ValueError(f"cannot read bag {path}: {in_words(exc)}") from None
    js.sort(key=lambda e: e[0])
    js_base = _base_at(bases, [e[0] for e in js], robot.tail_frame)
    run = RunData(
        counts=counts,
        js_t=np.array([e[0] for e in js], dtype=np.int64),
        js_q=np.array([e[2] for e in js], dtype=float).reshape(-1, robot.n_joints),
        js_log=np.array([e[1] for e in js], dtype=np.int64),
        js_base=js_base,
        base_measured=sum(e[0] in bases for e in js),
        stability=sorted(reports, key=lambda r: r.stamp_ns),
        spheres=to_spheres(sorted(obstacles.values(), key=lambda s: s.id)),
        statuses=statuses,
        skipped=skipped,
        first_error=first_error,
        notes=list(bag.notes),
        report_topics=tuple(name[role] for role in REPORT_TOPICS),
    )
    run.trajectories = [(int(run.sim_time(log)), data) for log, data in raw_trajectories]
    run.rejected = rejected
    if dmin:
        run.sim_dmin_t = run.sim_time(np.array([d[0] for d in dmin]))
        run.sim_dmin = np.array([d[1] for d in dmin])
    return run


def clearances(robot: Robot, q: np.ndarray, spheres, tolerance: float = TOLERANCE_LENGTH,
               base: np.ndarray | None = None) -> np.ndarray:
    """(N, M, L) link-envelope clearances ds (m, < 0: overlap) of joint states ``q`` (N, J) to the
    spheres, Algorithm 1 (``clearance.link_clearances``), link_1 at ``base`` ((N, 4, 4); None:
    the modelled tail frame)."""
    spheres = sphere_array(spheres)
    if q.shape[0] == 0 or spheres.shape[0] == 0:
        return np.zeros((q.shape[0], spheres.shape[0], robot.n_links))
    return link_clearances(robot, link_frames(robot, q, base), spheres, tolerance).ds


def chain_points(robot: Robot, q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
    """(N, 18, 3) tail, joints and head tip of joint states ``q`` (N, J), m, link_1 at ``base``."""
    return chain_points_from_frames(robot, link_frames(robot, q, base))


def commanded_positions(run: RunData, robot: Robot) -> np.ndarray:
    """(N, J) joint reference (rad) at the joint-state stamps, as the sim samples its trajectories.

    Before the first trajectory the sim holds its initial pose (the first joint state). A
    trajectory replaces the active one at its receive time, starting from the reference then in
    force (:class:`~snake_head_planner.motion.reference.TrajectoryReference`, the JTC's sampling); one
    the sim's gate (:func:`~snake_head_planner.motion.reference.validate_points`, the same arguments)
    rejects — ends in the past, unknown joints, out of limits, a jump beyond the rate limits
    from the reference in force — is skipped as the sim skips it, and a late one is joined over
    the join time the gate picks, as the sim joins it.
    """
    n = run.js_t.size
    out = np.empty((n, robot.n_joints))
    if n == 0:
        return out
    zero = np.zeros(robot.n_joints)
    hold = JointReference(run.js_q[0].copy(), zero, zero)
    active: TrajectoryReference | None = None
    events = sorted(run.trajectories, key=lambda e: e[0])
    k = 0
    times_s = run.js_t / NS_PER_S
    for i, t in enumerate(times_s):
        while k < len(events) and events[k][0] / NS_PER_S <= t:
            now, data = events[k][0] / NS_PER_S, events[k][1]
            if data.stamp_ns in run.rejected:  # the sim said so: it held on
                k += 1
                continue
            start = hold if active is None else active.sample(now)
            origin = now if data.stamp_ns == 0 else data.stamp_ns / NS_PER_S
            try:
                join = validate_points(robot.joint_names, data.joint_names, data.times_s, data.positions,
                                       data.velocities, data.accelerations, limits=(robot.lower_limits,
                                                                                    robot.upper_limits),
                                       limit_tol=JOINT_LIMIT_TOL, origin=origin, now=now,
                                       rate_limits=(robot.velocity_limit, robot.acceleration_limit),
                                       start_state=start)
                index = [robot.joint_index(name) for name in data.joint_names]
                active = TrajectoryReference(now, origin, start, index, data.times_s, data.positions,
                                             data.velocities, data.accelerations, join_time=join)
            except ValueError:  # the sim's gate refuses it (too fast, out of limits, in the past): it held on
                pass
            k += 1
        out[i] = (hold if active is None else active.sample(t)).positions
    return out


def first_command_index(run: RunData) -> int:
    """Index of the first joint state at or after the first trajectory's receive time (N if none)."""
    if not run.trajectories:
        return run.js_t.size
    first = min(t for t, _ in run.trajectories)
    return int(np.searchsorted(run.js_t, first, side="left"))
