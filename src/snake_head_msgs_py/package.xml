<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_head_msgs_py</name>
  <version>0.1.0</version>
  <description>snake_head interface contract: topic names, QoS profiles and typed codecs between Python dataclasses and standard ROS messages</description>
  <maintainer email="dev@snake-head.invalid">snake_head developers</maintainer>
  <license>Apache-2.0</license>
  <!-- Every key is a rosdep key (rosdistro rosdep/python.yaml or base.yaml) or a ROS package; a
       "-pip" key makes rosdep install it with pip. Dependencies without any rosdep key are listed
       as pip-only comments below: install them with pip (requirements.txt pins them all).
       test/test_package_xml.py checks both lists against the sources' imports. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
