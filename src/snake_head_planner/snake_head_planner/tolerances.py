"""Every tolerance of "may the robot be here / move like this?", defined once with its reason.

:class:`~.acceptance.Acceptance` exposes these (and the margins, which are settings) to the
planner, the avoidance, the sim and the tests; the low-level geometry modules read the few
they need from here. Nothing else in the code base states one of these numbers.
"""

from __future__ import annotations

# m. Touching is allowed, penetrating is not. Contact computed from exact geometry (the flat
# chain on the ground, two boxes meeting face to face) comes out as 0 up to round-off of
# ~1e-16 m; 1e-9 m is far below any mechanical tolerance.
CONTACT_TOL = 1e-9

# m. A *motion* may graze the ground by this much between its samples where it lifts a link
# lying flat (the interpolated chain dips ~1e-7 m there); far below any contact model's slop.
GROUND_GRAZE = 1e-5

# rad. Angles meant to sit on a limit (the modified fit's active bounds, the quintic through
# them, a trajectory message's float round trip) land a few ulp beyond it; 1e-9 rad is far
# below any real violation. The planner's checks and the sim's trajectory gate both use it.
JOINT_LIMIT_TOL = 1e-9

# m. A chain point (on the link centre line) this close to the base plane z = 0 rests on the
# ground and widens the support polygon; a link lying flat has its centre line exactly there,
# a raised one leaves it at once.
CONTACT_HEIGHT = 1e-3

# m, l_t of Algorithm 1 (the paper's Sec. 4.2): d_min = d - r_i - R - l_t.
TOLERANCE_LENGTH = 1e-4

__all__ = ["CONTACT_HEIGHT", "CONTACT_TOL", "GROUND_GRAZE", "JOINT_LIMIT_TOL", "TOLERANCE_LENGTH"]
