# snake_head robot description: Table I of the paper (Robotica, doi 10.1017/S0263574720000533).
# The one source of truth for the planner, the URDF the sim loads, the stability model and the
# tests. Units: metres, kilograms, radians unless a key says otherwise.
#
# Chain: link_1 (tail) - joint_1 - link_2 - ... - joint_16 - link_17 (head).
# Joint i joins link i (parent) to link i+1 (child) and sits at the far end of link i.
#
# Link frames: x along the link axis (tail -> head), z "up" when the chain lies straight on the
# ground with zero joint angles, y = z cross x (to the link's left). Zero joint angles give a
# straight chain along the tail link's x axis.
#
# Joint sign conventions (right-hand rule about the joint axis given in the parent link frame):
#   pitch joints (odd, axis -y): a positive angle raises the child link (nose up) when the
#     parent lies flat;
#   yaw joints (even, axis +z): a positive angle turns the child link to the left
#     (counter-clockwise seen from the parent's +z).
robot:
  name: snake_head
  modules: 16
  module_mass: 0.2            # kg, one module (Table I)
  module_length: 0.0865       # m, one module's link length (Table I)
  module_section: [0.043, 0.043]   # m, box cross-section (width along y, height along z)
  link_lengths:               # m, link_1 (tail) ... link_17 (head); sum 1.384 m
    [0.0405, 0.0865, 0.0865, 0.0865, 0.0865, 0.0865, 0.0865, 0.0865, 0.0865,
     0.0865, 0.0865, 0.0865, 0.0865, 0.0865, 0.0865, 0.0865, 0.046]
  # Link masses follow the module's linear density (0.2 kg / 0.0865 m): links 2..16 weigh
  # 0.2 kg, the tail and head links share one module's mass by length (0.0405 + 0.046 =
  # 0.0865 m), so the 17 links weigh 3.2 kg in all (Table I). Each link is a uniform solid box.
  mass_model: linear_density
  base_links: 8               # links 1..8 form the base part (0.646 m); 9..17 the upper part
  joint_limit_deg: 99         # deg, symmetric limit of every joint (Table I)
  joint_effort_limit: 5.0     # N m: stable planner poses need up to 4.2 N m (joint_9), see urdf.py
  joint_velocity_limit: 3.0   # rad/s, hardware-style limit used by URDF and planner defaults
  # rad/s^2, hardware-style limit: the sim refuses trajectories beyond it (with the velocity
  # limit, over the whole reference including the catch-up from its current reference to the
  # first point, ~3 rad/s^2 for 1 mrad in 45 ms); the planner plans at 2 rad/s^2 (planner.yaml)
  joint_acceleration_limit: 30.0
  joint_types: [pitch, yaw]   # repeated: joint_1 pitch, joint_2 yaw, joint_3 pitch, ...
  axes:                       # joint axis in the parent link frame, by joint type
    pitch: [0.0, -1.0, 0.0]
    yaw: [0.0, 0.0, 1.0]
  link_envelope_radius: 0.0304  # m, cylinder enveloping a link for obstacle avoidance (Sec. 4.2)

# Where the robot lies in the world frame (z up, base centre line in z = 0). The base backbone
# is a planar arc (Eqs. 6-7, central angle pi, r = l / pi) that starts at the tail point and
# turns to the left; the tail link lies along the arc tangent at s_1 (the end of link 1). These
# defaults reproduce the paper's Section 4.2 base points (reference.yaml base_link_end_points).
base:
  tail_position: [0.0, -0.0405, 0.0]   # m, the tail tip of link_1
  tail_link_heading_deg: 90.0          # deg from +x about +z: direction of link_1 (here +y)
  turn: left                           # left (counter-clockwise seen from +z) or right
  central_angle: 3.141592653589793     # rad, pi maximises the enclosed area (Eq. 7)

ground:
  surface_z: -0.0215          # m, ground surface: half the module height below the centre line
  # 1, Coulomb friction coefficient between a link and the ground (the planner's slip check
  # and the sim's contacts:
  # pybullet multiplies the two bodies' coefficients, so the links get this value, the ground
  # plane 1). 0.5 is pybullet's default, e.g. rubber-tracked modules on a
  # smooth floor.
  friction: 0.5

# Rest configuration: the base arc discretized with the upper part lying straight along the
# base arc's end tangent on the ground (joint angles in rad, joint_1 .. joint_16). Computed by
# the planner from the base arc when this key is null.
rest_joint_positions: null
