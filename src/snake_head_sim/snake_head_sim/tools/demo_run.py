"""One run of ``snake-head demo`` (see :mod:`~snake_head_sim.tools.demo`): children up, waypoints one by one, checks.

Progress goes to stdout, one line per stage and per waypoint. Every wait also watches the
children: one that dies ends the run with its name, exit code and last log lines, and the others
are still stopped cleanly.
"""

from __future__ import annotations

import argparse
import signal
import time
from dataclasses import dataclass

import numpy as np

from snake_head_planner.motion.planner_params import load_defaults as planner_defaults
from snake_head_sim.tools import demo_children as dc
from snake_head_sim.tools.demo import CHILDREN, HEAD_TOL_M, PLAN_TIMEOUT_S, SETTLE_NS, TRACKING_RMS_DEG, UP_TIMEOUT_S

_TRAJECTORY_WAIT_S = 10.0  # wall s between an OK status and its trajectory at most
_NO_STATE_RETRIES = 10  # a goal refused no_state is sent again, 0.5 s apart, this many times at most
_LATCH_S = 1.0  # wall s to let a latched message reach subscribers that just matched
# m: the planner re-aims a goal whose motion ended with the head farther than this (its default)
_CORRECTION_TOL_M = float(planner_defaults()["correction_tolerance"])
_CORRECTION_WAIT_S = 15.0  # wall s for that plan's status (judged 0.3 s of sim time after the motion's end)
# Waits on the robot are in sim time; the wall clock only caps them: a sim whose clock has not
# moved for _STALL_S wall s has stopped, and no wait lasts longer than the sim time it waits for
# at _MIN_RTF, plus _WALL_SLACK_S (a busy machine just takes longer).
_STALL_S = 30.0
_MIN_RTF = 0.05
_WALL_SLACK_S = 60.0
_MAX_REPLANS = 5  # plans of one goal followed after the first (the planner replans for new obstacles)
_ROBOT_ANSWERS = ("accepted", "refused_by_robot", "refused")  # the robot's answer about a planned trajectory


class ChildDied(Exception):
    """A child exited during the run (the message names it and quotes its log)."""


@dataclass
class Waypoint:
    name: str
    position: tuple
    tangent: tuple


def _say(text: str) -> None:
    print(text, flush=True)


