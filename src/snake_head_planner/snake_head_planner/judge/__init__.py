"""The judge: may the robot be here, may it move like this? Joint limits, self-collision, ground,
support polygon and ZMP, obstacle clearance, head pose; one kernel with a cheap and an
explaining path.
"""
