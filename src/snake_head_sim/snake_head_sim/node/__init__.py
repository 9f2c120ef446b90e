"""The ROS nodes of the sim package: sim node (with its FollowJointTrajectory action), obstacle
node, recorder node.
"""
