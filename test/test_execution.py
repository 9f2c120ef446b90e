"""The execution contract without processes: the executor's events (codec, the simulation's
answers), the planner's ledger of what it sent, the clock conversion and the standing start."""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from snake_head_msgs_py.execution_event import (
    ExecutionEvent,
    execution_event_from_msg,
    execution_event_to_msg,
    is_execution_event,
)
from snake_head_planner.model.robot import load_robot
from snake_head_planner.motion import replan, trajectory as tj
from snake_head_planner.motion.execution import (
    ABORTED,
    ACCEPTED,
    EXECUTED,
    GOAL,
    REFUSED,
    STOP,
    ExecutionLedger,
    SentTrajectory,
)
from snake_head_planner.motion.replan import STANDING_SPEED, replan_start, rest_state, splice_lead, stands
from snake_head_planner.motion.timing import MotionState
from snake_head_planner.node.clocks import ClockRate


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def motion(robot):
    result = tj.plan_trajectory(robot, rest_state(robot), [-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])
    assert result.ok, result.reason
    return result.trajectory


# ---- the executor's events on the wire ------------------------------------------------------------


@pytest.mark.parametrize("event", [
    ExecutionEvent("accepted", 12_300_000_000, 12_310_000_000, "tracking", 12_310_000_000, 30_000_000_000, 0.01),
    ExecutionEvent("refused", 5, 7, "rejected joint trajectory, holding on: trajectory ends in the past"),
    ExecutionEvent("executed", 2**62, 2**62 + 1, "reached the last point"),
    ExecutionEvent("aborted", 1, 2, "the physics watchdog reset the robot"),
])
def test_execution_events_round_trip(event):
    msg = execution_event_to_msg(event, "sim_node")
    assert msg.name == "sim_node" and msg.hardware_id == "" and is_execution_event(msg)
    assert msg.level == (DiagnosticStatus.OK if event.event in ("accepted", "executed") else DiagnosticStatus.WARN)
    assert execution_event_from_msg(msg) == event


@pytest.mark.parametrize("values, pattern", [
    ([KeyValue(key="trips", value="1")], "not an execution event"),
    ([KeyValue(key="event", value="exploded")], "must be one of"),
    ([KeyValue(key="event", value="refused"), KeyValue(key="trajectory_stamp_ns", value="x")], "must be an integer"),
    ([KeyValue(key="event", value="refused"), KeyValue(key="event", value="refused")], "more than once"),
    ([KeyValue(key="event", value="refused"), KeyValue(key="trajectory_stamp_ns", value="-3")], r"in \[0"),
])
def test_malformed_execution_events_are_refused(values, pattern):
    msg = DiagnosticStatus(level=DiagnosticStatus.WARN, name="sim_node", message="m", values=values)
    with pytest.raises(ValueError, match=pattern):
        execution_event_from_msg(msg)


def test_a_watchdog_status_is_not_an_execution_event():
    msg = DiagnosticStatus(level=DiagnosticStatus.ERROR, name="sim_node", message="physics watchdog",
                           values=[KeyValue(key="stamp_ns", value="1"), KeyValue(key="trips", value="1")])
    assert not is_execution_event(msg)


# ---- the planner's ledger ------------------------------------------------------------------------


def _sent(ledger, motion, stamp, previous=None, kind=GOAL, retry=False, origin=10.0, goal="g"):
    active = replan.ActiveTrajectory(origin, motion, goal, np.zeros(3), np.zeros(3))
    ledger.sent(SentTrajectory(stamp, active, previous, kind, retry))
    return active


