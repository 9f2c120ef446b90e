"""``ros2 launch snake_head_sim demo.launch.py``: the snake_head suite on a full ROS 2 Jazzy install.

The same nodes and parameter files as ``snake-head demo`` (which runs them as child processes
where ``ros2 launch`` is not available): the pybullet sim, the planner on the sim clock, the
obstacle node with the scenario's spheres and the recorder. Send the goals with
``examples/send_goals.py`` or ``snake-head goal``.

Arguments: ``scenario`` (scenario file, default the paper's Section 4.2 obstacles),
``avoidance`` (true/false), ``real_time_factor`` (sim seconds per wall second), ``bag``
(recording folder), ``namespace`` (every node and its topics under it, e.g. ``/robot1``:
``/robot1/joint_states``, ``/robot1/sim_node``; default none; ``/clock``, ``/tf`` and
``/diagnostics`` stay global).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    config = os.path.join(get_package_share_directory("snake_head_planner"), "config")
    scenario = LaunchConfiguration("scenario")
    namespace = LaunchConfiguration("namespace")
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value=os.path.join(config, "scenarios", "paper_obstacles.yaml"),
                              description="scenario file: spheres and head waypoints"),
        DeclareLaunchArgument("avoidance", default_value="true", description="plan around the spheres"),
        DeclareLaunchArgument("real_time_factor", default_value="1.0", description="sim s per wall s"),
        DeclareLaunchArgument("bag", default_value="snake_head_demo_bag", description="recording folder"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of every node, e.g. /robot1"),
        Node(package="snake_head_sim", executable="sim_node", name="sim_node", namespace=namespace,
             output="screen",
             parameters=[os.path.join(config, "sim.yaml"),
                         {"real_time_factor": ParameterValue(LaunchConfiguration("real_time_factor"),
                                                             value_type=float)}]),
        Node(package="snake_head_planner", executable="planner_node", name="planner_node", namespace=namespace,
             output="screen",
             parameters=[os.path.join(config, "planner.yaml"),
                         {"use_sim_time": True,
                          "avoidance": ParameterValue(LaunchConfiguration("avoidance"), value_type=bool)}]),
        # issue 12's nodes; their parameter names follow that issue's config files
        Node(package="snake_head_sim", executable="obstacle_node", name="obstacle_node", namespace=namespace,
             output="screen",
             parameters=[{"use_sim_time": True, "obstacles_file": scenario}]),
        Node(package="snake_head_sim", executable="recorder_node", name="recorder_node", namespace=namespace,
             output="screen",
             parameters=[{"use_sim_time": True, "output": LaunchConfiguration("bag")}]),
    ])
