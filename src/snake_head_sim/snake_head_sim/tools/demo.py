"""``snake-head demo``: the suite end to end on a scenario (default: the paper's Section 4.2 spheres).

Starts the nodes of :data:`CHILDREN` as child processes on a private ROS domain (all in
``--namespace``, default ``/``), waits until each is up (matched topics), sends the scenario's
head waypoints one by one — each after the previous trajectory has been tracked, judged from
``joint_states`` — with one progress line per waypoint (plan status, planning ms, d_min, ZMP
margin, head error in the sim), stops every child by its pid (SIGINT, then SIGKILL), finalises
the bag and writes the report (:mod:`~snake_head_sim.tools.report`) into ``<out>/report``. Output folder: ``bag/``
(rosbag2, MCAP), ``logs/`` (one log per child), ``report/`` (plots, ``summary.json``) and
``demo.json`` (per-waypoint results and the checks).

Exit 0 only when every waypoint was planned and reached (head tip within 5 mm of the goal in the
sim, read from the sim's robot markers), the sim's min obstacle distance stayed > 0, its ZMP
stayed inside the support polygon and the joint tracking RMS is ≤ 1° on every joint; otherwise
exit 1 with the first failure named on stderr. Bad input (scenario, ``--out`` holding a previous
run without ``--overwrite``, ``--foxglove`` port in use) is refused before anything starts.

The demo lists every file and folder it wrote in ``<out>/demo_manifest.json`` (:data:`MANIFEST`),
and ``--overwrite`` removes what that list names and nothing else: the user's own files in the
folder stay, and a non-empty folder without a manifest (not a demo's) is refused. SIGTERM stops
the demo as Ctrl-C does — its children are stopped by pid, not left running — and a second
signal while they stop is ignored.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import socket
import sys
import time
from pathlib import Path

import numpy as np

from snake_head_msgs_py import topics
from snake_head_planner.cli.plan_command import CommandError
from snake_head_sim.tools import demo_children as dc

HEAD_TOL_M = 0.005  # the "waypoint reached": head tip within 5 mm in the sim
TRACKING_RMS_DEG = 1.0  # the joint tracking bound, every joint
SETTLE_NS = 300_000_000  # sim ns after a trajectory's end before the waypoint is judged
PLAN_TIMEOUT_S = 60.0  # wall s for a plan status (planning takes up to a few s on 2 shared cores)
UP_TIMEOUT_S = 60.0  # wall s for all children to be up (imports, pybullet, discovery)
DEFAULT_APPROACH = (-0.1, 0.0, 0.45, 0.0, 1.0, 1.0)  # first goal from rest: head over the base
_OUTPUTS = ("bag", "logs", "report", "demo.json", "foxglove_layout.json")
MANIFEST = "demo_manifest.json"  # what a demo wrote into --out: what --overwrite may remove


# every child is started in --namespace (-r __ns:=...; nothing for the default /), the sim and
# the planner with the namespace as their TF frame prefix (robot1/link_1 on the shared /tf)
def _frame_prefix_args(o) -> list[str]:
    ns = topics.namespace(o.namespace)
    return [] if ns == "/" else ["-p", f"frame_prefix:={ns.strip('/')}/"]


def _sim_args(o) -> list[str]:
    args = ["--ros-args", *topics.namespace_args(o.namespace), "--params-file", str(o.config / "sim.yaml"),
            "-p", f"real_time_factor:={float(o.rtf)!r}", *_frame_prefix_args(o)]
    if o.start_q is not None:
        args += ["-p", "initial_joint_positions:=[" + ",".join(repr(float(v)) for v in o.start_q) + "]"]
    return args


def _planner_args(o) -> list[str]:
    return ["--ros-args", *topics.namespace_args(o.namespace), "--params-file", str(o.config / "planner.yaml"),
            "-p", "use_sim_time:=true", "-p", f"avoidance:={'false' if o.no_avoidance else 'true'}",
            *_frame_prefix_args(o)]


def _obstacle_args(o) -> list[str]:
    return ["--ros-args", *topics.namespace_args(o.namespace), "-p", "use_sim_time:=true",
            "-p", f"obstacles_file:={o.scenario}"]


def _recorder_args(o) -> list[str]:
    return ["--ros-args", *topics.namespace_args(o.namespace), "-p", "use_sim_time:=true",
            "-p", f"output:={o.out / 'bag'}", "-p", "all:=true"]


def _planner_ready(c) -> bool:
    # and the planner's /joint_states subscription seen beside the runner's own: a goal sent
    # before the planner has a joint state is refused no_state
    return (c.goal_pub.get_subscription_count() > 0 and c.status_sub.get_publisher_count() > 0
            and c.trajectory_sub.get_publisher_count() > 0
            and c.node.count_subscribers(topics.relative(topics.JOINT_STATES)) >= 2)


CHILDREN = (
    dc.ChildSpec("sim_node", "snake_head_sim.node.sim_node", _sim_args,
                 lambda c: len(c.obs.joint_t) > 0, "first joint state received"),
    dc.ChildSpec("planner_node", "snake_head_planner.node.planner_node", _planner_args,
                 _planner_ready, "goal, plan status, trajectory and joint state topics matched"),
    dc.ChildSpec("obstacle_node", "snake_head_sim.node.obstacle_node", _obstacle_args,
                 lambda c: c.node.count_publishers(topics.relative(topics.OBSTACLES)) > 0, "obstacles publisher seen"),
    # the runner itself never subscribes to snake_head/zmp: a subscriber there is the recorder
    dc.ChildSpec("recorder_node", "snake_head_sim.node.recorder_node", _recorder_args,
                 lambda c: c.node.count_subscribers(topics.relative(topics.ZMP)) > 0, "recording subscriptions seen"),
)
"""The demo's nodes, started in this order; a row whose module is not installed is stood in for."""


