"""/diagnostics: the health arrays of the sim and the planner (diagnostic_updater's convention)."""

from __future__ import annotations

import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.serialization import deserialize_message, serialize_message

from snake_head_msgs_py import qos, topics
from snake_head_msgs_py.diagnostics import (
    ERROR,
    OK,
    STALE,
    WARN,
    DiagnosticsCadence,
    Health,
    diagnostics_from_msg,
    diagnostics_to_msg,
)


def test_levels_are_the_message_constants():
    assert [bytes([v]) for v in (OK, WARN, ERROR, STALE)] == [
        DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR, DiagnosticStatus.STALE]


def test_an_array_survives_the_wire():
    healths = [Health("sim_node: physics", WARN, "running at 0.41x real time (requested 1)",
                      {"real-time factor": 0.41234567, "steps": 12, "nan": math.nan}),
               Health("sim_node: stability", STALE, "no stability sample yet")]
    msg = deserialize_message(serialize_message(diagnostics_to_msg(healths, 3_500_000_001, "snake_16")),
                              DiagnosticArray)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 500_000_001)
    assert [s.hardware_id for s in msg.status] == ["snake_16"] * 2
    back = diagnostics_from_msg(msg)
    assert [(h.name, h.level, h.message) for h in back] == [(h.name, h.level, h.message) for h in healths]
    assert back[0].values == {"real-time factor": "0.412346", "steps": "12", "nan": "nan"}


def test_sent_once_a_period_and_at_once_on_a_change():
    cadence = DiagnosticsCadence(period_s=1.0)
    ok = [Health("a", OK, "fine")]
    assert cadence.due(ok, 0.0)
    assert not cadence.due([Health("a", OK, "fine", {"x": 1.0})], 0.5)  # figures alone wait
    assert cadence.due([Health("a", WARN, "fine")], 0.6)  # a level changes: now
    assert cadence.due([Health("a", WARN, "slow")], 0.7)  # a message changes: now
    assert not cadence.due([Health("a", WARN, "slow")], 1.6)
    assert cadence.due([Health("a", WARN, "slow")], 1.7)
    sent = []
    assert not cadence.offer(sent.append, [Health("a", WARN, "slow")], 1.8, 5, "hw") and sent == []
    assert cadence.offer(sent.append, [Health("a", OK, "fine")], 1.9, 5, "hw")
    assert [(s.name, s.level, s.hardware_id) for s in sent[0].status] == [("a", bytes([OK]), "hw")]


def test_diagnostics_is_a_known_topic():
    assert topics.DIAGNOSTICS == "/diagnostics" and topics.TYPE_BY_TOPIC[topics.DIAGNOSTICS] is DiagnosticArray
    assert qos.QOS_BY_TOPIC[topics.DIAGNOSTICS] is qos.DIAGNOSTICS_QOS


@pytest.mark.ros
def test_sim_and_planner_publish_their_health(tmp_path, robot):
    from ros_env import isolated_domain
    from ros_system import START_S, Graph, System

    with isolated_domain(tmp_path / "ros_log") as (domain, env):
        graph = Graph(domain)
        system = System(env, tmp_path, graph)
        arrays: list[tuple[float, DiagnosticArray]] = []
        graph.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                       lambda m: arrays.append((time.monotonic(), m)), qos.DIAGNOSTICS_QOS)
        try:
            system.start_sim()
            system.start_planner()

            def latest() -> dict[str, Health]:
                return {h.name: h for _, m in arrays for h in diagnostics_from_msg(m)}

            names = {"sim_node: physics", "sim_node: execution", "sim_node: stability",
                     "planner_node: robot state", "planner_node: planning"}
            assert graph.spin_until(lambda: names <= set(latest()) and latest()["planner_node: robot state"].level == OK
                                    and latest()["sim_node: stability"].level != STALE, START_S), sorted(latest())
            health = latest()
            physics = health["sim_node: physics"]
            assert float(physics.values["requested real-time factor"]) == 1.0
            assert float(physics.values["real-time factor"]) > 0.0 and physics.values["watchdog trips"] == "0"
            assert health["sim_node: stability"].level == OK  # the robot lies on the ground
            assert float(health["planner_node: robot state"].values["state age s"]) < 2.0
            assert {s.hardware_id for _, m in arrays for s in m.status} == {robot.name}
            # 1 Hz when nothing changes: over 3 s the sim sends 2-5 arrays, not one a check
            graph.spin_for(3.0)
            t_end = arrays[-1][0]
            sim_times = [t for t, m in arrays if t > t_end - 3.0 and m.status[0].name.startswith("sim_node")]
            assert 2 <= len(sim_times) <= 6, len(sim_times)
        finally:
            system.close()
            graph.close()
