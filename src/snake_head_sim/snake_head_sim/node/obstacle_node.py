"""``obstacle_node``: streams sphere obstacles on ``snake_head/obstacles`` (SPEC §4; a relative name,
under ``/robot1`` with ``--ros-args -r __ns:=/robot1``).

An adapter around :mod:`~snake_head_sim.node.obstacle_motion`: the spheres of ``obstacles_file`` are published as
a latched MarkerArray (reliable, transient local, SPHERE markers) once when none moves, and at
``rate`` Hz (node clock, so ``use_sim_time`` moves them in sim time, from the first /clock on)
while any does; a file's motions start (t = 0) at its first message. Every
message carries the whole set after a DELETEALL (the topic keeps one message: a reader that
falls behind gets only the newest, which must hold the full state), preceded by a DELETE for
each id the previous message had and this one has not, so that a reader of the stream or the
bag sees which spheres went away. Setting ``obstacles_file`` at run time reloads it; a file that cannot be used
(missing, bad YAML, NaN, radius <= 0, duplicate ids, a sphere in the base) is refused with one
line naming the file and the entry, and the node keeps publishing its last good set.
"""

from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from snake_head_msgs_py import qos, topics
from snake_head_msgs_py.obstacles import Sphere as SphereMsg, delete_sphere_marker, spheres_to_marker_array
from snake_head_msgs_py.parameters import declare_parameters
from snake_head_planner.model.param_spec import ParamSpec, params_yaml
from snake_head_planner.model.robot import load_robot
from snake_head_planner.node.node_main import spin_node
from snake_head_sim.node.obstacle_motion import MovingSphere, load_obstacles, spheres_at

NODE_NAME = "obstacle_node"
FILE_NAME = "obstacle_node.yaml"
_HEADER = """\
Parameters of the obstacle node (ros2 run snake_head_sim obstacle_node --ros-args --params-file
config/obstacle_node.yaml -p obstacles_file:=config/scenarios/paper_obstacles.yaml).
Setting obstacles_file at run time reloads it.
Generated from snake_head_sim/node/obstacle_node.py: ./dev run snake-head parameters obstacle_node
"""
PARAMETERS = (
    ParamSpec("obstacles_file", "", 'scenario file or list of {id, centre, radius[, velocity | waypoints + '
              'period]}; "" = none; set it to reload', read_only=False),
    ParamSpec("rate", 10.0, "publishing rate while a sphere moves (a still set is published once, latched)", "Hz",
              0.1, 1000.0),
    ParamSpec("robot_file", "", 'robot description for the base-overlap check; "" = config/robot.yaml'),
    ParamSpec("frame_id", "world", "frame of the sphere markers"),
)


def parameter_file() -> str:
    """The text of ``config/obstacle_node.yaml``."""
    return params_yaml(NODE_NAME, PARAMETERS, _HEADER)


class ObstacleNode(Node):
    """Publishes the obstacle file's spheres; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        declare_parameters(self, PARAMETERS)
        self._robot = load_robot(self._p("robot_file") or None)
        self._frame = self._p("frame_id")
        self._pub = self.create_publisher(MarkerArray, topics.relative(topics.OBSTACLES), qos.OBSTACLES_QOS)
        self._obstacles: tuple[MovingSphere, ...] = ()
        self._sent_ids: set[int] | None = None  # ids of the last message; None before the first
        self._start_ns: int | None = None  # clock time of t = 0 of the motions; set at the first publish
        self._dirty = True  # a loaded set not published yet
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(1.0 / self._p("rate"), self._tick)
        path = self._p("obstacles_file")
        if path:  # a file that cannot be used at start: one FATAL line, exit 1 (node_main)
            load_obstacles(path, self._robot)
        self._load(path)
        self._publish()

    def _p(self, name: str):
        return self.get_parameter(name).value

    def _load(self, path: str) -> str | None:
        """Take the obstacles of ``path`` (none for ""); the error line (set kept) or None."""
        try:
            obstacles = load_obstacles(path, self._robot) if path else ()
        except ValueError as exc:
            self.get_logger().error(f"{exc}; keeping the last good set of {len(self._obstacles)} sphere(s)")
            return str(exc)
        self._obstacles, self._start_ns, self._dirty = obstacles, None, True
        moving = sum(ob.moves for ob in obstacles)
        self.get_logger().info(f"{len(obstacles)} sphere(s) from {path or 'nothing'}, {moving} moving")
        return None

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name == "obstacles_file":
                error = self._load(str(p.value))
                if error is not None:
                    return SetParametersResult(successful=False, reason=error)
                self._publish()
        return SetParametersResult(successful=True)

    def _tick(self) -> None:
        if self._dirty or any(ob.moves for ob in self._obstacles):
            self._publish()

    def _publish(self) -> None:
        now = self.get_clock().now().nanoseconds
        if now == 0:  # use_sim_time and no /clock yet: the motions start with the clock
            return
        if self._start_ns is None:
            self._start_ns = now
        spheres = spheres_at(self._obstacles, (now - self._start_ns) * 1e-9)
        # DELETEALL + the whole set: the topic keeps one message, so a reader that falls behind sees
        # only the newest and must get the full state from it (and nothing an earlier run left).
        msg = spheres_to_marker_array([SphereMsg(s.id, s.centre, s.radius) for s in spheres], now, self._frame,
                                      replace_all=True)
        ids = {s.id for s in spheres}
        removed = sorted((self._sent_ids or set()) - ids)
        msg.markers[:0] = [delete_sphere_marker(i, now, self._frame) for i in removed]
        self._pub.publish(msg)
        self._sent_ids, self._dirty = ids, False


def main(args: list[str] | None = None) -> None:
    spin_node(ObstacleNode, NODE_NAME, args, PARAMETERS)


if __name__ == "__main__":
    main()
