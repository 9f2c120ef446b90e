# The obstacle scenario of the paper's Section 4.2 (Figs. 20-22), planned offline by
# `snake-head scenario config/scenarios/paper_obstacles.yaml [--no-avoidance] [--plot PNG]`.
# Units: metres, radians. World frame: z up, base centre line in z = 0 (SPEC section 2).
#
# Spheres: the three spheres of Sec. 4.2 (radius 0.05 m, centres as printed in the paper;
# surface gaps 6.8 cm between 1 and 2, 7.2 cm between 1 and 3 and between 2 and 3). The link
# envelope is 0.0304 m (config/robot.yaml), so a link crossing the gap 1-2 at its middle clears
# each sphere by 3.5 mm at most, the gap 1-3 by 5.5 mm.
#
# Robot: config/robot.yaml's default base placement, whose base chain reproduces the paper's
# base link end points (base_points below, checked on load within 1 cm).
#
# Waypoints (head tip and end tangent), like Fig. 21: the head, raised in front of the spheres
# (a), comes down through three intermediate states (b, c, d) to the gap between sphere 1 and
# sphere 2 (e), passes the head through it (f1-f8), draws back (g1-g4), moves over to the gap
# between sphere 1 and sphere 3 (h, i) and passes through that one (j1-j8). The tangent
# throughout is d = (0.1947, 0.9809, 0): the unit normal of the plane of the three centres
# (horizontal to 0.01 deg), pointing from the open side of the half-disc base (y < 0) towards
# the base, where the centre of mass stays inside the support polygon. Passing positions lie on
# the gap middles g12 = (s1 + s2) / 2 and g13 = (s1 + s3) / 2 plus multiples of d.
#
# Without avoidance the quartic's links 15-16 touch sphere 1 once the tip is more than ~14 cm
# past either gap (f7, f8, j5-j8: d_min down to -32 mm); with avoidance (degree elevation,
# Algorithm 1) every keyframe clears all spheres (d_min > 0) and is valid.
name: paper_obstacles
description: >
  Section 4.2 of the paper: the head passes through the gap between sphere 1 and sphere 2,
  then through the gap between sphere 1 and sphere 3.
robot: null                 # null: config/robot.yaml
max_joint_jump: 0.4         # rad (23 deg), largest joint change between consecutive keyframes
base_points:                # m, reference.yaml base_link_end_points: tail, joints 1..8
  - [0, -0.0405, 0]
  - [0, 0, 0]
  - [0, 0.0865, 0]
  - [-0.06412, 0.1446, 0]
  - [-0.1282, 0.2026, 0]
  - [-0.2143, 0.194, 0]
  - [-0.3004, 0.1855, 0]
  - [-0.3518, 0.1159, 0]
  - [-0.40322, 0.04637, 0]
spheres:
  - {id: 1, centre: [-0.281767, 0.035917, 0.319962], radius: 0.05}
  - {id: 2, centre: [-0.116983, 0.00319943, 0.319914], radius: 0.05}
  - {id: 3, centre: [-0.199326, 0.0195819, 0.469938], radius: 0.05}
waypoints:
  - {name: a,   position: [-0.2383, -0.1766, 0.5199], tangent: [0.1947, 0.9809, 0.0000]}  # initial state: head raised in front of the spheres
  - {name: b,   position: [-0.2325, -0.1472, 0.4599], tangent: [0.1947, 0.9809, 0.0000]}  # intermediate state 1
  - {name: c,   position: [-0.2247, -0.1080, 0.3999], tangent: [0.1947, 0.9809, 0.0000]}  # intermediate state 2
  - {name: d,   position: [-0.2188, -0.0785, 0.3499], tangent: [0.1947, 0.9809, 0.0000]}  # intermediate state 3
  - {name: e,   position: [-0.2111, -0.0393, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # head at the gap between sphere 1 and 2
  - {name: f1,  position: [-0.2052, -0.0099, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-2, tip 30 mm before the plane of the centres
  - {name: f2,  position: [-0.1994, 0.0196, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-2, tip in the plane of the centres
  - {name: f3,  position: [-0.1935, 0.0490, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-2, tip 30 mm past the plane of the centres
  - {name: f4,  position: [-0.1877, 0.0784, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-2, tip 60 mm past the plane of the centres
  - {name: f5,  position: [-0.1818, 0.1078, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-2, tip 90 mm past the plane of the centres
  - {name: f6,  position: [-0.1760, 0.1373, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-2, tip 120 mm past the plane of the centres
  - {name: f7,  position: [-0.1702, 0.1667, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-2, tip 150 mm past the plane of the centres
  - {name: f8,  position: [-0.1643, 0.1961, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-2, tip 180 mm past the plane of the centres
  - {name: g1,  position: [-0.1760, 0.1373, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # back out of the gap 1-2, tip 120 mm past the plane
  - {name: g2,  position: [-0.1877, 0.0784, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # back out of the gap 1-2, tip 60 mm past the plane
  - {name: g3,  position: [-0.1994, 0.0196, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # back out of the gap 1-2, tip in the plane
  - {name: g4,  position: [-0.2111, -0.0393, 0.3199], tangent: [0.1947, 0.9809, 0.0000]}  # back out of the gap 1-2, tip 60 mm before the plane
  - {name: h,   position: [-0.2316, -0.0352, 0.3574], tangent: [0.1947, 0.9809, 0.0000]}  # over to the gap between sphere 1 and 3
  - {name: i,   position: [-0.2522, -0.0311, 0.3950], tangent: [0.1947, 0.9809, 0.0000]}  # head at the gap 1-3
  - {name: j1,  position: [-0.2464, -0.0017, 0.3950], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-3, tip 30 mm before the plane of the centres
  - {name: j2,  position: [-0.2405, 0.0277, 0.3950], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-3, tip in the plane of the centres
  - {name: j3,  position: [-0.2347, 0.0572, 0.3950], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-3, tip 30 mm past the plane of the centres
  - {name: j4,  position: [-0.2289, 0.0866, 0.3950], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-3, tip 60 mm past the plane of the centres
  - {name: j5,  position: [-0.2230, 0.1160, 0.3950], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-3, tip 90 mm past the plane of the centres
  - {name: j6,  position: [-0.2172, 0.1455, 0.3950], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-3, tip 120 mm past the plane of the centres
  - {name: j7,  position: [-0.2113, 0.1749, 0.3950], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-3, tip 150 mm past the plane of the centres
  - {name: j8,  position: [-0.2055, 0.2043, 0.3950], tangent: [0.1947, 0.9809, 0.0000]}  # through the gap 1-3, tip 180 mm past the plane of the centres