_DESCRIPTION = (
    "Starts the sim, planner, obstacle and recorder nodes as child processes on a private ROS domain, "
    "waits until each is up, sends the scenario's head waypoints one by one (each once the previous "
    "motion has been tracked), with one progress line per waypoint, stops every child, finalises the bag "
    "and writes the report. Output folder: bag/ (rosbag2, MCAP), logs/ (one log per child), report/ "
    "(plots, summary.json) and demo.json (per-waypoint results and the checks).")


def add_demo_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the suite end to end on a scenario, record it and write the report",
                       description=_DESCRIPTION)
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default %(default)s)")
    p.add_argument("--overwrite", action="store_true", help="replace a previous run in --out")
    p.add_argument("--no-avoidance", action="store_true", help="plan without avoidance: shows the collisions")
    p.add_argument("--rtf", type=float, default=1.0, help="sim real-time factor (0 = as fast as possible)")
    p.add_argument("--scenario", type=Path, default=None,
                   help="scenario file (default config/scenarios/paper_obstacles.yaml)")
    p.add_argument("--waypoints", default=None, metavar="SELECT",
                   help="waypoints to send, by name: 'a-f8' (a range), 'e,f1,f2' or both (default: all)")
    p.add_argument("--approach", type=float, nargs=6, default=DEFAULT_APPROACH, metavar=("X", "Y", "Z", "TX",
                                                                                         "TY", "TZ"),
                   help="first goal from rest before the waypoints (default %(default)s)")
    p.add_argument("--no-approach", action="store_true", help="send the waypoints from rest directly")
    p.add_argument("--start", choices=("rest", "approach"), default="rest",
                   help="the sim's initial pose: rest (default), or already at the approach goal's planned "
                        "configuration (no motion from rest; the approach goal is then not sent)")
    p.add_argument("--foxglove", action="store_true", help="serve the live topics on ws://localhost:PORT")
    p.add_argument("--foxglove-port", type=int, default=8765, help="Foxglove WebSocket port (default %(default)s)")
    p.add_argument("--no-gif", action="store_true", help="skip the report's animation")
    p.add_argument("--namespace", default="/", metavar="NS",
                   help="start every node in NS (e.g. /robot1: /robot1/joint_states, /robot1/sim_node, ...; "
                        "/clock, /tf and /diagnostics stay global); default /")
    p.set_defaults(func=run_demo)