def test_a_refused_trajectory_is_never_running_and_is_replanned_once(motion):
    ledger = ExecutionLedger()
    first = _sent(ledger, motion, 100, goal="a")
    assert ledger.answer(ACCEPTED, 100, first).following is first
    second = _sent(ledger, motion, 200, previous=first, goal="b")
    answer = ledger.answer(REFUSED, 200, second, "too fast")
    # the robot goes on with the first one (accepted, running or held at its end); plan b again
    assert answer.changed and answer.following is first and answer.replan and not answer.report
    retry = _sent(ledger, motion, 300, previous=first, retry=True, goal="b")
    answer = ledger.answer(REFUSED, 300, retry, "too fast again")
    assert answer.changed and answer.following is first and not answer.replan and answer.report
    assert ledger.get(300).state == REFUSED and ledger.get(100).state == ACCEPTED


def test_a_refusal_after_a_refusal_leaves_nothing_running(motion):
    ledger = ExecutionLedger()
    first = _sent(ledger, motion, 100)
    ledger.answer(REFUSED, 100, first)
    second = _sent(ledger, motion, 200, previous=first)
    answer = ledger.answer(REFUSED, 200, second)
    assert answer.following is None  # the first was refused too: nothing of the planner's runs


def test_a_late_answer_about_an_old_trajectory_changes_nothing(motion):
    ledger = ExecutionLedger()
    first = _sent(ledger, motion, 100)
    second = _sent(ledger, motion, 200, previous=first)
    answer = ledger.answer(REFUSED, 100, second)  # the first's refusal, after the second was sent
    assert not answer.changed and answer.following is second and not answer.replan
    assert ledger.answer(ACCEPTED, 999, second) is None  # not one of ours


def test_aborted_by_a_reset_is_not_running_replaced_by_our_own_is(motion):
    ledger = ExecutionLedger()
    first = _sent(ledger, motion, 100)
    second = _sent(ledger, motion, 200, previous=first)
    assert not ledger.answer(ABORTED, 100, second, "replaced by the trajectory stamped 0.2 s").changed
    answer = ledger.answer(ABORTED, 200, second, "the physics watchdog reset the robot")
    assert answer.changed and answer.following is None
    assert ledger.answer(EXECUTED, 200, None).following is None


def test_a_refused_stop_is_reported_not_replanned(motion):
    ledger = ExecutionLedger()
    stop = _sent(ledger, motion, 100, kind=STOP)
    answer = ledger.answer(REFUSED, 100, stop)
    assert not answer.replan and not answer.report and answer.following is None


def test_stamps_are_unique_even_on_a_stopped_clock():
    ledger = ExecutionLedger()
    stamps = [ledger.stamp(5_000) for _ in range(4)] + [ledger.stamp(10)]
    assert stamps == [5_000, 5_001, 5_002, 5_003, 5_004]


def test_the_ledger_forgets_the_oldest_beyond_its_memory(motion):
    ledger = ExecutionLedger(memory=3)
    for k in range(5):
        _sent(ledger, motion, k + 1)
    assert ledger.get(1) is None and ledger.get(2) is None and ledger.get(5) is not None


# ---- clocks -------------------------------------------------------------------------------------


def test_clock_rate_converts_sim_intervals_to_steady_waits():
    rate = ClockRate(window_s=2.0)
    assert rate.rate == 1.0 and rate.node_to_steady(0.3) == 0.3  # unknown: 1
    for k in range(101):  # a sim at real-time factor 0.25, read every 10 ms of steady time
        rate.update(100.0 + 0.25 * 0.01 * k, 50.0 + 0.01 * k)
    assert rate.rate == pytest.approx(0.25)
    assert rate.node_to_steady(0.3) == pytest.approx(1.2)  # 0.3 s of sim time last 1.2 s
    assert rate.steady_to_node(2.0) == pytest.approx(0.5)  # 2 s of planning let 0.5 s of sim time pass
    # a plan of 2 s wall at RTF 3 needs a splice 9 s of sim time ahead; at RTF 0.25, 0.75 s
    assert splice_lead(0.3, [2.0], 3.0) == pytest.approx(9.0)
    assert splice_lead(0.3, [2.0], 0.25) == pytest.approx(0.75)
    rate.update(1.0, 52.0)  # the node clock went back (a restarted sim): measured afresh
    assert rate.rate == 1.0


