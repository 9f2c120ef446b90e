# The paper's reference figures the test suite checks against, copied into the project so that
# the suite runs on any machine (no path outside the repository is ever read). Source: Robotica,
# doi 10.1017/S0263574720000533, "Head-Raising Method of Snake Robots Based on the Bezier Curve";
# each block names the section, table or figure it comes from. Units: m, kg, rad unless noted.

robot:                      # Table I
  modules: 16               # 16 single-DOF joints, 17 links
  module_size: [0.043, 0.043, 0.0865]
  module_mass: 0.2
  total_mass: 3.2
  total_length: 1.384
  link_lengths:             # link 1 = start (tail) link, link 17 = head link
    first: 0.0405
    middle: 0.0865          # links 2..16
    head: 0.046
  joint_limit_deg: 99
  joint_axes: "odd joints pitch, even joints yaw; each axis turned 90 deg from the previous (Fig. 2)"
  base_links: 8             # links 1..8 form the base part; upper part = links 9..17 (0.738 m)
  link_envelope_radius: 0.0304   # Sec. 4.2, radius of the cylinder enveloping a link

base_arc:
  central_angle: 3.141592653589793   # theta = pi maximises the enclosed area S (Eq. 7)
  radius_formula: "r = l / theta, l = sum of base link lengths"

# Section 4.2: positions of the end points of the base links in the world frame used for
# the obstacle scenario (tail point first, then joints 1..8). A default robot placement
# should reproduce these when the base arc is discretized.
base_link_end_points:
  - [0, -0.0405, 0]
  - [0, 0, 0]
  - [0, 0.0865, 0]
  - [-0.06412, 0.1446, 0]
  - [-0.1282, 0.2026, 0]
  - [-0.2143, 0.194, 0]
  - [-0.3004, 0.1855, 0]
  - [-0.3518, 0.1159, 0]
  - [-0.40322, 0.04637, 0]

obstacle_scenario:          # Section 4.2, Figs. 20-23
  sphere_radius: 0.05
  spheres:
    - [-0.281767, 0.035917, 0.319962]
    - [-0.116983, 0.00319943, 0.319914]
    - [-0.199326, 0.0195819, 0.469938]
  gaps_between_surfaces: {s1_s2: 0.068, s1_s3: 0.072, s2_s3: 0.072}
  tolerance_length: 0.0001
  story: >
    The head approaches the spheres through three intermediate Bezier states, passes the gap
    between sphere 1 and sphere 2, then the gap between sphere 1 and sphere 3. Collisions are
    avoided by elevating the quartic to degree 5 and moving the new control point (Algorithm 1).
    d_min (min over links and spheres of d - r_i - R_j - l_t) stays > 0 with avoidance and
    drops <= 0 without it (Fig. 22). Planned and tracked ZMP stay inside the support polygon (Fig. 23).
  controller: "PD with gravity compensation, joint space"

discretization:
  example_small_shape_change_error: 0.00568705     # Fig. 7(a), Eq. 17
  example_large_shape_change_error: 0.0530048      # Fig. 7(b), unmodified method
  example_large_shape_change_modified: 0.0106609   # Fig. 11, modified method, Et = 2.25 1/m, m0 = 3
  energy_threshold_default: 2.25
  window_m0: 3
  threshold_study:                                  # Sec. 3.2, Fig. 17
    curves: 32580
    levels: 20
    threshold_range: [2.01563, 15666600]
    small_variation_below_log10: 1.03
    error_plateau_above_log10: 3.21
    error_plateau_max: 0.3649

workspace:                  # Sec. 3.1
  hemisphere_grid_points_n0: 15708
  hemisphere_radius_r0: 0.738
  direction_sphere_radius_r1: 0.01
  directions_n1: 20
  curves_sampled: 314160
  curves_valid: 75160
  validity: "no self-collision; CoM inside support polygon; upper part clear of the ground"
  hull_volume_bezier_m3: 0.1991
  hull_volume_spiral_m3: 0.00023985
  spiral_parameters: {a: 14.7, b: 1, c: 48.5, t1: 1552, t2: 1555.1, t3: 1567.7, phi0: 1.6022, phi_base: 3.141592653589793, n_c: 2.5}