def select_waypoints(waypoints, select: str | None) -> list:
    """The waypoints named by ``select`` ('a-f8', 'e,f1', ...), in scenario order; all for None."""
    if not select:
        return list(waypoints)
    names = [w.name for w in waypoints]
    chosen: set[int] = set()
    for part in (s.strip() for s in select.split(",")):
        ends = part.split("-") if part not in names else [part]
        if len(ends) not in (1, 2) or any(e not in names for e in ends):
            raise CommandError(f"--waypoints: {part!r} names no waypoint (have {', '.join(names)})")
        lo, hi = names.index(ends[0]), names.index(ends[-1])
        if hi < lo:
            raise CommandError(f"--waypoints: range {part!r} runs backwards")
        chosen.update(range(lo, hi + 1))
    return [waypoints[i] for i in sorted(chosen)]


def _check_inputs(args: argparse.Namespace, robot):
    """Everything refusable before a process starts; returns (scenario, waypoints)."""
    from snake_head_planner.discretize.discretization import rest_joint_positions
    from snake_head_planner.judge.clearance import link_clearances, sphere_array
    from snake_head_planner.model.kinematics import link_frames
    from snake_head_planner.studies.scenario import check_scenario, load_scenario

    if not (math.isfinite(args.rtf) and 0.0 <= args.rtf <= 100.0):
        raise CommandError(f"--rtf must be in [0, 100] (0 = as fast as possible), got {args.rtf}")
    try:
        args.namespace = topics.namespace(args.namespace)
    except ValueError as exc:
        raise CommandError(f"--namespace: {exc}") from None
    try:
        scenario = load_scenario(args.scenario)
        check_scenario(robot, scenario)
    except (OSError, ValueError) as exc:
        raise CommandError(str(exc).splitlines()[0]) from None
    if scenario.spheres:
        ds = link_clearances(robot, link_frames(robot, rest_joint_positions(robot)), sphere_array(scenario.spheres)).ds
        if ds.min() < 0.0:
            m, k = np.unravel_index(int(np.argmin(ds)), ds.shape)
            raise CommandError(f"{args.scenario}: sphere {scenario.spheres[m].id} sits inside the robot at rest "
                               f"({robot.link_names[k]}, {-ds[m, k] * 1e3:.1f} mm deep)")
    waypoints = select_waypoints(scenario.waypoints, args.waypoints)
    args.start_q = None
    if args.start == "approach":
        from snake_head_planner.motion.plan import plan_head_pose

        plan = plan_head_pose(robot, args.approach[:3], args.approach[3:], obstacles=scenario.spheres)
        if not plan.ok:
            raise CommandError(f"--start approach: the approach goal cannot be planned: {plan.reason}")
        args.start_q = np.asarray(plan.q, dtype=float)
    previous_run(args.out, args.overwrite)
    if args.foxglove:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind(("127.0.0.1", args.foxglove_port))
            except OSError:
                raise CommandError(f"--foxglove: port {args.foxglove_port} is in use") from None
    return scenario, waypoints


def previous_run(out: Path, overwrite: bool) -> dict:
    """The manifest of the demo run in ``out`` ({} for a new or empty folder); CommandError for a
    non-empty folder without one (not a demo's: nothing in it is ours to remove), for a previous run
    without ``overwrite``, and for a manifest the demo did not finish (a run killed outright)."""
    if out.exists() and not out.is_dir():
        raise CommandError(f"--out {out} is not a folder")
    if not out.is_dir() or not any(out.iterdir()):
        return {}
    path = out / MANIFEST
    if not path.is_file():
        raise CommandError(f"--out {out} is not empty and holds no {MANIFEST} (not a demo's folder): "
                           "choose an empty or new folder")
    try:
        manifest = json.loads(path.read_text())
        files, dirs, complete = list(manifest["files"]), list(manifest["dirs"]), manifest["complete"] is True
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise CommandError(f"{path}: not a demo manifest ({exc})") from None
    if not overwrite:
        raise CommandError(f"--out {out} holds a previous run: use --overwrite or another folder")
    if not complete:
        raise CommandError(f"--out {out}: the previous demo was killed before listing what it wrote ({path}): "
                           "remove its outputs yourself or choose another folder")
    root = out.resolve()
    for rel in files + dirs:
        if not (root / rel).resolve().is_relative_to(root):
            raise CommandError(f"{path}: {rel!r} is outside {out}")
    return {"files": files, "dirs": dirs}