def test_clock_rate_is_measured_over_its_window_only():
    rate = ClockRate(window_s=1.0)
    for k in range(300):  # 1.5 s at RTF 1, then 1.5 s at RTF 0.5
        rate.update(k * 0.01 if k < 150 else 1.5 + (k - 150) * 0.005, k * 0.01)
    assert rate.rate == pytest.approx(0.5)


# ---- the standing start -------------------------------------------------------------------------


def test_a_standing_start_only_when_the_robot_stands(robot, motion):
    q = motion.positions[-1]
    settling = MotionState(q, np.full(16, STANDING_SPEED), np.zeros(16))
    moving = MotionState(q, np.where(np.arange(16) == 8, 3 * STANDING_SPEED, 0.0), np.zeros(16))
    assert stands(settling) and not stands(moving)
    state, origin = replan_start(None, settling, robot, 0.0, 0.3)
    np.testing.assert_array_equal(state.q, q) and np.testing.assert_array_equal(state.qd, 0.0)
    # moving on a motion the planner does not know: no start it can name
    assert replan_start(None, moving, robot, 0.0, 0.3) == (None, None)
    # on its own motion (still running at the switch) it splices whatever the measured speed
    active = replan.ActiveTrajectory(0.0, motion, "g", np.zeros(3), np.zeros(3))
    state, origin = replan_start(active, moving, robot, 0.5 * motion.duration, 0.3)
    assert origin == pytest.approx(0.5 * motion.duration + 0.3)


# ---- the simulation's answers -------------------------------------------------------------------


def test_the_simulation_answers_every_trajectory(robot):
    from snake_head_sim.core.simulation import Simulation
    from snake_head_sim.node.sim_params import load_defaults, node_config

    cfg = node_config(load_defaults()).sim
    names = robot.joint_names
    with Simulation(robot, cfg) as sim:
        q0 = sim.reference().positions.copy()
        sim.step(300)  # settled on the ground
        t = np.array([0.0, 0.5])
        lift = q0 + np.where(np.isin(np.arange(16), [8, 10]), 0.02, 0.0)  # joints 9 and 11, 20 mrad
        zero = np.zeros((2, 16))
        sim.accept_trajectory(names, t, np.vstack([q0, lift]), zero, zero, stamp_ns=320_000_000)
        with pytest.raises(ValueError):
            sim.accept_trajectory(names, t * 0.4, np.vstack([q0, lift + 0.68]), stamp_ns=330_000_000)  # 3.5 rad/s
        sim.step(100)
        sim.accept_trajectory(names, t + 0.3, np.vstack([lift, q0]), zero, zero, stamp_ns=420_000_000)
        sim.step(900)
        events = sim.drain_events()
    assert sim.watchdog.trips == 0
    assert [(e.event, e.trajectory_stamp_ns) for e in events] == [
        ("accepted", 320_000_000), ("refused", 330_000_000), ("aborted", 320_000_000), ("accepted", 420_000_000),
        ("executed", 420_000_000)]
    accepted = events[0]
    assert accepted.start_ns == 320_000_000 and accepted.end_ns == 820_000_000 and accepted.late_s == 0.0
    assert "beyond the robot's 3 rad/s" in events[1].message and "replaced" in events[2].message
    assert events[4].stamp_ns == 1_220_000_000  # the step at the last point's time (0.42 s + 0.8 s)
    assert sim.drain_events() == []


