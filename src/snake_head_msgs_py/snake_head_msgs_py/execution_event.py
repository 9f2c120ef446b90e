"""What the executor did with a trajectory, on ``/snake_head/sim_status``:
``diagnostic_msgs/DiagnosticStatus`` ↔ :class:`ExecutionEvent`.

The executor (the sim node, or any controller that speaks this contract) answers every
``JointTrajectory`` it receives with one event, and a trajectory it accepted with one more when
it ends:

* ``accepted`` (OK): it follows the trajectory; ``start_ns`` is the executor time its reference
  joined it (later than the trajectory's own start when it arrived late: ``late_s``), ``end_ns``
  the time of its last point;
* ``refused`` (WARN): it did not take it and holds on to what it was doing; ``message`` says why;
* ``executed`` (OK): the reference reached its last point;
* ``aborted`` (WARN): it stopped following it before the end (a newer trajectory replaced it,
  the physics watchdog reset the robot); ``message`` says which.

A trajectory is named by its header stamp (``trajectory_stamp_ns``, executor clock ns): a sender
that wants to match events to what it sent gives each trajectory a distinct non-zero stamp.
``stamp_ns`` is the executor time of the event. The executor's other diagnostics on the same topic
(watchdog trips) carry no ``event`` value; :func:`execution_event_from_msg` refuses them.

Wire form: ``name`` = the executor's node name, ``hardware_id`` empty, ``values`` as in
:mod:`.plan_status` (``event``, ``trajectory_stamp_ns``, ``stamp_ns``, ``start_ns``, ``end_ns``,
``late_s``).
"""

from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from snake_head_msgs_py import _checks

ACCEPTED, REFUSED, EXECUTED, ABORTED = "accepted", "refused", "executed", "aborted"
EVENTS = (ACCEPTED, REFUSED, EXECUTED, ABORTED)
_LEVEL = {ACCEPTED: DiagnosticStatus.OK, EXECUTED: DiagnosticStatus.OK,
          REFUSED: DiagnosticStatus.WARN, ABORTED: DiagnosticStatus.WARN}
_MAX_NS = 2**63 - 1


@dataclass(frozen=True)
class ExecutionEvent:
    """One answer of the executor about one trajectory (module docstring).

    Attributes:
        event: one of :data:`EVENTS`.
        trajectory_stamp_ns: header stamp of the trajectory it is about, ns (executor clock).
        stamp_ns: executor time of the event, ns.
        message: what happened, in words (for ``refused`` and ``aborted``: why).
        start_ns, end_ns: ``accepted``: executor times its reference joins the trajectory and
            reaches its last point, ns; 0 otherwise.
        late_s: ``accepted``: s by which the trajectory's start lay in the past on arrival (0
            when on time).
    """

    event: str
    trajectory_stamp_ns: int
    stamp_ns: int
    message: str = ""
    start_ns: int = 0
    end_ns: int = 0
    late_s: float = 0.0

    def __post_init__(self) -> None:
        if self.event not in EVENTS:
            raise ValueError(f"execution event must be one of {list(EVENTS)}, got {_checks.short_repr(self.event)}")
        for name in ("trajectory_stamp_ns", "stamp_ns", "start_ns", "end_ns"):
            object.__setattr__(self, name, _checks.integer(getattr(self, name), name, 0, _MAX_NS))
        if not isinstance(self.message, str):
            raise ValueError(f"execution event message must be a string, got {_checks.short_repr(self.message)}")
        late = _checks.finite_float(self.late_s, "late_s")
        if late < 0.0:
            raise ValueError(f"late_s must be >= 0, got {late!r}")
        object.__setattr__(self, "late_s", late)


def execution_event_to_msg(event: ExecutionEvent, name: str) -> DiagnosticStatus:
    """Encode ``event`` as sent by the executor node ``name``."""
    if not isinstance(event, ExecutionEvent):
        raise ValueError(f"event must be an ExecutionEvent, got {_checks.short_repr(event)}")
    values = {"event": event.event, "trajectory_stamp_ns": str(event.trajectory_stamp_ns),
              "stamp_ns": str(event.stamp_ns)}
    if event.event == ACCEPTED:
        values.update(start_ns=str(event.start_ns), end_ns=str(event.end_ns), late_s=repr(event.late_s))
    return DiagnosticStatus(level=_LEVEL[event.event], name=name, message=event.message,
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])


def is_execution_event(msg: DiagnosticStatus) -> bool:
    """Whether ``msg`` is an execution event (the executor's other diagnostics are not)."""
    return any(kv.key == "event" for kv in msg.values)


def execution_event_from_msg(msg: DiagnosticStatus) -> ExecutionEvent:
    """Decode an execution event; ValueError for a status that is not one or is malformed."""
    values: dict[str, str] = {}
    for kv in msg.values:
        if kv.key in values:
            raise ValueError(f"execution event value key {kv.key!r} appears more than once")
        values[kv.key] = kv.value
    if "event" not in values:
        raise ValueError(f"status {msg.name!r} is not an execution event (no 'event' value): {msg.message[:80]!r}")
    if _LEVEL.get(values["event"]) not in (None, msg.level):
        raise ValueError(f"execution event {values['event']!r} must have level {_LEVEL[values['event']]!r}, "
                         f"got {msg.level!r}")

    def integer(key: str) -> int:
        text = values.get(key, "0")
        try:
            return int(text)
        except ValueError:
            raise ValueError(f"execution event {key} must be an integer, got {text[:40]!r}") from None

    try:
        late = float(values.get("late_s", "0.0"))
    except ValueError:
        raise ValueError(f"execution event late_s must be a number, got {values['late_s'][:40]!r}") from None
    return ExecutionEvent(event=values["event"], trajectory_stamp_ns=integer("trajectory_stamp_ns"),
                          stamp_ns=integer("stamp_ns"), message=msg.message, start_ns=integer("start_ns"),
                          end_ns=integer("end_ns"), late_s=late)
