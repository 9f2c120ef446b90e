"""The planner node (rclpy) and what only it needs: its clocks, the robot state it listens to, the
goal commit policy, the base pose.
"""
