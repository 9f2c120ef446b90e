"""Shape aliases for the codecs (documentation only; numpy does not check them)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
Vec2 = FloatArray  # (2,) metres, ground-plane (x, y) in the world frame
Vec3 = FloatArray  # (3,) metres, or a unit vector
Quaternion = FloatArray  # (4,) unit quaternion in ROS order (x, y, z, w)
Points = FloatArray  # (N, 3) metres
Polygon2 = FloatArray  # (K, 2) metres, ground-plane vertices, counter-clockwise seen from +z
JointMatrix = FloatArray  # (N, J): N samples of J joints, rad, rad/s or rad/s^2