def test_the_simulation_starts_a_late_trajectory_now(robot):
    """Stamped 0.2 s before it arrives, with a point still ahead: accepted, joined now (the old
    gate refused the catch-up to the first point ahead), and the robot ends on its last point."""
    from snake_head_sim.core.simulation import Simulation
    from snake_head_sim.node.sim_params import load_defaults, node_config

    cfg = node_config(load_defaults()).sim
    with Simulation(robot, cfg) as sim:
        q0 = sim.reference().positions.copy()
        sim.step(300)
        t = np.linspace(0.0, 1.5, 31)
        s = (t / 1.5) ** 3 * (10 - 15 * (t / 1.5) + 6 * (t / 1.5) ** 2)  # smooth 0 -> 1
        ds = 30 * (t / 1.5) ** 2 * (1 - t / 1.5) ** 2 / 1.5
        dds = 60 * (t / 1.5) * (1 - t / 1.5) * (1 - 2 * t / 1.5) / 1.5**2
        step = np.zeros(16)
        step[[8, 10]] = 0.15  # joints 9 and 11 lift the upper part a little
        q, qd, qdd = q0 + np.outer(s, step), np.outer(ds, step), np.outer(dds, step)
        sim.accept_trajectory(robot.joint_names, t, q, qd, qdd, stamp_ns=100_000_000)  # now is 0.3 s
        events = sim.drain_events()
        assert events[0].event == "accepted" and events[0].late_s == pytest.approx(0.2)
        assert events[0].start_ns == 300_000_000 and "late" in events[0].message
        sim.step(1_800)
        final = sim.joint_states().positions
        assert [e.event for e in sim.drain_events()] == ["executed"]
    assert np.abs(final - q[-1]).max() < 0.01  # rad: tracked to its end


def test_the_goal_status_of_each_answer(motion):
    from snake_head_planner.motion.execution import goal_status

    ledger = ExecutionLedger()
    first = _sent(ledger, motion, 100)
    accepted = ledger.answer(ACCEPTED, 100, first)
    level, text, values = goal_status(accepted, ACCEPTED, "tracking", False, trajectory_stamp_ns=100,
                                      executor_ns=250_000_000, late_s=0.2, end_ns=3_000_000_000)
    assert (level, values["outcome"], values["late_s"], values["end_s"]) == ("OK", "accepted", 0.2, 3.0)
    assert text == "the robot accepted the trajectory (200 ms late: joined now)"
    second = _sent(ledger, motion, 200, previous=first)
    refused = ledger.answer(REFUSED, 200, second, "too fast")
    level, text, values = goal_status(refused, REFUSED, "too fast", True, trajectory_stamp_ns=200, executor_ns=1)
    assert (level, values["outcome"], values["reason_code"]) == ("WARN", "refused_by_robot", "executor_refused")
    assert text.endswith("too fast; replanning from the state the robot is in")
    level, text, _ = goal_status(refused, REFUSED, "too fast", False, trajectory_stamp_ns=200, executor_ns=1)
    assert text.endswith("; a newer goal is planned instead")
    retry = _sent(ledger, motion, 300, previous=first, retry=True)
    final = ledger.answer(REFUSED, 300, retry, "too fast")
    level, text, values = goal_status(final, REFUSED, "too fast", False, trajectory_stamp_ns=300, executor_ns=1)
    assert (level, values["outcome"]) == ("ERROR", "refused") and text.startswith("refused (executor_refused)")