class DemoRun:
    """Children, client, stand-ins and the waypoint loop of one demo run."""

    def __init__(self, args: argparse.Namespace, robot, scenario, waypoints, domain: int) -> None:
        self.args, self.robot, self.scenario, self.domain = args, robot, scenario, domain
        self.goals = [Waypoint(w.name, tuple(w.position), tuple(w.tangent)) for w in waypoints]
        if not args.no_approach and args.start_q is None:
            a = args.approach
            self.goals.insert(0, Waypoint("approach", tuple(a[:3]), tuple(a[3:])))
        self.children: list[dc.Child] = []
        self.client = None
        self.recorder = None
        self.foxglove = None

    # ---- the run ----------------------------------------------------------------------------
    def run(self) -> dict:
        out = self.args.out
        results, failures = [], []
        try:
            self._start()
            for i, goal in enumerate(self.goals):
                r = self._waypoint(i, goal)
                results.append(r)
                if r["failure"] and not failures:
                    failures.append(f"waypoint {goal.name}: {r['failure']}")
        except ChildDied as exc:
            failures.insert(0, str(exc))
        finally:
            self._stop()
        summary = self._report()
        failures += [f for f in _final_checks(summary, results) if f not in failures]
        verdict = "passed" if not failures else "FAILED"
        return {"verdict": verdict, "failures": failures, "domain": self.domain,
                "namespace": self.args.namespace, "waypoints": results,
                "stand_ins": [c.name for c in CHILDREN if not c.installed], "bag": str(out / "bag"),
                "report": summary}

    def _alive_or_raise(self) -> None:
        dead = dc.first_dead(self.children)
        if dead is not None:
            raise ChildDied(f"{dead.spec.name} exited with code {dead.proc.returncode}: {dead.tail()}")

    def _wait(self, predicate, timeout: float) -> bool:
        def check():
            self._alive_or_raise()
            return predicate()
        return self.client.spin_until(check, timeout)

    def _start(self) -> None:
        from snake_head_sim.tools.demo_client import DemoClient, StandInObstacles, StandInRecorder

        args, env = self.args, dc.child_environment(self.domain, self.args.out / "logs" / "ros")
        self.client = DemoClient(self.domain, self.robot.joint_names, float(self.robot.link_lengths[-1]),
                                 args.namespace)
        node = self.client.node
        installed = {c.name: c.installed for c in CHILDREN}
        if not installed["recorder_node"]:
            _say("recorder_node not installed: the runner records the bag itself (stand-in)")
            self.recorder = StandInRecorder(node, args.out / "bag")
        if args.foxglove:
            from snake_head_sim.tools.foxglove_bridge import FoxgloveBridge, layout_file, write_layout
            self.foxglove = FoxgloveBridge(node, port=args.foxglove_port)
            layout = (layout_file() if args.namespace == "/"
                      else write_layout(args.out / "foxglove_layout.json", args.namespace))
            _say(f"Foxglove: ws://localhost:{args.foxglove_port} (layout {layout})")
        where = "" if args.namespace == "/" else f", namespace {args.namespace}"
        _say(f"ROS domain {self.domain}{where}; logs in {args.out / 'logs'}")
        for spec in CHILDREN:
            if installed[spec.name]:
                self.children.append(dc.start_child(spec, args, env, args.out / "logs"))
        t0 = time.monotonic()
        for child in self.children:
            if not self._wait(lambda: child.spec.ready(self.client), UP_TIMEOUT_S):
                raise ChildDied(f"{child.spec.name} not up within {UP_TIMEOUT_S:g} s ({child.spec.up}): {child.tail()}")
            _say(f"{child.spec.name} up: {child.spec.up} ({time.monotonic() - t0:.1f} s)")
        if not installed["obstacle_node"]:
            _say(f"obstacle_node not installed: the runner publishes the {len(self.scenario.spheres)} "
                 "spheres itself (stand-in)")
            obstacles = StandInObstacles(node, self.scenario.spheres)
            self._wait(lambda: obstacles.publisher.get_subscription_count() >= 2, UP_TIMEOUT_S)
        self._wait(lambda: False, _LATCH_S)

    def _stop(self) -> None:
        """Stop every child, the client, the bag; a second Ctrl-C or a SIGTERM meanwhile is ignored
        (it would end the stopping half-way, leave children running and print a traceback)."""
        signals = (signal.SIGINT, signal.SIGTERM)
        previous = {s: signal.signal(s, signal.SIG_IGN) for s in signals}
        try:
            self._stop_all()
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)

    def _stop_all(self) -> None:
        for child in reversed(self.children):
            code = dc.stop_child(child)
            if code != 0:
                _say(f"{child.spec.name} stopped with code {code} (None: killed after {dc.STOP_GRACE_S:g} s)")
        if self.client is not None:
            self.client.spin_until(lambda: False, 0.2)  # the last messages into the bag
        if self.foxglove is not None:
            self.foxglove.stop()
        if self.recorder is not None:
            self.recorder.close()
        if self.client is not None:
            self.client.close()

    # ---- one waypoint -----------------------------------------------------------------------
    def _waypoint(self, i: int, goal: Waypoint) -> dict:
        c, obs = self.client, self.client.obs
        n_dmin, n_zmp = len(obs.dmin), len(obs.zmp_margin)
        for _attempt in range(_NO_STATE_RETRIES):
            goal_id = c.send_goal(goal.position, goal.tangent)
            self._wait(lambda: goal_id in obs.statuses, PLAN_TIMEOUT_S)
            status = obs.statuses.get(goal_id, [None])[0]
            # the planner's /joint_states may match the sim a little after its goal topic (DDS
            # discovery): right after start-up a goal can be refused no_state; send it again
            if status is None or status.values.get("reason_code") != "no_state":
                break
            self._wait(lambda: False, 0.5)
        record = {"name": goal.name, "goal": goal_id, "position": goal.position, "tangent": goal.tangent,
                  "status": None, "failure": ""}
        if status is None:
            record["failure"] = f"no plan status within {PLAN_TIMEOUT_S:g} s"
        else:
            record.update(status=status.level, message=status.message, planning_ms=status.values.get("planning_ms"))
            if status.values.get("outcome") != "planned":
                record["failure"] = f"not planned: {status.message}"
            else:
                tracked = self._follow(goal_id, goal, status)
                record.update(tracked)
                if tracked.get("failure"):
                    record["failure"] = tracked["failure"]
                else:
                    record.update(self._correction(goal_id, goal, record))
                    if record["head_error_sim_m"] is not None and record["head_error_sim_m"] > HEAD_TOL_M:
                        record["failure"] = (f"head {record['head_error_sim_m'] * 1e3:.1f} mm from the goal in the "
                                             f"sim (> {HEAD_TOL_M * 1e3:g} mm)")
        dmin = [d for _, d in obs.dmin[n_dmin:]]
        zmp = [z for _, z in obs.zmp_margin[n_zmp:]]
        record["d_min_m"] = min(dmin) if dmin else None
        record["zmp_margin_min_m"] = min(zmp) if zmp else None
        _say(_progress_line(i, len(self.goals), record))
        return record

    def _follow(self, goal_id: str, goal: Waypoint, planned) -> dict:
        """The robot's answer about a planned trajectory (a refused one is replanned once by the
        planner: its new plan is followed), then its tracking to the end in sim time; a goal the
        planner replanned meanwhile (new obstacles) is followed on to its newest trajectory."""
        obs = self.client.obs
        refusals = 0
        for _turn in range(2 + _MAX_REPLANS):
            trajectory = self._trajectory_of(planned)
            if trajectory is None:
                return {"failure": "planned but no trajectory arrived"}
            answer = self._answer(goal_id, planned)
            if answer is None:
                return {"failure": f"no answer from the robot about the trajectory within {PLAN_TIMEOUT_S:g} s"}
            outcome = answer.values.get("outcome")
            if outcome == "accepted":
                tracked = self._track(trajectory, goal)
                newer = self._replanned_after(goal_id, planned)
                if newer is None or tracked.get("failure"):
                    return tracked
                planned = newer
                continue
            refusals += 1
            if outcome == "refused" or refusals == 2:
                return {"failure": f"the robot refused the trajectory: {answer.message}"}
            statuses = obs.statuses[goal_id]
            mark = statuses.index(answer)
            if not self._wait(lambda: any(s.values.get("outcome") in ("planned", "refused")
                                          for s in obs.statuses[goal_id][mark + 1:]), PLAN_TIMEOUT_S):
                return {"failure": f"the robot refused the trajectory and no replan followed: {answer.message}"}
            planned = next(s for s in obs.statuses[goal_id][mark + 1:] if s.values.get("outcome") in ("planned",
                                                                                                        "refused"))
            if planned.values.get("outcome") != "planned":
                return {"failure": f"the robot refused the trajectory and the replan was refused: {planned.message}"}
        return {"failure": "unreachable"}

    def _replanned_after(self, goal_id: str, planned):
        """The goal's newest plan after ``planned`` for another trajectory (replanned for new
        obstacles while the robot moved), or None; re-aims are :meth:`_correction`'s."""
        statuses = self.client.obs.statuses.get(goal_id, [])
        later = statuses[statuses.index(planned) + 1:] if planned in statuses else []
        stamp = planned.values.get("trajectory_stamp_s")
        newer = [s for s in later if s.values.get("outcome") == "planned" and s.values.get("correction") is None
                 and s.values.get("trajectory_stamp_s") != stamp]
        return newer[-1] if newer else None

    def _trajectory_of(self, status):
        """The trajectory a planned status names (by its header stamp), waited for."""
        stamp_s = status.values.get("trajectory_stamp_s")
        obs = self.client.obs

        def find():
            for _wall, data in reversed(obs.trajectories):
                if stamp_s is None or abs(data.stamp_ns * 1e-9 - stamp_s) < 1e-6:
                    return data
            return None

        self._wait(lambda: find() is not None, _TRAJECTORY_WAIT_S)
        return find()

    def _answer(self, goal_id: str, planned):
        """The robot's answer (accepted / refused) about the trajectory of a planned status."""
        obs, stamp_s = self.client.obs, planned.values.get("trajectory_stamp_s")

        def find():
            return next((s for s in obs.statuses.get(goal_id, []) if s.values.get("outcome") in _ROBOT_ANSWERS
                         and (stamp_s is None or abs(s.values.get("trajectory_stamp_s", -1.0) - stamp_s) < 1e-6)),
                        None)

        self._wait(lambda: find() is not None, PLAN_TIMEOUT_S)
        return find()

    def _correction(self, goal_id: str, goal: Waypoint, record: dict) -> dict:
        """The planner re-aims a goal once when its motion ended with the head farther than its
        ``correction_tolerance`` (config/planner.yaml) from it: wait for that plan and track it."""
        obs, miss = self.client.obs, record.get("head_error_sim_m")
        if miss is None or miss <= _CORRECTION_TOL_M:
            return {}
        corrected = lambda: next((s for s in obs.statuses[goal_id]  # noqa: E731
                                  if s.values.get("correction") is not None), None)
        if not self._wait(lambda: corrected() is not None, _CORRECTION_WAIT_S) or \
                corrected().values.get("outcome") != "planned":
            return {"corrected": False, "head_error_before_correction_m": miss}
        tracked = self._follow(goal_id, goal, corrected())
        if tracked.get("failure"):
            return {"corrected": False, "head_error_before_correction_m": miss}
        return {**tracked, "corrected": True, "head_error_before_correction_m": miss}

    def _track(self, trajectory, goal: Waypoint) -> dict:
        """Wait until the sim clock passes the trajectory's end (+ settling); the errors then."""
        obs = self.client.obs
        end_ns = trajectory.stamp_ns + int(trajectory.times_ns[-1]) + SETTLE_NS
        tracked, why = self._wait_sim(end_ns)
        q_end = trajectory.positions[-1]
        joint_err = float(np.degrees(np.abs(obs.joint_q[-1] - q_end).max())) if obs.joint_q else None
        head = obs.head_sim
        head_err = None if head is None else float(np.linalg.norm(head - np.asarray(goal.position)))
        return {"tracked": tracked, "duration_s": float(trajectory.times_ns[-1]) / 1e9,
                "final_joint_error_deg": joint_err, "head_error_sim_m": head_err, "failure": why}

    def _wait_sim(self, end_ns: int) -> tuple[bool, str]:
        """Spin until the sim's joint states reach sim time ``end_ns``: (True, "") or (False, why:
        the sim clock stopped, or the wall clock ran out, with the real-time factor the sim ran at)."""
        obs = self.client.obs
        t0, sim0 = time.monotonic(), (obs.joint_t[-1] if obs.joint_t else 0)
        cap = _WALL_SLACK_S + max(end_ns - sim0, 0) * 1e-9 / _MIN_RTF
        done = lambda: bool(obs.joint_t) and obs.joint_t[-1] >= end_ns  # noqa: E731
        while not done():
            stalled = time.monotonic() - (obs.joint_wall[-1] if obs.joint_wall else t0)
            spent = time.monotonic() - t0
            sim_now = (obs.joint_t[-1] if obs.joint_t else 0) * 1e-9
            if stalled > _STALL_S:
                return False, f"the sim clock stopped at t = {sim_now:.2f} s for {stalled:.0f} s (waiting for " \
                              f"{end_ns * 1e-9:.2f} s)"
            if spent > cap:
                rtf = (sim_now - sim0 * 1e-9) / spent
                return False, (f"the wall clock ran out after {spent:.0f} s waiting for sim time {end_ns * 1e-9:.2f} s "
                               f"(reached {sim_now:.2f} s; the sim ran at real-time factor {rtf:.2f})")
            self._wait(lambda: done(), 0.5)
        return True, ""

    # ---- after the run ----------------------------------------------------------------------
    def _report(self) -> dict:
        from snake_head_sim.tools.report import write_report

        bag = self.args.out / "bag"
        if not (bag / "metadata.yaml").exists():
            return {"error": f"no bag at {bag}"}
        _say("writing the report ...")
        try:
            return write_report(bag, self.args.out / "report", self.robot, gif=not self.args.no_gif,
                                namespace=self.args.namespace)
        except ValueError as exc:
            return {"error": str(exc)}


