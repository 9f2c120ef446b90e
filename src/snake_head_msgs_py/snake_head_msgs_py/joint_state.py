"""Joint states on ``/joint_states``: ``sensor_msgs/JointState`` ↔ arrays (rad, rad/s, N·m).

The decoder accepts joints in any order and returns them in the order the caller
expects, refusing unknown and missing names. Used by the trajectory codec as well.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sensor_msgs.msg import JointState

from snake_head_msgs_py.shapes import FloatArray

from . import _checks
from .stamps import make_header


def joint_order(names: Sequence[str], expected: Sequence[str] | None, what: str) -> np.ndarray:
    """Return the index into ``names`` of every name of ``expected`` (identity when None).

    Raises ``ValueError`` naming the unknown and the missing joints.
    """
    actual = _checks.names_tuple(names, f"{what} joint names")
    if expected is None:
        return np.arange(len(actual))
    wanted = _checks.names_tuple(expected, "expected joint names")
    unknown = [n for n in actual if n not in wanted]
    missing = [n for n in wanted if n not in actual]
    if unknown or missing:
        raise ValueError(f"{what} joint names do not match: unknown {unknown}, missing {missing}")
    index = {n: i for i, n in enumerate(actual)}
    return np.array([index[n] for n in wanted], dtype=np.int64)


def joint_state_to_msg(
    names: Sequence[str],
    positions: object,
    velocities: object | None = None,
    efforts: object | None = None,
    stamp_ns: int = 0,
) -> JointState:
    """Encode a joint state: ``positions`` (J,) rad, ``velocities`` (J,) rad/s or None,
    ``efforts`` (J,) N·m or None, stamped ``stamp_ns`` (ns); header frame_id is empty."""
    joint_names = _checks.names_tuple(names, "joint state joint names")
    n = len(joint_names)
    msg = JointState(header=make_header(stamp_ns, ""), name=list(joint_names))
    msg.position = _checks.float_array(positions, "joint state positions", (n,)).tolist()
    if velocities is not None:
        msg.velocity = _checks.float_array(velocities, "joint state velocities", (n,)).tolist()
    if efforts is not None:
        msg.effort = _checks.float_array(efforts, "joint state efforts", (n,)).tolist()
    return msg


def joint_state_from_msg(
    msg: JointState, expected_names: Sequence[str] | None = None
) -> tuple[FloatArray, FloatArray | None]:
    """Decode ``(positions (J,) rad, velocities (J,) rad/s or None)``, ordered as ``expected_names``.

    With ``expected_names`` None the message's own order is kept. Velocities are None
    when the message has none. Raises ``ValueError`` for unknown, missing or repeated
    joints, arrays whose length differs from the names', and NaN/inf positions or
    velocities. Efforts are not returned; only their length is checked.
    """
    order = joint_order(msg.name, expected_names, "joint state")
    n = len(msg.name)
    for field, values in (("position", msg.position), ("velocity", msg.velocity), ("effort", msg.effort)):
        if len(values) != n and not (field != "position" and len(values) == 0):
            raise ValueError(f"joint state has {n} names but {len(values)} {field} values")
    positions = _checks.float_array(msg.position, "joint state positions", (n,))[order]
    velocities = None
    if len(msg.velocity):
        velocities = _checks.float_array(msg.velocity, "joint state velocities", (n,))[order]
    return positions, velocities
