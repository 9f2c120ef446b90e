"""The sim's services: ``~/reset`` (std_srvs/Trigger) and ``~/pause`` (std_srvs/SetBool), over DDS,
at any time (during a motion, twice in a row), and :meth:`Simulation.reset` in the core."""

from __future__ import annotations

import numpy as np
import pytest


def test_reset_puts_the_robot_back_and_aborts_the_motion(robot):
    from snake_head_sim.core.simulation import Simulation
    from snake_head_sim.node.sim_params import load_defaults, node_config

    with Simulation(robot, node_config(load_defaults()).sim) as sim:
        q0, base0 = sim.reference().positions.copy(), sim.world.base_frame()
        sim.step(300)
        lift = q0.copy()
        lift[[8, 10]] += 0.3
        zero = np.zeros((2, 16))
        sim.accept_trajectory(robot.joint_names, np.array([0.0, 2.0]), np.vstack([q0, lift]), zero, zero,
                              stamp_ns=400_000_000)
        sim.step(1200)
        assert np.abs(sim.joint_states().positions - q0).max() > 0.05  # on its way
        t = sim.time_ns
        sim.reset()
        events = sim.drain_events()
        assert [(e.event, e.message) for e in events][-1] == ("aborted", "reset by request")
        assert sim.time_ns == t  # sim time goes on, it does not restart
        sim.step(200)
        np.testing.assert_allclose(sim.joint_states().positions, q0, atol=5e-3)
        np.testing.assert_allclose(sim.world.base_frame()[:3, 3], base0[:3, 3], atol=2e-3)
        sim.reset()  # twice: nothing to abort
        assert sim.drain_events() == [] and sim.watchdog.trips == 0


@pytest.mark.ros
def test_reset_and_pause_over_dds(tmp_path, robot):
    from std_srvs.srv import SetBool, Trigger

    from ros_env import isolated_domain
    from ros_system import START_S, Graph, System
    from snake_head_msgs_py.joint_trajectory import joint_trajectory_to_msg

    with isolated_domain(tmp_path / "ros_log") as (domain, env):
        graph = Graph(domain)
        system = System(env, tmp_path, graph)
        try:
            system.start_sim()
            reset = graph.node.create_client(Trigger, "/sim_node/reset")
            pause = graph.node.create_client(SetBool, "/sim_node/pause")
            assert graph.spin_until(lambda: reset.service_is_ready() and pause.service_is_ready(), START_S)

            def call(client, request):
                future = client.call_async(request)
                assert graph.spin_until(future.done, START_S), "no answer"
                return future.result()

            q0 = graph.measured()
            lift = q0.copy()
            lift[[8, 10]] += 0.3
            stamp = graph.sim_ns() + 300_000_000
            zero = np.zeros((2, 16))
            graph.trajectory_pub.publish(joint_trajectory_to_msg(robot.joint_names, np.array([0.0, 3.0]),
                                                                 np.vstack([q0, lift]), zero, zero, stamp))
            graph.spin_until_sim(stamp + 1_500_000_000)
            assert np.abs(graph.measured() - q0).max() > 0.05
            answer = call(reset, Trigger.Request())
            assert answer.success and "reset to the initial state" in answer.message
            graph.spin_until_sim(graph.sim_ns() + 500_000_000)
            np.testing.assert_allclose(graph.measured(), q0, atol=5e-3)

            for _ in range(2):  # twice: the second changes nothing and says so
                answer = call(pause, SetBool.Request(data=True))
                assert answer.success and answer.message.startswith("paused")
            graph.spin_for(0.5)
            frozen = graph.sim_ns()
            graph.spin_for(1.0)
            assert graph.sim_ns() == frozen  # no step, no new joint state
            assert call(reset, Trigger.Request()).success  # answered while paused too
            answer = call(pause, SetBool.Request(data=False))
            assert answer.success and answer.message.startswith("running")
            graph.spin_until_sim(frozen + 500_000_000)
        finally:
            system.close()
            graph.close()
