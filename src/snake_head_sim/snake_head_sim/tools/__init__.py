"""User tools over the ROS graph and bags: the demo, the report and the live Foxglove bridge. They
never import the simulator.
"""
