"""One throttle for the refusals of a stream of messages, keyed by (stream, :class:`ReasonCode`).

A bad publisher repeats its fault at the rate it publishes: 1,000 NaN joint states a second, a
sphere creeping into the robot at 10 Hz. One line (and one status) per message buries the
rest of the log, and keying the throttle on the message text does not help, because the text
changes with every message (a rotating bad index, a sphere a millimetre nearer). The key is
what the fault is, not how it reads: the stream it came on and its reason code. The first
refusal of a key is reported at once; later ones within ``period_s`` are counted, and the next
line reported for that key says how many were left out (:func:`suppressed_note`), so no
refusal goes unaccounted.

No ROS here: times are steady-clock seconds given by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from snake_head_planner.model.reasons import ReasonCode

DEFAULT_PERIOD_S = 1.0  # s, one line a second per stream and reason: a flood stays a few lines


@dataclass
class RefusalThrottle:
    """Which refusals to report: at most one per ``period_s`` (steady s) for each (stream, code).

    :meth:`offer` answers None for a refusal to leave out (it is counted) and, for one to report,
    how many of the same key were left out since the last one reported.
    """

    period_s: float = DEFAULT_PERIOD_S
    _last: dict[tuple[str, ReasonCode], float] = field(default_factory=dict)
    _suppressed: dict[tuple[str, ReasonCode], int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.period_s >= 0.0:
            raise ValueError(f"throttle period must be >= 0 s, got {self.period_s!r}")

    def offer(self, stream: str, code: ReasonCode | str, now: float) -> int | None:
        """A refusal of ``stream`` for ``code`` at steady time ``now`` (s): None to leave it out,
        else the number of refusals of the same (stream, code) left out before it."""
        key = (stream, ReasonCode(code))
        last = self._last.get(key)
        if last is not None and now - last < self.period_s:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return None
        self._last[key] = now
        return self._suppressed.pop(key, 0)

    def due(self, stream: str, code: ReasonCode | str, now: float) -> bool:
        """Whether a refusal of (``stream``, ``code``) at steady time ``now`` (s) would be reported."""
        last = self._last.get((stream, ReasonCode(code)))
        return last is None or now - last >= self.period_s

    def suppressed(self, stream: str, code: ReasonCode | str) -> int:
        """Refusals of (``stream``, ``code``) left out since the last one reported."""
        return self._suppressed.get((stream, ReasonCode(code)), 0)


def suppressed_note(count: int, what: str = "more like this") -> str:
    """The tail of a reported line that stands for ``count`` left-out ones ("" for none)."""
    return f" ({count} {what} suppressed)" if count else ""


def code_of(exc: BaseException) -> ReasonCode:
    """The reason code of a refusal: a :class:`~snake_head_planner.model.reasons.Refusal`'s own, ``bad_input`` for any
    other error of a message (a codec's ValueError)."""
    code = getattr(exc, "code", None)
    return ReasonCode(code) if code is not None else ReasonCode.BAD_INPUT
