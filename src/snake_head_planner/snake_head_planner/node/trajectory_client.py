"""The planner's ``follow_joint_trajectory`` client (``execution = action``): each trajectory sent
as a ``control_msgs/FollowJointTrajectory`` goal, the action's answers about it handed to the node
(``on_answer``; what they mean: :func:`~snake_head_planner.motion.execution.action_event`), and a
cancel of the newest goal still running (the node's ``~/cancel``).

The action name is relative (:data:`snake_head_msgs_py.topics.FOLLOW_JOINT_TRAJECTORY`, resolved in
the node's namespace), the sim's server's. A goal is sent from the node's executor, as a task:
rclpy's ``ActionClient`` drops a goal response taken before the request that asked for it is
registered, which a send from the planner's worker thread would race with. The worker waits for
the server's answer to the goal (accepted or rejected) at most ``timeout_s``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

from action_msgs.msg import GoalStatus
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionClient
from trajectory_msgs.msg import JointTrajectory

from snake_head_msgs_py import topics
from snake_head_planner.motion.execution import ABORTED, CANCELED, REJECTED, RUNNING, SUCCEEDED

_ANSWERS = {GoalStatus.STATUS_SUCCEEDED: SUCCEEDED, GoalStatus.STATUS_CANCELED: CANCELED}  # else aborted


@dataclass
class ActionAnswer:
    """One answer of the action about the trajectory stamped ``stamp_ns`` (ns, node clock).

    ``answer``: running (its first feedback), succeeded, rejected, aborted or canceled;
    ``action_goal_id``: the goal's UUID (hex); ``error_code``/``error_string``: the result's;
    ``ran``: feedback came before this answer; ``newer_sent``: a newer goal has been sent since."""

    stamp_ns: int
    answer: str
    action_goal_id: str
    error_code: int = 0
    error_string: str = ""
    ran: bool = False
    newer_sent: bool = False


@dataclass
class _Sent:
    stamp_ns: int
    action_goal_id: str = ""  # the UUID (hex) the server answered with
    handle: object = None
    ran: bool = False
    done: bool = False
    abandoned: bool = False  # no answer within the timeout: reported not executed, canceled if it comes


class TrajectoryActionClient:
    """Sends the node's trajectories through the action; ``on_answer(ActionAnswer)`` runs on the
    node's executor."""

    def __init__(self, node, on_answer: Callable[[ActionAnswer], None]) -> None:
        self._node, self._on_answer = node, on_answer
        relative = topics.relative(topics.FOLLOW_JOINT_TRAJECTORY)
        self._client = ActionClient(node, FollowJointTrajectory, relative)
        self.name = node.resolve_topic_name(relative)  # as resolved, for the words of a status
        self._lock = threading.Lock()
        self._newest: _Sent | None = None

    def ready(self, timeout_s: float) -> str:
        """"" when the action server is there (waiting for it at most ``timeout_s``), else why not."""
        if self._client.wait_for_server(timeout_sec=timeout_s):
            return ""
        return f"no FollowJointTrajectory action server at {self.name} within action_timeout = {timeout_s:g} s"

    def send(self, trajectory: JointTrajectory, stamp_ns: int, timeout_s: float) -> str:
        """Send ``trajectory`` (stamped ``stamp_ns``) as the newest goal and wait at most
        ``timeout_s`` for the server to accept or reject it: "" when it answered, else why not (a
        goal accepted later is canceled: it was reported not executed)."""
        sent = _Sent(stamp_ns)
        answered = threading.Event()
        with self._lock:
            self._newest = sent
        goal = FollowJointTrajectory.Goal(trajectory=trajectory)
        self._node.executor.create_task(self._send, sent, goal, answered)
        if answered.wait(timeout_s):
            return ""
        with self._lock:
            sent.abandoned = True
        return f"the action server at {self.name} did not answer the goal within action_timeout = {timeout_s:g} s"

    def cancel(self) -> tuple[bool, str]:
        """Ask the server to cancel the newest goal if it still runs: (asked, words). The outcome
        comes as that goal's answer (canceled, or how it ended first)."""
        with self._lock:
            sent = self._newest
            running = sent is not None and sent.handle is not None and not sent.done
        if not running:
            return False, f"no goal of this planner runs on {self.name}"
        sent.handle.cancel_goal_async()
        return True, f"cancel of action goal {sent.action_goal_id[:8]} sent to {self.name}"

    def destroy(self) -> None:
        self._client.destroy()

    # ---- on the node's executor ----------------------------------------------------------------------
    def _send(self, sent: _Sent, goal, answered: threading.Event) -> None:
        future = self._client.send_goal_async(goal, feedback_callback=partial(self._on_feedback, sent))
        future.add_done_callback(partial(self._on_response, sent, answered))

    def _answer(self, sent: _Sent, answer: str, code: int = 0, text: str = "") -> None:
        with self._lock:
            newer = self._newest is not sent
        self._on_answer(ActionAnswer(sent.stamp_ns, answer, sent.action_goal_id, code, text, sent.ran, newer))

    def _on_response(self, sent: _Sent, answered: threading.Event, future) -> None:
        handle = future.result()
        with self._lock:
            sent.handle, abandoned = handle, sent.abandoned
            sent.action_goal_id = bytes(handle.goal_id.uuid).hex()
        if abandoned:
            if handle.accepted:
                handle.cancel_goal_async()
            return
        if not handle.accepted:
            sent.done = True
            self._answer(sent, REJECTED, text="the action server rejected the goal")
        else:
            handle.get_result_async().add_done_callback(partial(self._on_result, sent))
        answered.set()

    def _on_feedback(self, sent: _Sent, _feedback) -> None:
        if sent.done or sent.ran or sent.abandoned:
            return
        sent.ran = True
        self._answer(sent, RUNNING)

    def _on_result(self, sent: _Sent, future) -> None:
        if sent.abandoned:
            return
        wrapped = future.result()
        sent.done = True
        self._answer(sent, _ANSWERS.get(wrapped.status, ABORTED), wrapped.result.error_code,
                     wrapped.result.error_string)


__all__ = ["ActionAnswer", "TrajectoryActionClient"]
