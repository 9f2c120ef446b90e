# The upstream control_msgs CMakeLists.txt (ros-controls/control_msgs, jazzy branch) reduced to the
# interfaces snake_head uses: FollowJointTrajectory and the messages it is made of. The
# definitions are upstream's, unchanged, so their type hashes are upstream's too.
cmake_minimum_required(VERSION 3.10)

project(control_msgs)

find_package(action_msgs REQUIRED)
find_package(ament_cmake REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

set(msg_files
  msg/JointComponentTolerance.msg
  msg/JointTolerance.msg
)

set(action_files
  action/FollowJointTrajectory.action
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${action_files}
  ${msg_files}
  DEPENDENCIES
    action_msgs
    builtin_interfaces
    geometry_msgs
    std_msgs
    trajectory_msgs
)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
