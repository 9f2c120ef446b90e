"""What the robot did with the planner's trajectories: the planner's side of the execution
contract (the executor's side: ``snake_head_msgs_py.execution_event``).

The planner names each trajectory it sends by its header stamp and keeps a
:class:`SentTrajectory` for it in an :class:`ExecutionLedger`. The executor answers each one:
accepted, refused, executed or aborted. :meth:`ExecutionLedger.answer` applies an answer and
says what follows for the planner:

* which trajectory the robot now follows (:attr:`Answer.following`): a refused trajectory never
  was running, so the robot goes on with the one before it (running, or ended and held at its
  last point, unless that one was refused or aborted too) or with nothing the planner knows; an
  aborted one (a reset robot, another node's trajectory) is not running;
* whether the goal is planned again (:attr:`Answer.replan`): a refused goal trajectory once,
  from the state the robot is in; its second refusal is reported (code ``executor_refused``).

Executed through a ``FollowJointTrajectory`` action instead of the topic, the action's answers
are the executor's (:func:`action_event`): the first feedback = accepted, succeeded = executed,
rejected (or aborted by the JTC's gate codes before it ran) = refused, any other abort or a
cancel = aborted; :func:`action_status` adds the action's own words to the goal's status.

No ROS here: stamps are integer ns of the node clock, times float seconds of it.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.motion.replan import ActiveTrajectory
from snake_head_planner.motion.timing import Trajectory

ACCEPTED, REFUSED, EXECUTED, ABORTED = "accepted", "refused", "executed", "aborted"
SENT = "sent"
GOAL, STOP = "goal", "stop"  # what a trajectory is for: reaching its goal, or stopping short of obstacles
_MEMORY = 64  # trajectories remembered; answers about older ones are ignored
# rad: a splice whose plan came after its splice point and would be joined farther than this from
# the running motion is planned once more rather than sent (:func:`late_join_offset`); 0.18-0.9 rad
# joins were followed by physics watchdog trips under load, joins of tracking size are harmless
LATE_JOIN_TOL = 0.05
DELIVERY_S = 0.05  # s (node clock) a trajectory takes to reach the receiver

# the action's answers about a goal (action_msgs' terminal states, and the first feedback)
RUNNING, SUCCEEDED, REJECTED, CANCELED = "running", "succeeded", "rejected", "canceled"
# control_msgs/FollowJointTrajectory Result error codes, as ros2_controllers' JTC sends them
JTC_ERRORS = {0: "SUCCESSFUL", -1: "INVALID_GOAL", -2: "INVALID_JOINTS", -3: "OLD_HEADER_TIMESTAMP",
              -4: "PATH_TOLERANCE_VIOLATED", -5: "GOAL_TOLERANCE_VIOLATED"}
_GATE_CODES = frozenset({-1, -2, -3})  # a goal the trajectory checks refused: it never ran


def late_join_offset(active: ActiveTrajectory | None, new: Trajectory, origin: float, now: float,
                     delivery: float = DELIVERY_S) -> float:
    """rad (largest joint), how far ``new``, spliced onto ``active`` at clock time ``origin``, is
    from ``active`` when it reaches the receiver (``now + delivery``): what a receiver that joins a
    late trajectory (like ros2_controllers' JTC) makes up along a path nobody checked. 0 when it
    arrives before its splice point."""
    t = now + delivery
    if t <= origin or active is None:
        return 0.0
    return float(np.abs(new.state_at(min(t - origin, new.duration)).q - active.state_at_time(t).q).max())


@dataclass
class SentTrajectory:
    """One trajectory the planner sent.

    Attributes:
        stamp_ns: its header stamp, ns (node clock): its name in the executor's answers.
        active: the trajectory with its clock origin and goal.
        previous: what the planner believed the robot followed when it was sent (None: nothing).
        kind: :data:`GOAL` or :data:`STOP`.
        retry: it is the replan of a refused trajectory.
        state: sent, accepted, refused, executed or aborted (the executor's last answer).
    """

    stamp_ns: int
    active: ActiveTrajectory
    previous: ActiveTrajectory | None
    kind: str = GOAL
    retry: bool = False
    state: str = SENT
    message: str = field(default="")


@dataclass(frozen=True)
class Answer:
    """What one executor answer means for the planner (module docstring).

    ``record``: the trajectory it is about; ``following``: the trajectory the robot follows
    now, as far as the planner knows (None: none of its own); ``changed``: the answer changed
    what the robot follows; ``replan``: plan the goal again; ``report``: the refusal is final.
    """

    record: SentTrajectory
    following: ActiveTrajectory | None
    changed: bool = False
    replan: bool = False
    report: bool = False


class ExecutionLedger:
    """The trajectories sent and the executor's answers about them (module docstring)."""

    def __init__(self, memory: int = _MEMORY) -> None:
        self._records: OrderedDict[int, SentTrajectory] = OrderedDict()
        self._memory = int(memory)
        self._last_stamp = 0

    def stamp(self, stamp_ns: int) -> int:
        """``stamp_ns`` made unique: later than every stamp handed out (a stopped node clock
        would give two trajectories the same name)."""
        stamp = max(int(stamp_ns), self._last_stamp + 1)
        self._last_stamp = stamp
        return stamp

    def sent(self, record: SentTrajectory) -> None:
        """Remember a trajectory just sent."""
        self._records[record.stamp_ns] = record
        while len(self._records) > self._memory:
            self._records.popitem(last=False)

    def get(self, stamp_ns: int) -> SentTrajectory | None:
        return self._records.get(stamp_ns)

    def clear(self) -> None:
        """Forget every trajectory (a new time base: their stamps name nothing any more)."""
        self._records.clear()

    def answer(self, event: str, stamp_ns: int, following: ActiveTrajectory | None,
               message: str = "") -> Answer | None:
        """Apply the executor's ``event`` about the trajectory stamped ``stamp_ns`` while the
        planner believes the robot follows ``following``. None when the stamp names no
        trajectory of this planner."""
        record = self._records.get(stamp_ns)
        if record is None:
            return None
        record.state, record.message = event, message
        if event == REFUSED:
            if following is not record.active:  # a newer trajectory is running already
                return Answer(record, following)
            back = self._running_before(record)
            final = record.kind != GOAL or record.retry
            return Answer(record, back, changed=True, replan=not final and record.kind == GOAL,
                          report=final and record.kind == GOAL)
        if event == ABORTED and following is record.active:  # not replaced by the planner's own next one:
            return Answer(record, None, changed=True)  # a reset robot, or another node's trajectory
        return Answer(record, following)

    def _running_before(self, record: SentTrajectory) -> ActiveTrajectory | None:
        """The trajectory the robot goes on with when ``record`` is refused: the one before it
        (running, or ended and held) unless the executor refused or aborted that one too."""
        previous = record.previous
        if previous is None:
            return None
        earlier = next((r for r in self._records.values() if r.active is previous), None)
        if earlier is None or earlier.state not in (SENT, ACCEPTED, EXECUTED):
            return None
        return previous  # running, or ended: the robot holds its last point


def goal_status(answer: Answer, event: str, message: str, replanning: bool, *, trajectory_stamp_ns: int,
                executor_ns: int, late_s: float = 0.0, end_ns: int = 0) -> tuple[str, str, dict]:
    """The goal's plan status for an executor answer: (level "OK"/"WARN"/"ERROR", words, values).

    ``values["outcome"]``: accepted, executed, aborted; refused_by_robot (``replanning``: the
    goal is planned again) or refused (the refusal is final), both with ``reason_code``
    ``executor_refused``. Times in the values are node-clock seconds."""
    values: dict = {"outcome": event, "trajectory_stamp_s": trajectory_stamp_ns * 1e-9,
                    "executor_time_s": executor_ns * 1e-9}
    what = "stop" if answer.record.kind == STOP else "trajectory"
    if event == REFUSED:
        values["reason_code"] = ReasonCode.EXECUTOR_REFUSED
        if answer.report:
            return ("ERROR", f"refused ({ReasonCode.EXECUTOR_REFUSED}): the robot refused the {what} again: {message}",
                    {**values, "outcome": "refused"})
        then = ("; replanning from the state the robot is in" if replanning else
                "; a newer goal is planned instead" if answer.replan else "")
        return "WARN", f"the robot refused the {what}: {message}{then}", {**values, "outcome": "refused_by_robot"}
    if event == ACCEPTED:
        text = f"the robot accepted the {what}"
        text += f" ({late_s * 1e3:.0f} ms late: joined now)" if late_s > 0.0 else ""
        return "OK", text, {**values, "late_s": late_s, "end_s": end_ns * 1e-9}
    if event == EXECUTED:
        return "OK", f"the robot executed the {what}", values
    return "WARN", f"the robot aborted the {what}: {message}", values


def action_event(answer: str, error_code: int = 0, ran: bool = False, newer_sent: bool = False) -> str:
    """The executor event (:data:`ACCEPTED`, :data:`REFUSED`, :data:`EXECUTED`, :data:`ABORTED`)
    that an action ``answer`` about a trajectory means.

    ``answer`` is :data:`RUNNING` (its first feedback), :data:`SUCCEEDED`, :data:`REJECTED`,
    :data:`ABORTED` or :data:`CANCELED`; ``ran``: feedback came before the answer; ``newer_sent``:
    the planner has sent a newer trajectory since. An abort with one of the JTC's gate codes
    (``INVALID_GOAL``, ``INVALID_JOINTS``, ``OLD_HEADER_TIMESTAMP``) before the goal ran is a
    refusal (a server that checks goals after accepting them, like the sim's) unless a newer
    trajectory replaced it; a cancel leaves the robot holding where it was, not running."""
    if answer == RUNNING:
        return ACCEPTED
    if answer == SUCCEEDED:
        return EXECUTED
    if answer == REJECTED or (answer == ABORTED and error_code in _GATE_CODES and not ran and not newer_sent):
        return REFUSED
    if answer in (ABORTED, CANCELED):
        return ABORTED
    raise ValueError(f"action answer must be one of {RUNNING}, {SUCCEEDED}, {REJECTED}, {ABORTED}, {CANCELED}, "
                     f"got {answer!r}")


def action_status(status: tuple[str, str, dict], answer: str, action_goal_id: str, error_code: int = 0,
                  error_string: str = "") -> tuple[str, str, dict]:
    """A goal's status (from :func:`goal_status`) for an action ``answer`` with the action's own
    words: ``values["action_result"]`` = the answer, ``action_goal_id`` (the action goal's UUID),
    and for a terminal answer ``error_code`` and ``error_name`` (:data:`JTC_ERRORS`) and
    ``error_string``; a cancel is ``outcome`` :data:`CANCELED` (WARN)."""
    level, text, values = status
    values = {**values, "action_result": answer, "action_goal_id": action_goal_id}
    if answer != RUNNING:
        values.update(error_code=float(error_code), error_name=JTC_ERRORS.get(error_code, "UNKNOWN"),
                      error_string=error_string)
    if answer == CANCELED:
        return "WARN", f"the robot canceled the motion: {error_string or 'holding where it was'}", {
            **values, "outcome": CANCELED}
    if answer in (ABORTED, REJECTED) and error_code:
        text += f" [{JTC_ERRORS.get(error_code, 'UNKNOWN')} {error_code}]"
    return level, f"{text} (action goal {action_goal_id[:8]})", values
