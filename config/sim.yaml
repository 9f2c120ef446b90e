# Parameters of the pybullet simulation node (ros2 run snake_head_sim sim_node --ros-args
# --params-file config/sim.yaml); every value can be overridden with -p name:=value.
# Read-only parameters are fixed at start-up; the ranges are enforced by rclpy. The robot itself
# (lengths, masses, limits) comes from robot.yaml only.
# Generated from snake_head_sim/node/sim_params.py: ./dev run snake-head parameters sim_node
/**/sim_node:
  ros__parameters:
    # --- world (read-only) ---
    robot_file: ""                  # path of the robot description; "" = config/robot.yaml
    gui: false                      # open pybullet's GUI instead of DIRECT
    time_step: 0.001                # s, fixed physics step (1 kHz)
    real_time_factor: 1.0           # 1, sim seconds per wall-clock second; 0 = as fast as possible
    gravity: 9.81                   # m/s^2, gravitational acceleration along -z
    solver_iterations: 50           # pybullet constraint-solver iterations per step
    initial_joint_positions: []     # rad, joint_1..joint_16 at start; [] = the rest configuration
    max_steps_per_tick: 100         # steps, simulated per executor turn at most (keeps callbacks flowing)

    # --- joint control (read-only) ---
    pd_frequency: 20.0              # Hz, natural frequency of the joint-space PD loop
    pd_damping_ratio: 1.0           # 1, damping ratio of the PD loop
    pd_min_stiffness: 30.0          # N m/rad, diagonal floor of the PD stiffness matrix
    pd_integral_time: 0.5           # s, integral action tau_I += Kp e dt / T_i: removes the static error the
                                    # gravity model leaves; 0 = a pure PD
    gravity_compensation: true      # add the gravity torques of the model and its ground-support model
    contact_band: 0.001             # m, a box corner below this height above the ground supports
    model_period: 10                # steps, between updates of the PD gains and gravity torques

    # --- outputs (read-only) ---
    joint_state_rate: 100.0         # Hz, rate of /joint_states (position, velocity, effort)
    clock_rate: 100.0               # Hz, rate of /clock (at most one message per physics step)
    stability_rate: 25.0            # Hz, rate of the stability, ZMP and support polygon messages
    stability_window: 0             # steps, over which one ZMP / centre-of-pressure sample is taken; 0 = the
                                    # whole period between samples
    obstacle_distance_rate: 25.0    # Hz, rate of the min obstacle distance (only with obstacles)
    robot_markers_rate: 30.0        # Hz, wall-clock rate of the robot link-box markers for viewers; 0 = none
    frame_id: "world"               # frame of the ZMP and polygon messages
    frame_prefix: ""                # prefix of the robot's link frames on /tf, as robot_state_publisher's
                                    # frame_prefix (e.g. robot1/ when robots share /tf): the sim publishes
                                    # <prefix>link_i, the planner takes goals in them; sim and planner of one
                                    # robot need the same
    max_obstacles: 256              # spheres, most an obstacle set may hold (a larger set is refused)
    max_trajectory_points: 12000    # points, most points a joint trajectory may hold (a longer one is refused
                                    # before it is decoded)
