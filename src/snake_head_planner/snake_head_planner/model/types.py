"""Shape aliases for the planning core (documentation only; numpy does not check them)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Vec3 = FloatArray  # (3,) metres or unit vector
Points = FloatArray  # (N, 3) metres
ControlPoints = FloatArray  # (h + 1, 3) metres, Bézier control points P0..Ph
JointVector = FloatArray  # (16,) radians, joint_1 .. joint_16
Frames = FloatArray  # (..., 17, 4, 4) homogeneous link frames in the world frame