def _written(out: Path) -> dict:
    """Every file and folder under the demo's outputs in ``out``, relative to it (POSIX)."""
    files, dirs = [], []
    for name in _OUTPUTS:
        top = out / name
        if top.is_file():
            files.append(name)
        elif top.is_dir():
            dirs.append(name)
            for base, subdirs, names in os.walk(top):
                rel = Path(base).relative_to(out)
                dirs += [(rel / d).as_posix() for d in subdirs]
                files += [(rel / f).as_posix() for f in names]
    return {"files": sorted(files), "dirs": sorted(dirs)}


def write_manifest(out: Path, complete: bool) -> None:
    """``out``'s manifest: what the demo's outputs hold now; ``complete`` once the run is over."""
    tmp = out / f".{MANIFEST}.tmp"
    tmp.write_text(json.dumps({"complete": complete, **_written(out)}, indent=1) + "\n")
    tmp.replace(out / MANIFEST)


def prepare_out(out: Path, previous: dict) -> None:
    """Remove what the ``previous`` run's manifest lists (files, then folders left empty: a folder
    holding a file of the user's stays), then claim the outputs; CommandError when an output the
    demo writes is still there (the user's), before anything is written."""
    for rel in previous.get("files", ()):
        path = out / rel
        if path.is_file() or path.is_symlink():
            path.unlink()
    for rel in sorted(previous.get("dirs", ()), key=lambda r: r.count("/"), reverse=True):
        try:
            (out / rel).rmdir()
        except OSError:  # missing, or not empty: a file of the user's is in it
            pass
    (out / MANIFEST).unlink(missing_ok=True)
    held = [name for name in _OUTPUTS if (out / name).exists()]
    if held:
        raise CommandError(f"--out {out}: {', '.join(held)} holds files no demo wrote: move them or choose "
                           "another folder")
    (out / "logs").mkdir(parents=True)
    write_manifest(out, complete=False)


def _stop_on_sigterm(_signum, _frame) -> None:
    """SIGTERM as Ctrl-C: the run's ``finally`` stops every child by its pid and closes the bag
    (the default action would end this process alone and leave the children running)."""
    raise KeyboardInterrupt


def run_demo(args: argparse.Namespace) -> int:
    from snake_head_planner.model.config import config_dir
    from snake_head_planner.model.robot import load_robot
    from snake_head_sim.tools.demo_run import DemoRun

    try:
        robot = load_robot()
        args.config = config_dir()
    except (OSError, ValueError) as exc:  # the same one line every node would refuse it with
        raise CommandError(str(exc)) from None
    args.scenario = args.scenario or args.config / "scenarios" / "paper_obstacles.yaml"
    scenario, waypoints = _check_inputs(args, robot)
    args.scenario = args.scenario.resolve()
    args.out = args.out.resolve()
    prepare_out(args.out, previous_run(args.out, args.overwrite))
    t0 = time.monotonic()
    previous_handler = signal.signal(signal.SIGTERM, _stop_on_sigterm)
    try:
        with dc.private_domain() as domain:
            result = DemoRun(args, robot, scenario, waypoints, domain).run()
        result["wall_s"] = round(time.monotonic() - t0, 1)
        (args.out / "demo.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    except RuntimeError as exc:
        raise CommandError(str(exc)) from None
    finally:
        signal.signal(signal.SIGTERM, previous_handler)
        write_manifest(args.out, complete=True)
    print(f"demo: {result['verdict']} in {result['wall_s']:.0f} s wall; report in {args.out / 'report'}")
    if result["failures"]:
        print(f"snake-head demo: {result['failures'][0]}", file=sys.stderr)
        return 1
    return 0
