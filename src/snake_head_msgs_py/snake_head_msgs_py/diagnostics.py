"""``/diagnostics``: each node's health as ``diagnostic_msgs/DiagnosticArray``.

The convention of ``diagnostic_updater``, so that rqt_robot_monitor, the diagnostic aggregator
and Foxglove's Diagnostics panel show the suite: one array at 1 Hz and whenever a status's level
or message changes, on the absolute topic ``/diagnostics`` (:data:`.topics.DIAGNOSTICS`); a status's ``name`` is
``"<node>: <task>"``, its ``hardware_id`` the robot's name, its ``values`` the task's figures as
text. Per-goal results are not health: they stay on ``plan_status`` (:mod:`.plan_status`).
No rclpy here; the nodes own the timer.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

DIAGNOSTICS_PERIOD_S = 1.0
"""Steady seconds between arrays when nothing changes (diagnostic_updater's default)."""

OK, WARN, ERROR, STALE = 0, 1, 2, 3
"""DiagnosticStatus's levels (the message holds them as one byte each)."""


@dataclass(frozen=True)
class Health:
    """One task's health: ``level`` OK / WARN / ERROR / STALE, a one-line ``message`` and its figures."""

    name: str
    level: int
    message: str
    values: Mapping[str, object] = field(default_factory=dict)


def _text(value: object) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def diagnostics_to_msg(healths: Sequence[Health], stamp_ns: int, hardware_id: str) -> DiagnosticArray:
    """The array of ``healths`` stamped ``stamp_ns`` (the node's clock)."""
    stamp_ns = max(int(stamp_ns), 0)
    header = Header(stamp=Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000))
    return DiagnosticArray(header=header, status=[
        DiagnosticStatus(level=bytes([h.level]), name=h.name, message=h.message, hardware_id=hardware_id,
                         values=[KeyValue(key=k, value=_text(v)) for k, v in h.values.items()])
        for h in healths
    ])


def diagnostics_from_msg(msg: DiagnosticArray) -> list[Health]:
    """The healths of an array (values as the text they were sent as)."""
    return [Health(s.name, s.level[0], s.message,
                   {kv.key: kv.value for kv in s.values}) for s in msg.status]


class DiagnosticsCadence:
    """When to send: every :data:`DIAGNOSTICS_PERIOD_S` steady seconds, and at once when a
    status's level or message differs from the last one sent."""

    def __init__(self, period_s: float = DIAGNOSTICS_PERIOD_S) -> None:
        self.period_s = float(period_s)
        self._sent_at = -math.inf
        self._sent: dict[str, tuple[int, str]] = {}

    def due(self, healths: Sequence[Health], now_s: float) -> bool:
        """True when ``healths`` should be sent now (steady ``now_s``); then they count as sent."""
        key = {h.name: (h.level, h.message) for h in healths}
        if now_s - self._sent_at < self.period_s and key == self._sent:
            return False
        self._sent_at, self._sent = now_s, key
        return True

    def offer(self, publish, healths: Sequence[Health], now_s: float, stamp_ns: int, hardware_id: str) -> bool:
        """Hand the array of ``healths`` to ``publish`` if :meth:`due`; whether it was sent."""
        if not self.due(healths, now_s):
            return False
        publish(diagnostics_to_msg(healths, stamp_ns, hardware_id))
        return True
