"""The robot model and the vocabulary every layer shares: the robot description (robot.yaml,
validated), forward kinematics, units and tolerances, reason codes, parameter declarations.
Imports nothing of the other layers.
"""
