# Obstacles of bench/soak.py: the three spheres of config/scenarios/paper_obstacles.yaml, two of
# them moving slowly so that the obstacle node streams at its rate (10 Hz, sim time) for the whole
# soak and the planner rechecks its running motion against every set. Units: metres, seconds.
#
# Sphere 2 slides 47 mm along +x and back (2.3 mm/s), sphere 3 rises 60 mm and comes back
# (4.0 mm/s): slow beside the joint speeds, so a goal valid against every sampled position of both
# loops (bench/soak.py checks each of its goals so) stays reachable whenever it is sent.
- {id: 1, centre: [-0.281767, 0.035917, 0.319962], radius: 0.05}
- {id: 2, centre: [-0.116983, 0.00319943, 0.319914], radius: 0.05, waypoints: [[-0.07, 0.00319943, 0.319914]], period: 40.0}
- {id: 3, centre: [-0.199326, 0.0195819, 0.469938], radius: 0.05, waypoints: [[-0.199326, 0.0195819, 0.53]], period: 30.0}