def test_until_a_far_splice_begins_the_robot_is_on_the_motion_spliced_onto(robot, motion):
    """A splice planned 3 s ahead: until its origin the robot goes on with the old motion (the
    message carries it), so a state measured then agrees with the new active trajectory and a
    next goal splices again; without the old motion the new one looked 0.1+ rad off the robot,
    and the planner waited for a robot "moving on a motion it did not send" (soak bench)."""
    from snake_head_planner.node.robot_state import SPLICE_TOLERANCE, splice_or_measured

    old = replan.ActiveTrajectory(10.0, motion, "a", np.zeros(3), np.zeros(3))
    switch = 10.0 + 0.6 * motion.duration
    state = old.state_at_time(switch)
    new_motion = tj.plan_trajectory(robot, state, [-0.15, 0.2, 0.25], [0.0, 1.0, 0.0]).trajectory
    new = replan.ActiveTrajectory(switch, new_motion, "b", np.zeros(3), np.zeros(3)).spliced_onto(old)
    now = switch - 3.0
    measured = old.state_at_time(now)
    plain = replan.ActiveTrajectory(switch, new_motion, "b", np.zeros(3), np.zeros(3))
    assert np.abs(plain.state_at_time(now).q - measured.q).max() > SPLICE_TOLERANCE  # the case that matters
    assert splice_or_measured(new, measured, now) is new
    np.testing.assert_array_equal(new.state_at_time(now).q, measured.q)
    np.testing.assert_array_equal(new.state_at_time(switch + 1.0).q, new_motion.state_at(1.0).q)
    assert new.before.before is None  # one motion back is kept, not a chain
    assert new.spliced_onto(new).before.before is None


def test_a_robot_stands_only_after_a_while_without_motion(motion):
    """One slow sample (a motion through a keyframe) is not a robot that stands: the monitor
    says how long the followed stream has shown no joint above STANDING_SPEED."""
    from snake_head_planner.node.robot_state import RobotStateMonitor, StateSample

    monitor = RobotStateMonitor(0.5, started=0.0)
    assert monitor.still_for(5.0) == np.inf  # never seen moving
    fast = np.zeros(16)
    fast[10] = 3 * STANDING_SPEED
    for k, qd in enumerate([fast, fast, np.zeros(16), np.zeros(16)]):
        monitor.update(StateSample(MotionState(np.zeros(16), qd, np.zeros(16)), k * 10, 1.0 + 0.01 * k, k + 1))
    assert monitor.still_for(1.03) == pytest.approx(0.02)  # moving until the sample at 1.01 s
    monitor.update(StateSample(MotionState(np.zeros(16), fast, np.zeros(16)), 0, 1.05, 99))  # a stray: not counted
    assert monitor.still_for(1.31) == pytest.approx(0.3)


def test_a_splice_arriving_a_fraction_of_a_step_before_its_start_is_accepted(robot):
    """A splice stamped 0.5 ms after the sim's time now, continuous with the running motion: the
    gate judges the step from the reference *now* to its first point. Judged from the reference
    of the last step (1 ms old) it asked 3,500-10,000 rad/s² and was refused (the soak's
    on-time seam refusals, all replans for moving spheres)."""
    from snake_head_sim.core.simulation import Simulation
    from snake_head_sim.node.sim_params import load_defaults, node_config

    cfg = node_config(load_defaults()).sim
    t = np.linspace(0.0, 2.0, 41)
    step = np.zeros(16)
    step[[8, 10]] = 0.15

    def points(t_from):  # q0 + step * s(t), a smooth 0 -> 1 over 2 s, sampled from t_from
        u = np.clip((t + t_from) / 2.0, 0.0, 1.0)
        s, ds, dds = u**3 * (10 - 15 * u + 6 * u**2), 30 * u**2 * (1 - u) ** 2 / 2.0, 60 * u * (1 - u) * (1 - 2 * u) / 4.0
        return q0 + np.outer(s, step), np.outer(ds, step), np.outer(dds, step)

    with Simulation(robot, cfg) as sim:
        q0 = sim.reference().positions.copy()
        sim.step(300)
        sim.accept_trajectory(robot.joint_names, t, *points(0.0), stamp_ns=300_000_000)
        sim.step(700)  # now 1.0 s: 0.7 s into the motion, moving at 0.2 rad/s
        assert sim.time_ns == 1_000_000_000
        sim.accept_trajectory(robot.joint_names, t[:27], *(p[:27] for p in points(0.7005)), stamp_ns=1_000_500_000)
        events = sim.drain_events()
    assert [e.event for e in events] == ["accepted", "aborted", "accepted"], [e.message for e in events]


