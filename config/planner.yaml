# Parameters of the planner node (ros2 run snake_head_planner planner_node --ros-args
# --params-file config/planner.yaml); every value can be overridden with -p name:=value.
# Read-only parameters are fixed at start-up; the ranges are enforced by rclpy. use_sim_time
# (rclpy's own) stamps and splices on the sim's /clock: -p use_sim_time:=true.
# Generated from snake_head_planner/motion/planner_params.py: ./dev run snake-head parameters planner_node
/**/planner_node:
  ros__parameters:
    # --- robot and backbone (read-only) ---
    robot_file: ""                  # path of the robot description; "" = config/robot.yaml
    frame_prefix: ""                # prefix of the robot's link frames on /tf, as robot_state_publisher's
                                    # frame_prefix (e.g. robot1/ when robots share /tf): the sim publishes
                                    # <prefix>link_i, the planner takes goals in them; sim and planner of one
                                    # robot need the same
    method: "auto"                  # discretization: auto | curvature_torsion | modified
    energy_threshold: 2.25          # 1/m, E_t: local energy above which "modified" is used (Eq. 23)
    window: 3                       # links, m0, fitted together by the modified method (the upper part has 9)
    k: 0.0                          # m, predefined |P4 - P3| picking the arc-length root; 0 = a quarter of
                                    # the upper part

    # --- trajectory ---
    joint_velocity_limit: 1.0       # rad/s, every joint (the robot's hardware limit is robot.yaml's)
    joint_acceleration_limit: 2.0   # rad/s^2, every joint
    keyframe_spacing: 0.1           # m, head-tip path between planned keyframes
    keyframe_angle: 0.35            # rad, head-tangent turn between planned keyframes
    check_dt: 0.02                  # s, dense sampling for the limit, ZMP and collision checks
    output_dt: 0.05                 # s, spacing of the published trajectory points
    zmp_margin: 0.005               # m, smallest planned ZMP (and keyframe CoM) distance inside the support
                                    # polygon
    zmp_dynamic_factor: 2.0         # 1, the planned ZMP's swing away from the CoM is scaled by this before
                                    # zmp_margin is tested (the executed ZMP swings farther: joint lag, a base
                                    # that gives); 1 = the rigid model of Eqs. 29-42
    max_slowdown: 8.0               # 1, largest time stretch the ZMP may ask before a goal is refused
    replan_lead: 0.3                # s, a goal while moving splices onto the running trajectory this far
                                    # ahead (and a standing start begins this far ahead)

    # --- reaching the goal ---
    head_tolerance: 0.001           # m, the head tip must end this close to the goal, else head_unreachable
    # rad, the head link this close to the goal tangent, else head_unreachable
    head_angle_tolerance: 0.03490658503988659
    joint_space: true               # when the head path is refused (unstable, ground, collisions): plan in
                                    # joint space (OMPL)
    planning_work: 80000            # state checks, budget of the joint-space planner (lifts, OMPL RRTConnect
                                    # over joints 8-16, set-down): the same goal and seed give the same path
                                    # on an idle and a busy machine; used up -> no_path
    planning_time: 30.0             # s, wall-clock safety cap of the joint-space planner (an overloaded
                                    # machine; its budget is planning_work)
    seed: 1                         # random seed of the joint-space planner: the same goal gives the same
                                    # path

    # --- robot state and goal streams ---
    max_state_age: 0.5              # s, steady clock, oldest joint state a goal may be planned from; none
                                    # that fresh -> the goal is refused (no_state)
    correction_tolerance: 0.003     # m, a motion that ends (settled 0.3 s) with the head farther than this
                                    # from its goal (measured joints at the measured base pose) is re-aimed
                                    # once; 0 = never
    min_goal_hold: 0.5              # s, steady clock, a goal that became motion runs this long before the
                                    # next (newest) goal is planned; goals waiting meanwhile are superseded

    # --- execution ---
    execution: "topic"              # how trajectories reach the robot: topic (the joint_trajectory topic,
                                    # answers on sim_status) | action (a control_msgs/FollowJointTrajectory
                                    # goal to the follow_joint_trajectory action server, answers from the
                                    # action; ~/cancel cancels it)
    action_timeout: 5.0             # s, execution = action: a trajectory waits this long for the action
                                    # server (and for its answer to the goal) before its goal is refused
                                    # no_executor

    # --- obstacles ---
    avoidance: true                 # plan around sphere obstacles and refuse motions that touch them
    obstacle_clearance: 0.0         # m, smallest accepted d_min (link envelope to sphere surface)
    tracking_allowance: 0.0015      # m, added to obstacle_clearance for the tracking error: accepted plans
                                    # keep d_min above their sum
    max_obstacles: 256              # spheres, most an obstacle set may hold (a larger set is refused)
