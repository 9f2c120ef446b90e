"""The planner's commands of ``snake-head``: plan, goal, scenario, studies, trajectory.
"""
