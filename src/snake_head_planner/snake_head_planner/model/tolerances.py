"""Every tolerance of "may the robot be here / move like this?", defined once with its reason.

:class:`~snake_head_planner.judge.acceptance.Acceptance` exposes these (and the margins, which are settings) to the
planner, the avoidance, the sim and the tests; the low-level geometry modules read the few
they need from here. Nothing else in the code base states one of these numbers.
"""

from __future__ import annotations

import math

# m. Touching is allowed, penetrating is not. Contact computed from exact geometry (the flat
# chain on the ground, two boxes meeting face to face) comes out as 0 up to round-off of
# ~1e-16 m; 1e-9 m is far below any mechanical tolerance.
CONTACT_TOL = 1e-9

# m. The sim's contact noise as the planner sees it: the forward kinematics of *measured*
# joint angles of a chain resting on the ground put its upper part up to 21 µm below the
# ground surface (40 readings at rest, 25 ms apart, pybullet at 1 kHz; the contact
# solver lets boxes sink 10-17 µm and the joints sag with it).
MEASURED_CONTACT_NOISE = 2.2e-5

# m. A *motion* may graze the ground by this much: between its samples where it lifts a link
# lying flat (the interpolated chain dips ~1e-7 m there), and at its start, which is a measured
# state: about 5x the measured contact noise, still far below a link's 43 mm section (a
# 10 µm tolerance refuses 2 of 5 goals from rest in a fresh sim).
GROUND_GRAZE = 5.0 * MEASURED_CONTACT_NOISE

# rad. Angles meant to sit on a limit (the modified fit's active bounds, the quintic through
# them, a trajectory message's float round trip) land a few ulp beyond it; 1e-9 rad is far
# below any real violation. The planner's checks and the sim's trajectory gate both use it.
JOINT_LIMIT_TOL = 1e-9

# rad. A *measured* angle this far beyond a joint limit is taken as on it (clipped before
# planning): a joint planned onto its limit (the modified fit's active bounds) is tracked by the
# sim with a tiny overshoot — 3.1e-7 rad in the 10-minute soak, which then refused every later
# goal ("leaves the joint limits by 3.1e-07 rad at t = 0.00 s"). Far below any real violation.
MEASURED_JOINT_TOL = 1e-3

# m. A chain point (on the link centre line) this close to the base plane z = 0 rests on the
# ground and widens the support polygon; a link lying flat has its centre line exactly there,
# a raised one leaves it at once.
CONTACT_HEIGHT = 1e-3

# m. Hysteresis of the contact model for a measured start state: a chain point measured within
# this height of the base plane is taken as resting on the ground (the sim's contact solver
# says so: after an executed goal joint 9 read 2.1 mm up by the planner's kinematics while the
# sim still had it on the ground), and keeps that support along a motion until it has risen
# CONTACT_HEIGHT above where it was measured. About 2x the largest gap seen.
CONTACT_HOLD = 5e-3

# m. A link resting on the ground (within CONTACT_HOLD) may move this far along it over the
# samples on which it rests: enough for a link pivoting up about its end (its far end moves
# 0.14 mm by the time it is 5 mm up), far below the drag that slides the base (ground_contact).
SLIDE_TOL = 1e-3

# m. A motion lifting links off the ground keeps the centre of mass this much further inside the
# support polygon than the planner's margin: where the last resting links leave the ground their
# load passes to the base in one jolt, and the sim's ZMP (by momentum rates, one 40 ms window)
# dropped 24 mm below the CoM margin there (bench/reach.py, part track).
LIFT_MARGIN = 0.015

# 1. Share of the acceleration limit for the segments of a joint-space motion where links rest on
# the ground (the lift off it, the set-down onto it): joint 9's lift-off from rest makes a
# ZMP transient in the sim that the quasi-static model does not see (~20 mm at the full
# 2 rad/s^2, 0.6-1.3 mm of margin left). Measured with whole-period ZMP samples at their worst
# phase (bench/sim_zmp.py, the demo's approach from rest): share 0.5 keeps 1.3 mm, 0.35 4.6 mm,
# 0.3 6.2 mm, 0.25 7.8 mm, 0.2 9.9 mm; the approach takes 13.6 / 15.3 / 16.1 / 17.2 / 18.7 s
# (10.95 s at the full limit). 0.25: a margin like the planned 5 mm for 3.7 s more than 0.5.
CONTACT_ACCELERATION_SHARE = 0.25

# m. The head tip may miss its goal by this much, and the head link be this far off the goal
# tangent (rad), before the goal is head_unreachable: the modified fit holds the head pose as a
# constraint within them (2 deg moves the tip of the 46 mm head link by 1.6 mm, about the 1 mm
# allowed the tip). The planner node's head_tolerance and head_angle_tolerance parameters and the
# plan / trajectory commands' options default to these.
HEAD_TOLERANCE = 1e-3
HEAD_ANGLE_TOLERANCE = math.radians(2.0)

# m. How much closer to a sphere the executed motion comes than the planned one: the demo's sim
# d_min fell 1.2-1.5 mm below the plan's at waypoint g1 (the joints lag their reference under the
# raised part's load). The planner node's tracking_allowance parameter defaults to the largest.
TRACKING_ALLOWANCE = 1.5e-3

# 1. How much farther from the centre of mass the executed ZMP swings than the planned one: the
# plan's ZMP (Eqs. 29-42) is that of the rigid chain on a fixed base, while the sim's base joints
# give under the raised part's reaction (the tail lifts ~1 mm) and its joints lag; where the plan's
# ZMP swung 9 mm from the CoM, the sim's swung 14 mm. Measured on the 54 motions of two demo runs
# (stability samples against the plan over the same 40 ms windows): the smallest factor that made
# the scaled plan a lower bound of the sim's ZMP margin was 1.07-1.71, 1.97 and 2.02 (waypoint g1).
# The planner node's zmp_dynamic_factor parameter defaults to 2.
ZMP_DYNAMIC_FACTOR = 2.0

# m. A motion from a measured state settles the base onto the planned arc: joints 1-7 move by
# the sim's tracking error of the resting base (1.3 mrad at joint 2 after sixteen goals in
# test_goal_sequence: its joint 8 moves 0.5 mm). A settle that moves no point of the base (tail,
# joints 1-8) farther than a resting link may slide (SLIDE_TOL) is the base itself moving, not
# links a motion drags along the resting base: the friction check judges such a motion with
# joints 1-7 held at the start (the base corners otherwise count as sliding, the resting part
# shrinks to link 1, and the friction use reached 99x). Larger base moves are judged as they are.
BASE_SETTLE = SLIDE_TOL

# m, l_t of Algorithm 1 (the paper's Sec. 4.2): d_min = d - r_i - R - l_t.
TOLERANCE_LENGTH = 1e-4

__all__ = ["BASE_SETTLE", "CONTACT_ACCELERATION_SHARE", "CONTACT_HEIGHT", "CONTACT_HOLD", "CONTACT_TOL", "GROUND_GRAZE",
           "HEAD_ANGLE_TOLERANCE", "HEAD_TOLERANCE", "JOINT_LIMIT_TOL", "LIFT_MARGIN", "MEASURED_CONTACT_NOISE",
           "MEASURED_JOINT_TOL", "SLIDE_TOL", "TOLERANCE_LENGTH", "TRACKING_ALLOWANCE",
           "ZMP_DYNAMIC_FACTOR"]
