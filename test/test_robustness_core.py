"""The faults of doc/faults.md without ROS: the planner's state and goal policies, the sim's rate gate, physics
watchdog and sphere culling, the sphere cap, and the one contact model's tolerances."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pybullet
import pytest

from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.judge.stability import held_contact_heights, support_margins
from snake_head_planner.model import tolerances
from snake_head_planner.model.kinematics import chain_points, link_frames
from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.motion import trajectory as tj
from snake_head_planner.motion.reference import JointReference, TrajectoryReference, validate_points
from snake_head_planner.node.goal_policy import CommitPolicy
from snake_head_planner.node.robot_state import RobotStateMonitor, StateSample, clip_measured, splice_or_measured
from snake_head_sim.core.simulation import Simulation
from snake_head_sim.node.sim_params import load_defaults, node_config

NAMES = tuple(f"joint_{i}" for i in range(1, 17))


@pytest.fixture(scope="module")
def sim_params():
    return node_config(load_defaults()).sim


def _sample(q, stamp_ns, received, sequence=None):
    return StateSample(tj.MotionState.at_rest(q), stamp_ns, received, sequence)


# ---- planner: robot state -------------------------------------------------------------------------


def test_no_or_stale_state_is_refused_with_its_age():
    monitor = RobotStateMonitor(0.5, started=100.0)
    sample, why = monitor.fresh(102.25)
    assert sample is None and why.startswith("no joint state from the robot for 2.2 s")
    assert monitor.update(_sample(np.zeros(16), 10, 103.0)) == ("", "")
    sample, why = monitor.fresh(103.4)
    assert why == "" and sample.stamp_ns == 10 and sample.age(103.4) == pytest.approx(0.4)
    sample, why = monitor.fresh(103.75)
    assert sample is None and "for 0.8 s" in why and "max_state_age 0.5" in why
    with pytest.raises(ValueError, match="max_state_age"):
        monitor.set_max_state_age(0.0)


def test_stamps_going_back_or_a_restarted_publisher_start_a_new_time_base():
    from snake_head_planner.node.robot_state import CONFIRM_SAMPLES

    monitor = RobotStateMonitor(0.5, started=0.0)
    q = np.zeros(16)
    assert monitor.update(_sample(q, 5_000_000_000, 1.0, 500)) == ("", "")
    assert monitor.update(_sample(q, 5_010_000_000, 1.01, 501)) == ("", "")
    assert monitor.update(_sample(q, 5_010_000_000, 1.02, 502)) == ("", "")  # equal stamps: same time base
    # a restarted sim: clock and sequence from 0; its first states are not taken until they confirm it
    for k in range(CONFIRM_SAMPLES - 1):
        reset, ignored = monitor.update(_sample(q + 0.1, 20_000_000 + k * 10_000_000, 1.03 + k * 0.01, 1 + k))
        assert reset == "" and f"went back {4.99 - 0.01 * k:.3f} s" in ignored
        assert monitor.last.stamp_ns == 5_010_000_000
    reset, ignored = monitor.update(_sample(q + 0.1, 60_000_000, 1.08, CONFIRM_SAMPLES))
    assert ignored == "" and "went back 4.950 s" in reset and "a restarted sim" in reset
    assert monitor.last.stamp_ns == 60_000_000 and monitor.last.state.q[0] == pytest.approx(0.1)
    assert monitor.update(_sample(q, 70_000_000, 1.09, 7)) == ("", "")
    for k in range(CONFIRM_SAMPLES):  # the publisher restarted with stamps going on
        reset, ignored = monitor.update(_sample(q, 80_000_000 + k, 1.1 + k * 0.01, 1 + k))
    assert f"sequence {CONFIRM_SAMPLES} after 7" in reset
    assert monitor.note_clock(10.0) == "" and monitor.note_clock(10.5) == ""
    assert "went back 9.500 s" in monitor.note_clock(1.0)


def test_a_stray_joint_state_from_another_publisher_is_ignored_not_a_restart():
    """A replayed bag or a test tool publishing one joint state (or a few, interleaved with the
    robot's) is not the followed stream: never a new time base, never planned from."""
    monitor = RobotStateMonitor(0.5, started=0.0)
    q = np.zeros(16)
    seq = 1000
    for k in range(50):
        seq += 1
        assert monitor.update(_sample(q, 9_000_000_000 + k * 10_000_000, 1.0 + k * 0.01, seq)) == ("", "")
        if k % 7 == 3:  # the stray: an old stamp and its own sequence numbers
            reset, ignored = monitor.update(_sample(q + 1.0, 1_000_000_000 + k, 1.0 + k * 0.01, 1 + k // 7))
            assert reset == "" and "not the followed stream" in ignored
            assert monitor.last.state.q[0] == 0.0
    assert monitor.ignored == 7


def test_a_splice_needs_the_running_trajectory_to_agree_with_the_measured_state(robot):
    start = tj.rest_state(robot)
    result = tj.plan_trajectory(robot, start, [-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])
    assert result.ok, result.reason
    active = tj.ActiveTrajectory(10.0, result.trajectory, "g", np.zeros(3), np.zeros(3))
    on_it = tj.MotionState.at_rest(active.state_at_time(11.0).q + 0.05)
    assert splice_or_measured(active, on_it, 11.0) is active
    # the issue's restart: the measured state is the new sim's rest pose, far from the old motion
    assert splice_or_measured(active, start, 11.0 + result.trajectory.duration * 0.5) is None
    assert splice_or_measured(None, start, 11.0) is None
    # ended: the robot holds the last point; a measured state far from it (a reset) is planned from
    end = 10.0 + result.trajectory.duration + 5.0
    assert splice_or_measured(active, tj.MotionState.at_rest(result.trajectory.positions[-1] + 0.05), end) is active
    assert splice_or_measured(active, start, end) is None


def test_a_measured_angle_a_hair_beyond_its_limit_is_put_on_it(robot):
    """The soak's dead end: a joint tracked 3.1e-7 rad past its limit refused every later goal."""
    q = tj.rest_state(robot).q.copy()
    q[10] = robot.upper_limits[10] + 3.1e-7
    state = tj.MotionState.at_rest(q)
    assert not Acceptance(robot).state_ok(q)
    clipped = clip_measured(robot, state)
    assert clipped.q[10] == robot.upper_limits[10] and np.array_equal(np.delete(clipped.q, 10), np.delete(q, 10))
    assert clip_measured(robot, tj.rest_state(robot)).q is not None
    far = q.copy()
    far[10] = robot.upper_limits[10] + 0.01  # a real violation stays for the planner to refuse
    assert clip_measured(robot, tj.MotionState.at_rest(far)).q[10] == far[10]


# ---- planner: goal streams ---------------------------------------------------------------------------


def test_a_committed_goal_is_held_min_goal_hold_before_the_next_plan():
    policy = CommitPolicy(0.5)
    assert policy.wait(0.0) == 0.0  # nothing committed: plan at once
    policy.committed(10.0)
    assert policy.wait(10.2) == pytest.approx(0.3)
    assert policy.wait(10.6) == 0.0
    policy.committed(11.0)
    policy.released()  # a new time base: the held motion is gone
    assert policy.wait(11.1) == 0.0
    with pytest.raises(ValueError):
        CommitPolicy(-1.0)


# ---- sim: the one trajectory gate checks rates ---------------------------------------------------------


def test_the_gate_refuses_the_issues_100_rad_s_point_and_keeps_slow_ones(robot):
    now, limits = 5.0, (robot.lower_limits, robot.upper_limits)
    start = JointReference(np.zeros(16), np.zeros(16), np.zeros(16))
    rates = (robot.velocity_limit, robot.acceleration_limit)
    for sign in (1.0, -1.0):
        with pytest.raises(ValueError, match="speed of .* beyond the robot's 3 rad/s"):
            validate_points(NAMES, NAMES, [0.01], [sign * 0.99 * robot.upper_limits], None, None, limits,
                            origin=now, now=now, rate_limits=rates, start_state=start)
    # a quintic rest-to-rest move of 0.5 rad: peak speed 1.875 x 0.5 / T, acceleration 5.77 x 0.5 / T^2
    for duration, ok in ((0.5, True), (0.25, False)):  # 1.9 rad/s, 11.5 rad/s^2 | 3.75 rad/s
        args = (NAMES, NAMES, [duration], [np.full(16, 0.5)], [np.zeros(16)], [np.zeros(16)], limits)
        kwargs = dict(origin=now, now=now, rate_limits=rates, start_state=start)
        if ok:
            validate_points(*args, **kwargs)
        else:
            with pytest.raises(ValueError, match="speed"):
                validate_points(*args, **kwargs)
    with pytest.raises(ValueError, match="acceleration of"):  # 0.2 rad in 0.2 s: 28.9 -> 2 x 28.9 rad/s^2
        validate_points(NAMES, NAMES, [0.15], [np.full(16, 0.2)], [np.zeros(16)], [np.zeros(16)], limits,
                        origin=now, now=now, rate_limits=(10.0, robot.acceleration_limit), start_state=start)


def test_the_gate_samples_the_initial_segment_from_the_current_reference(robot):
    """The first point is slow and close to itself, but the current reference is far from it."""
    limits, rates = (robot.lower_limits, robot.upper_limits), (robot.velocity_limit, robot.acceleration_limit)
    far = JointReference(np.full(16, 1.0), np.zeros(16), np.zeros(16))
    near = JointReference(np.zeros(16), np.zeros(16), np.zeros(16))
    times, pos = [0.1, 2.0], [np.zeros(16), np.zeros(16)]
    validate_points(NAMES, NAMES, times, pos, None, None, limits, origin=0.0, now=0.0, rate_limits=rates,
                    start_state=near)
    with pytest.raises(ValueError, match="speed of -?10 rad/s"):  # 1 rad in 0.1 s, linear
        validate_points(NAMES, NAMES, times, pos, None, None, limits, origin=0.0, now=0.0, rate_limits=rates,
                        start_state=far)


def test_vectorised_reference_sampling_matches_the_scalar_one():
    rng = np.random.default_rng(3)
    start = JointReference(rng.normal(size=16), rng.normal(size=16), rng.normal(size=16))
    p, v, a = (rng.normal(size=(4, 16)) for _ in range(3))
    for fields in ((p, v, a), (p, v, None), (p, None, None)):
        ref = TrajectoryReference(0.3, 0.2, start, range(16), [0.05, 0.4, 0.9, 1.5], *fields)
        t = np.linspace(0.0, 2.0, 173)
        q, qd, qdd = ref.sample_many(t)
        for i in range(t.size):
            one = ref.sample(t[i])
            np.testing.assert_allclose([q[i], qd[i], qdd[i]], [one.positions, one.velocities, one.accelerations],
                                       atol=1e-9)


# ---- sim: watchdog and sphere culling ------------------------------------------------------------------


def test_the_watchdog_resets_a_flung_or_nan_robot_to_its_last_sane_state(robot, sim_params):
    with Simulation(robot, sim_params) as sim:
        sim.step(300)
        sane = sim.joint_states().positions.copy()
        pybullet.resetJointState(sim.world.body, 9, 0.3, 100.0, physicsClientId=sim.world.client)
        sim.step(1)
        events = sim.watchdog.drain()
        assert len(events) == 1 and "joint_10 at 100 rad/s" in events[0].reason
        np.testing.assert_allclose(events[0].reset_to, sane, atol=1e-3)
        pybullet.resetJointState(sim.world.body, 3, float("nan"), 0.0, physicsClientId=sim.world.client)
        sim.step(400)
        assert [e.reason for e in sim.watchdog.drain()] == ["joint state not finite"]
        js = sim.joint_states()
        assert np.all(np.isfinite(js.positions)) and np.abs(js.velocities).max() < 0.05
        np.testing.assert_allclose(js.positions, sane, atol=5e-3)
        sample = sim.stability()
        assert sample.stable and np.linalg.norm(sample.zmp - sample.com) < 0.01
        assert sim.watchdog.trips == 2


def test_a_reset_into_a_sphere_takes_the_sphere_out_instead_of_tripping_on_every_step(robot, sim_params):
    """The contact solver pushes links out of a sphere they overlap; a watchdog reset into such
    an overlap would trip again on the next step, forever. The sphere leaves the world."""
    with Simulation(robot, sim_params) as sim:
        sim.step(300)
        link_15 = sim.link_motion().frames[14, :3, 3].copy()
        far = np.array([2.0, 2.0, 0.5])
        spheres = {2: (link_15, 0.03), 7: (far, 0.05)}
        sim._spheres = dict(spheres)  # placed behind the gate's back: how the robot ends up inside one
        sim.world.set_spheres(spheres)
        sim.step(1000)
        events = sim.watchdog.drain()
        assert len(events) == 1, [e.reason for e in events[:3]]
        assert "sphere(s) 2 overlapping the reset robot taken out of the world" in events[0].reason
        assert 2 not in sim.physical_sphere_ids and 7 in sim._spheres
        assert np.abs(sim.joint_states().velocities).max() < 0.05


def test_resets_that_keep_tripping_fall_back_to_the_rest_pose(robot, sim_params, monkeypatch):
    with Simulation(robot, sim_params) as sim:
        sim.step(300)
        faults = iter(["stuck"] * 5)
        real = sim.watchdog.joint_fault
        monkeypatch.setattr(sim.watchdog, "joint_fault", lambda p, v: next(faults, "") or real(p, v))
        sim.step(400)
        reasons = [e.reason for e in sim.watchdog.drain()]
        assert len(reasons) == 5 and ["trips in a row" in r for r in reasons] == [False] * 3 + [True] * 2
        np.testing.assert_allclose(sim.joint_states().positions, sim._rest, atol=5e-3)


def test_far_spheres_are_culled_from_the_physics_near_ones_kept(robot, sim_params):
    params = type(sim_params)(**{**sim_params.__dict__, "max_obstacles": 2000})
    rng = np.random.default_rng(7)
    centres = rng.uniform(-40.0, 40.0, (1000, 3))
    centres = centres[np.linalg.norm(centres, axis=1) > 3.0]
    spheres = {i: (c, 0.05) for i, c in enumerate(centres)}
    spheres[5000] = (np.array([0.5, 0.5, 0.5]), 0.05)
    with Simulation(robot, params) as sim:
        sim.set_obstacles(spheres)
        assert sim.physical_sphere_ids == (5000,)
        head = sim.link_motion().frames[-1, :3, 3]
        expected = min(np.linalg.norm(head - c) for c, _ in spheres.values())
        assert sim.min_obstacle_distance() <= expected  # every sphere still counts in the distances


def test_more_spheres_than_max_obstacles_are_refused_by_planner_and_sim_alike(robot, sim_params):
    far = [{"id": i, "centre": [10.0 + i, 10.0, 0.5], "radius": 0.05} for i in range(257)]
    frames = link_frames(robot, tj.rest_state(robot).q)
    verdict = Acceptance(robot).spheres_clear(frames, far)
    assert verdict.code is ReasonCode.BAD_INPUT and "257 spheres exceed max_obstacles = 256" in verdict.message
    assert Acceptance(robot).spheres_clear(frames, far[:256]).ok
    with Simulation(robot, sim_params) as sim:
        with pytest.raises(ValueError, match="257 spheres exceed max_obstacles = 256"):
            sim.set_obstacles({s["id"]: (np.array(s["centre"]), s["radius"]) for s in far})
        assert sim.physical_sphere_ids == ()


# ---- one contact model -----------------------------------------------------------------------------------


def test_planner_and_sim_share_the_on_the_ground_height(sim_params):
    """The sim's support band (gravity compensation) is the planner's CONTACT_HEIGHT."""
    assert sim_params.contact_band == tolerances.CONTACT_HEIGHT


def test_the_ground_tolerance_covers_the_measured_contact_noise(robot, sim_params):
    """The planner's kinematics of measured joint angles at rest dips below the ground by the
    contact noise; the motion tolerance must cover it with margin (it refused 2 of 5 goals)."""
    from snake_head_planner.judge.validity import link_ground_clearance

    with Simulation(robot, sim_params) as sim:
        lows = []
        for _ in range(20):
            sim.step(25)
            frames = link_frames(robot, sim.joint_states().positions)
            lows.append(link_ground_clearance(robot, frames)[robot.n_base_links:].min())
    assert -min(lows) < 2.0 * tolerances.MEASURED_CONTACT_NOISE
    assert tolerances.GROUND_GRAZE >= 3.0 * -min(lows)
    assert Acceptance(robot).ground_graze == tolerances.GROUND_GRAZE


def test_support_measured_a_few_mm_up_is_held_until_the_point_really_rises(robot):
    q = tj.rest_state(robot).q.copy()
    q[8] = 0.015  # joint_9 pitches up: joints 10, 11, 12 read 1.3, 2.6, 3.9 mm above the ground
    pts = chain_points(robot, q)
    assert tolerances.CONTACT_HEIGHT < pts[12, 2] < tolerances.CONTACT_HOLD < pts[13, 2]
    held = held_contact_heights(robot, pts)
    np.testing.assert_allclose(held[10:13], pts[10:13, 2] + tolerances.CONTACT_HEIGHT)
    assert np.all(held[13:] == tolerances.CONTACT_HEIGHT) and np.all(held[:9] >= tolerances.CONTACT_HEIGHT)
    frames = link_frames(robot, q)[None]
    outer = pts[12, :2][None]  # only the upper part lying (nearly) on the ground supports this point
    assert support_margins(robot, frames, outer)[0] < -0.01
    assert support_margins(robot, frames, outer, contact_height=held)[0] == pytest.approx(0.0, abs=1e-9)
    # the same point raised 1 mm more than it was measured loses the held support
    q2 = q.copy()
    q2[8] = 0.015 * (pts[12, 2] + 1.2e-3) / pts[12, 2]
    frames2 = link_frames(robot, q2)[None]
    assert support_margins(robot, frames2, chain_points(robot, q2)[12, :2][None], contact_height=held)[0] < -0.01


_FAULTS_PROBE = """
import resource, sys
import subprocess
import sys

import numpy as np
if sys.argv[1] == "keep":
    from snake_head_planner.model.memory import keep_freed_memory
    assert keep_freed_memory()
np.ones(1 << 20)  # numpy's own first-use allocations out of the count
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):  # a plan's pattern: many arrays of a few MB alive at once, then all freed
    arrays = [np.ones(3 << 17) for _ in range(12)]  # 3 MB each
    del arrays
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_kept_freed_memory_is_reused_without_new_page_faults():
    # the planner node's flat footprint (memory.py): freed arrays stay in the heap, so the next
    # allocations touch pages already mapped instead of faulting in 768 new ones per array
    def faults(mode: str) -> int:
        out = subprocess.run([sys.executable, "-c", _FAULTS_PROBE, mode], capture_output=True, text=True, check=True)
        return int(out.stdout.split()[-1])

    default, kept = faults("default"), faults("keep")
    assert default > 100_000  # glibc default: the freed heap is trimmed, every pass faults 36 MB in again
    assert kept < default / 10
