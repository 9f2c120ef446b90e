"""The simulator (pybullet, no ROS): physics world, joint control, pacing, watchdog, stability
window, URDF.
"""
