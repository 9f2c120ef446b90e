<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_head_planner</name>
  <version>0.1.0</version>
  <description>snake_head planning core (Bezier backbone, discretization, validity, avoidance) and the planner node</description>
  <maintainer email="dev@snake-head.invalid">snake_head developers</maintainer>
  <license>Apache-2.0</license>
  <!-- Every key is a rosdep key (rosdistro rosdep/python.yaml or base.yaml) or a ROS package; a
       "-pip" key makes rosdep install it with pip. Dependencies without any rosdep key are listed
       as pip-only comments below: install them with pip (requirements.txt pins them all).
       test/test_package_xml.py checks both lists against the sources' imports. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python-fcl-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- pip-only: ompl (the PyPI nanobind bindings; ROS's ompl package has no Python bindings) -->
  <!-- pip-only: dask[distributed] (the studies on a Dask cluster) -->
  <!-- pip-only: pyarrow (the studies' Parquet results) -->
  <!-- pip-only: numba (the compiled kernels, pinned for their on-disk cache; the numpy twins run without it) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>snake_head_msgs_py</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
