# Parameters of the pybullet simulation node (ros2 run snake_head_sim sim_node --ros-args
# --params-file config/sim.yaml). The node reads its defaults from this file; every value can be
# overridden with -p name:=value. Read-only parameters are fixed at start-up; the ranges are
# enforced by rclpy. The robot itself (lengths, masses, limits) comes from robot.yaml only.
sim_node:
  ros__parameters:
    # --- world (read-only) ---
    robot_file: ""                  # path of the robot description; "" = config/robot.yaml
    gui: false                      # open pybullet's GUI instead of DIRECT
    time_step: 0.001                # s, fixed physics step (1 kHz)
    real_time_factor: 1.0           # 1, sim seconds per wall-clock second; 0 = as fast as possible
    gravity: 9.81                   # m/s^2, along -z
    lateral_friction: 0.8           # 1, Coulomb friction coefficient of the links and the ground
    solver_iterations: 50           # pybullet constraint-solver iterations per step
    initial_joint_positions: []     # rad, joint_1..joint_16 at start; [] = the rest configuration
    max_steps_per_tick: 100         # steps simulated per executor turn at most (keeps callbacks flowing)

    # --- joint control (read-only) ---
    pd_frequency: 20.0              # Hz, natural frequency of the joint-space PD loop (12 Hz let the
                                    # base yaw joints give 0.8 deg to the raised part's reaction and
                                    # a link brush a sphere in the demo; 20 Hz: 0.46 deg, d_min > 0)
    pd_damping_ratio: 1.0           # 1, damping ratio of the PD loop
    pd_min_stiffness: 30.0          # N m/rad, diagonal floor of the PD stiffness matrix
    pd_integral_time: 0.5           # s, integral action tau_I += Kp e dt / T_i (<= 30 % of the effort
                                    # limit): removes the static error the gravity model leaves; 0 = PD
    gravity_compensation: true      # add the gravity torques of the model/ground-support model
    contact_band: 0.001             # m, a box corner below this height above the ground supports
                                    # (= the planner's CONTACT_HEIGHT, tolerances.py: one contact model)
    model_period: 10                # steps between updates of the PD gains and gravity torques

    # --- outputs (read-only) ---
    joint_state_rate: 100.0         # Hz, /joint_states (position, velocity, effort)
    clock_rate: 100.0               # Hz, /clock (at most one message per physics step)
    stability_rate: 25.0            # Hz, /snake_head/stability, /zmp, /support_polygon
    stability_window: 0             # steps over which one ZMP / centre-of-pressure sample is taken; 0 = the
                                    # whole period: each sample is the mean over its 40 ms, every step
                                    # counted (a 2-step snapshot caught the contact solver's 1-4 ms
                                    # ringing, a ZMP 20-30 mm off for one step, at random: bench/sim_zmp.py)
    obstacle_distance_rate: 25.0    # Hz, /snake_head/min_obstacle_distance (only with obstacles)
    robot_markers_rate: 30.0        # Hz wall clock, /snake_head/robot_markers for viewers (<= 30; 0 = off)
    frame_id: "world"               # frame of the ZMP and polygon messages
    max_obstacles: 256              # spheres, most an obstacle set may hold (a larger set is refused)

    # --- topics (read-only) ---
    joint_trajectory_topic: "/snake_head/joint_trajectory"
    obstacles_topic: "/snake_head/obstacles"
    joint_states_topic: "/joint_states"
    stability_topic: "/snake_head/stability"
    zmp_topic: "/snake_head/zmp"
    support_polygon_topic: "/snake_head/support_polygon"
    min_obstacle_distance_topic: "/snake_head/min_obstacle_distance"
    clock_topic: "/clock"
    robot_markers_topic: "/snake_head/robot_markers"
    base_pose_topic: "/snake_head/base_pose"     # link_1's measured frame, with each joint state
    sim_status_topic: "/snake_head/sim_status"   # physics watchdog trips (ERROR), latched
