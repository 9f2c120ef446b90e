# Parameters of the obstacle node (ros2 run snake_head_sim obstacle_node --ros-args --params-file
# config/obstacle_node.yaml -p obstacles_file:=config/scenarios/paper_obstacles.yaml).
# Setting obstacles_file at run time reloads it.
# Generated from snake_head_sim/node/obstacle_node.py: ./dev run snake-head parameters obstacle_node
/**/obstacle_node:
  ros__parameters:
    obstacles_file: ""              # scenario file or list of {id, centre, radius[, velocity | waypoints +
                                    # period]}; "" = none; set it to reload
    rate: 10.0                      # Hz, publishing rate while a sphere moves (a still set is published once,
                                    # latched)
    robot_file: ""                  # robot description for the base-overlap check; "" = config/robot.yaml
    frame_id: "world"               # frame of the sphere markers
