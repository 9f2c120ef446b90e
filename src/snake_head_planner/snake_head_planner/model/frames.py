"""TF frame names of the robot's links: robots that share one ``/tf`` prefix them (``robot1/link_1``),
as robot_state_publisher's ``frame_prefix`` does. No ROS here: the sim core and its settings use it."""

from __future__ import annotations

import re
from collections.abc import Sequence

_PREFIX = re.compile(r"([A-Za-z_][A-Za-z0-9_]*/?)*")


def frame_prefix(value: str) -> str:
    """``value`` checked as a TF frame prefix: "" or tokens of letters, digits and ``_`` (none
    starting with a digit) joined by ``/``, no leading ``/`` (tf2 frame ids have none), e.g.
    ``robot1/``. ValueError naming the rule."""
    if not isinstance(value, str) or not _PREFIX.fullmatch(value) or "//" in value:
        raise ValueError(f"frame prefix must be empty or like 'robot1/' (tokens of letters, digits and _, "
                         f"joined by /, no leading /), got {value!r}")
    return value


def link_frame_ids(link_names: Sequence[str], prefix: str = "") -> tuple[str, ...]:
    """The TF frame ids of the links: each link name after ``prefix`` (:func:`frame_prefix`)."""
    prefix = frame_prefix(prefix)
    return tuple(prefix + n for n in link_names)