def test_a_late_splice_is_measured_against_the_motion_it_leaves(robot, motion):
    from snake_head_planner.motion.execution import LATE_JOIN_TOL, late_join_offset
    from snake_head_planner.motion.replan import ActiveTrajectory

    active = ActiveTrajectory(10.0, motion, "a", np.zeros(3), np.zeros(3))
    origin = 10.0 + 0.7 * motion.duration
    start = active.state_at_time(origin)
    result = tj.plan_trajectory(robot, start, [-0.2, -0.1, 0.4], [1.0, 0.0, 0.0])
    assert result.ok, result.reason
    new = result.trajectory
    assert late_join_offset(active, new, origin, origin - 0.2) == 0.0  # on time: nothing to join
    assert late_join_offset(None, new, origin, origin + 1.0) == 0.0
    offsets = [late_join_offset(active, new, origin, origin + late - 0.05) for late in (0.001, 0.01, 3.0)]
    assert offsets[0] < 1e-4 and offsets[1] < 1e-2  # continuous at the splice point
    assert offsets[2] > LATE_JOIN_TOL
    t = origin + 3.0  # independently: the two motions' joint angles at that clock time
    expected = np.abs(new.spline(t - origin) - motion.spline(t - 10.0)).max()
    assert offsets[2] == pytest.approx(expected, rel=1e-9)


def test_the_actions_answers_are_executor_events():
    from snake_head_planner.motion.execution import CANCELED, REJECTED, RUNNING, SUCCEEDED, action_event

    assert action_event(RUNNING) == ACCEPTED and action_event(SUCCEEDED) == EXECUTED
    assert action_event(REJECTED) == REFUSED and action_event(CANCELED) == ABORTED
    # the JTC's gate codes before the goal ran: refused (the sim checks a goal after accepting it)
    for code in (-1, -2, -3):
        assert action_event(ABORTED, code) == REFUSED
        assert action_event(ABORTED, code, ran=True) == ABORTED  # it ran: a real abort
        assert action_event(ABORTED, code, newer_sent=True) == ABORTED  # replaced by the planner's next one
    assert action_event(ABORTED, -4) == action_event(ABORTED, -5) == ABORTED
    with pytest.raises(ValueError, match="got 'lost'"):
        action_event("lost")


def test_the_goal_status_of_an_action_answer_carries_the_actions_words(motion):
    from snake_head_planner.motion.execution import CANCELED, SUCCEEDED, action_status, goal_status

    ledger = ExecutionLedger()
    first = _sent(ledger, motion, 100)
    aborted = goal_status(ledger.answer(ABORTED, 100, first, "j9 off its path"), ABORTED, "j9 off its path", False,
                          trajectory_stamp_ns=100, executor_ns=1)
    level, text, values = action_status(aborted, ABORTED, "ab12cd34ef", -4, "j9 off its path")
    assert (level, values["outcome"], values["action_result"], values["error_code"], values["error_name"]) == (
        "WARN", "aborted", "aborted", -4.0, "PATH_TOLERANCE_VIOLATED")
    assert text == "the robot aborted the trajectory: j9 off its path [PATH_TOLERANCE_VIOLATED -4] (action goal ab12cd34)"
    level, text, values = action_status(aborted, CANCELED, "ab12cd34ef", 0, "canceled: holding where it was")
    assert (level, values["outcome"], values["error_name"]) == ("WARN", "canceled", "SUCCESSFUL")
    assert text == "the robot canceled the motion: canceled: holding where it was"
    second = _sent(ledger, motion, 200, previous=first)
    done = goal_status(ledger.answer(EXECUTED, 200, second), EXECUTED, "", False, trajectory_stamp_ns=200,
                       executor_ns=1)
    level, _, values = action_status(done, SUCCEEDED, "ff", 0, "")
    assert (level, values["outcome"], values["action_result"], values["action_goal_id"]) == (
        "OK", "executed", "succeeded", "ff")
