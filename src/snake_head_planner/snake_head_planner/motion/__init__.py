"""Plans and motions: one head pose to one judged configuration (the plan façade), head paths,
joint-space paths, time parameterization, replanning and the execution contract.
"""