def _mm(value) -> str:
    return "-" if value is None else f"{value * 1e3:.1f} mm"


def _progress_line(i: int, n: int, r: dict) -> str:
    ms = r.get("planning_ms")
    parts = [f"[{i + 1}/{n}] {r['name']}: {r['status'] or 'no status'}",
             f"planning {ms:.0f} ms" if isinstance(ms, float) else "planning -",
             f"d_min {_mm(r['d_min_m'])}", f"ZMP margin {_mm(r['zmp_margin_min_m'])}",
             f"head error {_mm(r.get('head_error_sim_m'))}"
             + (f" (re-aimed after {_mm(r['head_error_before_correction_m'])})" if r.get("corrected") else "")]
    line = ", ".join(parts)
    return line + (f"  FAIL: {r['failure']}" if r["failure"] else "")


def _final_checks(summary: dict, waypoints: list[dict]) -> list[str]:
    """The run-wide checks in the issue's order: the sim's own min obstacle distance and ZMP while
    the goals ran (the settling of the sim's initial pose before the first goal does not count),
    then d_min recomputed from the bag and the tracking RMS of the report."""
    failures = []
    live_dmin = [w["d_min_m"] for w in waypoints if w["d_min_m"] is not None]
    if live_dmin and min(live_dmin) <= 0.0:
        failures.append(f"the sim's min obstacle distance reached {min(live_dmin) * 1e3:.1f} mm")
    live_zmp = [w["zmp_margin_min_m"] for w in waypoints if w["zmp_margin_min_m"] is not None]
    if live_zmp and min(live_zmp) <= 0.0:
        failures.append(f"the sim's ZMP left the support polygon ({min(live_zmp) * 1e3:.1f} mm)")
    if "error" in summary:
        return failures + [f"report: {summary['error']}"]
    d = summary["d_min"]
    if d.get("min_m") is not None and d["min_m"] <= 0.0:
        where = f"{d['link_of_min']} into sphere {d['sphere_of_min']} at t = {d['time_of_min_s']:.2f} s"
        failures.append(f"d_min {d['min_m'] * 1e3:.1f} mm recomputed from the bag ({where})")
    st = summary["stability"]
    tr = summary["tracking"]
    if tr.get("n_samples") and tr["rms_max_deg"] > TRACKING_RMS_DEG:
        worst = max(tr["rms_deg"], key=tr["rms_deg"].get)
        failures.append(f"tracking RMS {tr['rms_max_deg']:.2f} deg on {worst} (> {TRACKING_RMS_DEG:g} deg)")
    if not st.get("n_samples") or not tr.get("n_samples"):
        failures.append(f"the bag lacks {', '.join(summary['missing_topics']) or 'samples'}")
    return failures
