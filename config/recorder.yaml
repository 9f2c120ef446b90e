# Parameters of the recorder node (ros2 run snake_head_sim recorder_node --ros-args --params-file
# config/recorder.yaml -p output:=DIR): the same settings as `snake-head record`.
# Generated from snake_head_sim/bag/commands.py: ./dev run snake-head parameters recorder_node
/**/recorder_node:
  ros__parameters:
    output: ""                      # bag directory (created; must be empty); "" = rosbag2_YYYY_MM_DD-HH_MM_SS
    topics: ["snake_head/goal", "snake_head/joint_trajectory", "snake_head/plan_status",
             "snake_head/backbone", "snake_head/plan_markers", "joint_states", "snake_head/stability",
             "snake_head/zmp", "snake_head/support_polygon", "snake_head/min_obstacle_distance",
             "snake_head/obstacles", "/clock", "snake_head/robot_markers"]
                                    # topics to record; relative names resolve in the node's namespace, the
                                    # bag holds the resolved ones
    all: false                      # record every topic that appears instead of `topics`
    compression: "zstd"             # MCAP chunk compression: zstd, lz4 or none
    max_bag_duration: 0.0           # s, span of the messages of one .mcap file; 0 = no split
    max_bag_size: 0                 # bytes, size of one .mcap file; 0 = no split
    queue_depth: 10000              # messages, queued per topic before the oldest is dropped
