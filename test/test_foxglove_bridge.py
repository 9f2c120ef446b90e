"""The Foxglove live viewer: a WebSocket client (``websockets``) subscribes to the robot-markers
channel and receives the sim's link boxes as a foxglove.SceneUpdate; a port in use is one line."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import MarkerArray
from websockets.sync.client import connect

from ros_env import isolated_domain, spin_until
from snake_head_msgs_py import qos, robot_markers_to_msg, topics
from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.model.robot import load_robot
from snake_head_sim.tools.foxglove_bridge import FoxgloveBridge, scene_update

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _client(port: int, result: dict, subscribed: threading.Event, done: threading.Event) -> None:
    """Subscribe to /snake_head/robot_markers and keep the first binary message data frame.

    ``done`` is set as soon as the frame (or an error) is in ``result``, before the close handshake:
    the test does not wait on the client's goodbye."""
    try:
        with connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, open_timeout=20, close_timeout=2) as ws:
            channel = None
            while True:
                frame = ws.recv(timeout=20)
                if isinstance(frame, str):
                    op = json.loads(frame)
                    if op.get("op") == "advertise":
                        for ch in op["channels"]:
                            result.setdefault("channels", {})[ch["topic"]] = ch
                            if ch["topic"] == topics.ROBOT_MARKERS and channel is None:
                                channel = ch["id"]
                                ws.send(json.dumps({"op": "subscribe",
                                                    "subscriptions": [{"id": 7, "channelId": channel}]}))
                                subscribed.set()
                elif frame[0] == 0x01:  # message data: opcode, subscription id, log time, payload
                    sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                    result.update(sub_id=sub_id, log_time=log_time, payload=bytes(frame[13:]))
                    done.set()
                    return
    except Exception as exc:  # reported by the test
        result["error"] = repr(exc)
    finally:
        subscribed.set()
        done.set()


@pytest.mark.ros
def test_a_websocket_client_receives_robot_markers(tmp_path):
    robot = load_robot()
    msg = robot_markers_to_msg(link_frames(robot, np.full(robot.n_joints, 0.1)), robot.link_lengths, robot.section,
                               1_500_000_000, n_base_links=robot.n_base_links, zmp=[-0.2, 0.05],
                               support_polygon=[[0, 0], [-0.3, 0.1], [-0.3, -0.1]], ground_z=robot.ground_z)
    port = _free_port()
    with isolated_domain(tmp_path / "ros_log") as (domain, _):
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        node = rclpy.create_node("foxglove_test", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        bridge = FoxgloveBridge(node, port=port)
        try:
            with pytest.raises(RuntimeError, match=f"port {port} is in use"):
                FoxgloveBridge(node, port=port)
            pub = node.create_publisher(MarkerArray, topics.ROBOT_MARKERS, qos.ROBOT_MARKERS_QOS)
            result: dict = {}
            subscribed, done = threading.Event(), threading.Event()
            thread = threading.Thread(target=_client, args=(port, result, subscribed, done), daemon=True)
            thread.start()
            # the client's handshake runs on a Python thread: wait for it without publishing (a
            # publishing loop would keep the GIL busy and starve it), then publish a few times a second
            assert spin_until(executor, subscribed.is_set, 30.0, step=0.1), "the client never subscribed"
            last = [0.0]

            def published() -> bool:
                if time.monotonic() - last[0] > 0.2:
                    pub.publish(msg)
                    last[0] = time.monotonic()
                return done.is_set()

            assert spin_until(executor, published, 30.0, step=0.05), "no message reached the client"
            thread.join(5)
        finally:
            bridge.stop()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    assert "error" not in result, result.get("error")
    channel = result["channels"][topics.ROBOT_MARKERS]
    assert channel["schemaName"] == "foxglove.SceneUpdate" and channel["encoding"] == "protobuf"
    assert {topics.STABILITY, topics.MIN_OBSTACLE_DISTANCE, topics.PLAN_STATUS} <= set(result["channels"])
    # every topic the layout's 3D panel shows is served, as a scene
    from snake_head_sim.tools.foxglove_bridge import layout_file

    shown = json.loads(layout_file().read_text())["configById"]["3D!snake"]["topics"]
    assert all(result["channels"][t]["schemaName"] == "foxglove.SceneUpdate" for t in shown)
    assert result["sub_id"] == 7 and result["log_time"] == 1_500_000_000  # the marker's sim stamp
    # what crossed DDS (colours become float32) is what the client got, encoded as a SceneUpdate
    wire = deserialize_message(serialize_message(msg), MarkerArray)
    assert result["payload"] == scene_update(wire, "robot").encode()
    assert result["payload"] != scene_update(robot_markers_to_msg(
        link_frames(robot, np.zeros(robot.n_joints)), robot.link_lengths, robot.section, 1_500_000_000),
        "robot").encode()


def test_layout_names_only_suite_topics_and_the_right_stability_fields():
    import re
    from pathlib import Path

    from snake_head_msgs_py.stability_report import STABILITY_FIELDS

    layout = json.loads((Path(__file__).resolve().parents[1] / "config" / "foxglove" / "snake_head.json").read_text())
    panels = layout["configById"]
    assert {"3D!snake", "Plot!dmin", "Plot!zmp", "RawMessages!status"} <= set(panels)
    shown = set(panels["3D!snake"]["topics"])
    assert {topics.ROBOT_MARKERS, topics.OBSTACLES, topics.SUPPORT_POLYGON, topics.ZMP} <= shown
    paths = [p["value"] for k in ("Plot!dmin", "Plot!zmp") for p in panels[k]["paths"]]
    paths.append(panels["RawMessages!status"]["topicPath"])
    for path in paths + sorted(shown):
        assert path.split(".")[0] in topics.TYPE_BY_TOPIC, path
    offsets, offset = {}, 0
    for label, size in STABILITY_FIELDS[:6]:  # fixed-size fields before the polygon
        offsets[label] = offset
        offset += size
    indices = {int(m.group(1)) for p in paths for m in [re.search(r"stability\.data\[(\d+)\]", p)] if m}
    assert indices == {offsets["zmp_margin"], offsets["com_margin"]}
    # every panel referenced by the mosaic exists
    ids = re.findall(r'"([\w]+![\w]+)"', json.dumps(layout["layout"]))
    assert ids and set(ids) <= set(panels)


def test_the_layout_in_a_namespace_names_that_namespace_s_topics():
    from snake_head_sim.tools.foxglove_bridge import layout_file, namespaced_layout

    layout = json.loads(layout_file().read_text())
    moved = namespaced_layout(layout, "/robot2")
    assert namespaced_layout(layout, "/") == layout
    text = json.dumps(moved)
    assert "/robot2/snake_head/stability.data[6]" in text and '"/snake_head/' not in text
    assert set(moved["configById"]["3D!snake"]["topics"]) == {
        topics.in_namespace(t, "/robot2") for t in layout["configById"]["3D!snake"]["topics"]}
    # the rest of the layout is untouched: the same structure and every non-topic value
    assert text.replace("/robot2", "") == json.dumps(layout)
