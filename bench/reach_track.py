"""Track planned trajectories in the sim core (no ROS) and measure them against the reach targets.

Used by bench/reach.py (``--parts track``). One run: a :class:`snake_head_sim.core.simulation.Simulation`
with the node's defaults (config/sim.yaml through ``params.node_config(load_defaults()).sim``),
the robot spawned at the trajectory's start, ``SETTLE_S`` to let the contacts settle, then the
trajectory fed with ``accept_trajectory`` and stepped until its end + ``AFTER_S``. Every
``CHUNK`` steps (the sim's stability period, 40 ms at 25 Hz) the bench reads:

* base slide: horizontal displacement of link_1's origin from where it was after settling, m;
* the stability samples of the sim (ZMP by momentum, Eqs. 29-42, against the core's support
  polygon; contact centre of pressure against the contact-point hull): their margins, m (> 0 inside);
* box-corner ground clearance of every link (``validity.link_ground_clearance``), m;
* for the slide diagnosis: the lowest upper-part corner (links 8-17) and the ground contact
  normal force on the upper part vs the whole robot, N.

At the end: head tip (sim link frames) to the goal, m, and to the planned final configuration's
tip at the sim's base pose (what the tracking alone misses), m.

Beside the measurement, the planner's quasi-static friction model (``friction.friction_use`` of
the planned positions, no sim) predicts whether the base slips: more than SLIDE_TOL (1 mm) of
dragged travel where the friction use exceeds 1 (the bare model), or 1 / FRICTION_SAFETY (the
acceptance's line); :func:`track_table` sets that against the measured slide (> 5 mm) in a
confusion table.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
import pybullet
from tqdm import tqdm

from snake_head_planner.judge.friction import FRICTION_SAFETY, friction_use, slip_travel
from snake_head_planner.judge.validity import link_ground_clearance
from snake_head_planner.model.kinematics import chain_points, chain_points_from_frames
from snake_head_planner.model.tolerances import SLIDE_TOL
from snake_head_sim.core.physics import contacts_from
from snake_head_sim.core.simulation import Simulation
from snake_head_sim.node.sim_params import load_defaults, node_config

# s, the robot settles after the spawn: a raised pose set down on the ground rings at ~4 Hz, its ZMP
# swinging +-15 mm about the CoM 0.3 s after the spawn and +-4 mm after 2-3 s (the 4 pair runs whose
# sim ZMP left the polygon after a 0.3 s settle all did so 0.06-0.18 s into the motion, at a
# 0.3-1.1 mm planned swing)
SETTLE_S = 3.0
AFTER_S = 1.0  # s, kept stepping after the trajectory's end
SLIDE_ONSET = 0.001  # m, base slide that counts as "started sliding"
SLIDE_LIMIT = 0.005  # m, the base slide target
TIP_LIMIT = 0.005  # m, the head tip target at the end
PENETRATION_TOL = 0.001  # m, pybullet's contact solver lets a resting box sink this much (not "through")
LIFTOFF_SHARE = 0.01  # 1, upper-part share of the ground force below which it is off the ground


@dataclass(frozen=True)
class TrackResult:
    """One tracked trajectory (m, s; margins > 0 inside their polygon)."""

    duration: float  # s, the trajectory's
    slide_max: float  # m, largest link_1 origin displacement (horizontal) during the run
    slide_end: float  # m, at the end of the run
    slide_onset: float  # s from the trajectory start when the slide first exceeds SLIDE_ONSET (nan: never)
    base_yaw: float  # rad, largest |heading change| of link_1
    joint_error: float  # rad, largest |measured - reference| of any joint during the run
    zmp_margin: float  # m, min over the run
    cop_margin: float  # m, min over the run (contact CoP vs contact hull)
    com_margin: float  # m, min over the run
    tip_error: float  # m, sim head tip to the goal at the end
    tip_tracking: float  # m, sim head tip to the planned final tip (sim base pose)
    clearance: float  # m, min box-corner ground clearance, all links
    upper_clearance: float  # m, min over links 8-17
    upper_load_onset: float  # 1, share of the ground normal force on links 8-17 at the slide onset (nan: no slide)
    liftoff: float  # s from the trajectory start when links 8-17 carry < 1 % of the weight (nan: never)
    slide_at_liftoff: float  # m, base slide by then (nan: never lifted off)
    friction_use: float  # 1, the planner's friction model: largest use over the planned motion (> 1: slips)
    predicted_slip: float  # m, the model's slip: dragged travel where the use > 1
    predicted_slip_margin: float  # m, ... where the use > 1 / FRICTION_SAFETY (what the acceptance judges)


def sim_params():
    """The sim node's defaults (config/sim.yaml)."""
    return node_config(load_defaults()).sim


def _yaw(frame: np.ndarray) -> float:
    return float(np.arctan2(frame[1, 0], frame[0, 0]))


def _upper_load(sim: Simulation, n_base_links: int) -> float:
    """Share of the ground normal force carried by the upper part now (links n_base_links+1..17;
    pybullet's link index of link k is k - 2, link_1 being the base, -1)."""
    raw = sim.world.read_contacts()
    forces = contacts_from(raw).forces
    if forces.sum() <= 0.0:
        return 0.0
    links = np.array([c[3] for c in raw], dtype=int)  # field 3: the robot's link index
    return float(forces[links >= n_base_links - 1].sum() / forces.sum())


def _set_upper_friction(sim: Simulation, robot, mu: float) -> None:
    """Diagnosis only: Coulomb friction ``mu`` of links n_base_links+1..17 (pybullet multiplies it
    by the ground's, 1: ``mu`` is the contact's coefficient)."""
    for link in range(robot.n_base_links - 1, robot.n_links - 1):
        pybullet.changeDynamics(sim.world.body, link, lateralFriction=mu, physicsClientId=sim.world.client)


def track(robot, params, trajectory, goal: np.ndarray, upper_friction: float | None = None) -> TrackResult:
    """Run ``trajectory`` (:class:`snake_head_planner.motion.timing.Trajectory`, from its first point at
    rest) in a fresh sim and measure it against ``goal`` (3,) m, world frame.
    ``upper_friction``: a diagnosis, the upper part's friction coefficient instead of sim.yaml's."""
    chunk = max(1, params.stability_period)
    with Simulation(robot, params, q0=trajectory.positions[0]) as sim:
        if upper_friction is not None:
            _set_upper_friction(sim, robot, upper_friction)
        sim.step(int(round(SETTLE_S / params.world.time_step)))
        sim.stability_samples()  # the settling transient is not the trajectory's
        base0 = sim.world.base_frame()
        xy0, yaw0 = base0[:2, 3].copy(), _yaw(base0)
        t0 = sim.time
        sim.accept_trajectory(robot.joint_names, trajectory.times, trajectory.positions,
                              trajectory.velocities, trajectory.accelerations)
        end = t0 + trajectory.duration + AFTER_S
        slides, stamps, clear, upper, yaws, loads, errors, samples = [], [], [], [], [], [], [], []
        while sim.time < end:
            sim.step(chunk)
            frames = sim.world.link_motion(velocities=False).frames
            slides.append(np.linalg.norm(frames[0, :2, 3] - xy0))
            yaws.append(abs(np.angle(np.exp(1j * (_yaw(frames[0]) - yaw0)))))
            stamps.append(sim.time - t0)
            c = link_ground_clearance(robot, frames)
            clear.append(c.min())
            upper.append(c[robot.n_base_links:].min())
            loads.append(_upper_load(sim, robot.n_base_links))
            errors.append(np.abs(sim.joint_states().positions - sim.reference().positions).max())
            samples.extend(sim.stability_samples())
        final = sim.link_motion().frames
        tip = chain_points_from_frames(robot, final)[-1]
        planned_tip = chain_points(robot, trajectory.positions[-1], final[0])[-1]
    slides = np.array(slides)
    moving = np.flatnonzero(slides > SLIDE_ONSET)
    off = np.flatnonzero(np.array(loads) < LIFTOFF_SHARE)
    return TrackResult(
        duration=trajectory.duration,
        slide_max=float(slides.max()),
        slide_end=float(slides[-1]),
        slide_onset=float(stamps[moving[0]]) if moving.size else float("nan"),
        base_yaw=float(max(yaws)),
        joint_error=float(max(errors)),
        zmp_margin=float(min(s.zmp_margin for s in samples)),
        cop_margin=float(np.nanmin([s.cop_margin for s in samples])),
        com_margin=float(min(s.com_margin for s in samples)),
        tip_error=float(np.linalg.norm(tip - goal)),
        tip_tracking=float(np.linalg.norm(tip - planned_tip)),
        clearance=float(min(clear)),
        upper_clearance=float(min(upper)),
        upper_load_onset=float(loads[moving[0]]) if moving.size else float("nan"),
        liftoff=float(stamps[off[0]]) if off.size else float("nan"),
        slide_at_liftoff=float(slides[off[0]]) if off.size else float("nan"),
        **friction_prediction(robot, trajectory.positions),
    )


def friction_prediction(robot, positions: np.ndarray) -> dict[str, float]:
    """The planner's friction model on planned positions (T, 16): largest use and predicted slip, m."""
    use = friction_use(robot, positions)
    return {"friction_use": float(use.use.max()), "predicted_slip": float(slip_travel(use, 1.0)[-1]),
            "predicted_slip_margin": float(slip_travel(use, 1.0 / FRICTION_SAFETY)[-1])}


def track_trajectories(robot, cases: list, upper_friction: float | None = None) -> list[TrackResult]:
    """:func:`track` for every (trajectory, goal) case, with a progress bar."""
    params = sim_params()
    return [track(robot, params, traj, np.asarray(goal, float), upper_friction)
            for traj, goal in tqdm(cases, desc="sim tracking", file=sys.stderr)]


def _row(name: str, values: np.ndarray, scale: float, passed: np.ndarray | None, target: str) -> str:
    v = values * scale
    ok = "" if passed is None else f"{passed.sum()}/{passed.size}"
    return (f"| {name} | {np.nanpercentile(v, 50):.2f} | {np.nanpercentile(v, 95):.2f} | {np.nanmax(v):.2f} | "
            f"{np.nanmin(v):.2f} | {ok} | {target} |")


def track_table(robot, results: list[TrackResult], available: int, upper_friction: float | None = None,
                what: str = "from-rest") -> None:
    """Print the tracking table (mm; pass counts against the targets)."""
    if not results:
        print("\n## sim tracking: no trajectory to track")
        return
    f = {name: np.array([getattr(r, name) for r in results]) for name in TrackResult.__dataclass_fields__}
    print()
    print(f"## sim tracking: {len(results)} of the {available} {what} trajectories in the sim core "
          f"(config/sim.yaml defaults{'' if upper_friction is None else f'; DIAGNOSIS: upper-part friction {upper_friction:g}'}), "
          f"settle {SETTLE_S:g} s, run to the end + {AFTER_S:g} s")
    print("| quantity (mm) | p50 | p95 | max | min | pass | target |")
    print("|---|---|---|---|---|---|---|")
    print(_row("base slide, max over run", f["slide_max"], 1e3, f["slide_max"] <= SLIDE_LIMIT, "<= 5 mm"))
    print(_row("base slide at the end", f["slide_end"], 1e3, None, ""))
    print(_row("sim ZMP margin, min over run", f["zmp_margin"], 1e3, f["zmp_margin"] > 0.0, "> 0 (inside)"))
    print(_row("contact CoP margin, min over run", f["cop_margin"], 1e3, f["cop_margin"] > 0.0, "> 0 (inside)"))
    print(_row("CoM margin, min over run", f["com_margin"], 1e3, f["com_margin"] > 0.0, "> 0"))
    print(_row("head tip to goal at the end", f["tip_error"], 1e3, f["tip_error"] <= TIP_LIMIT, "<= 5 mm"))
    print(_row("head tip to planned final tip (sim base)", f["tip_tracking"], 1e3, None, ""))
    print(_row("min box-corner ground clearance, all links", f["clearance"], 1e3,
               f["clearance"] >= -PENETRATION_TOL, f">= -{PENETRATION_TOL * 1e3:g} mm"))
    print(_row("min box-corner ground clearance, links 8-17", f["upper_clearance"], 1e3,
               f["upper_clearance"] >= -PENETRATION_TOL, f">= -{PENETRATION_TOL * 1e3:g} mm"))
    print(_row("base heading change, max (mrad)", f["base_yaw"], 1e3, None, ""))
    print(_row("joint tracking error, max (deg)", np.degrees(f["joint_error"]), 1.0, None, ""))
    every = ((f["slide_max"] <= SLIDE_LIMIT) & (f["zmp_margin"] > 0) & (f["cop_margin"] > 0)
             & (f["tip_error"] <= TIP_LIMIT) & (f["clearance"] >= -PENETRATION_TOL))
    print(f"all targets met: {every.sum()}/{every.size}")
    slid = np.isfinite(f["slide_onset"])
    frac = f["slide_onset"][slid] / f["duration"][slid]
    print(f"slide diagnosis: {slid.sum()} runs slid > {SLIDE_ONSET * 1e3:g} mm; onset at "
          f"{_pcts(frac * 100)} % of the trajectory; upper part's share of the ground force at the onset "
          f"{_pcts(f['upper_load_onset'][slid] * 100)} %")
    confusion_table(results)
    off = np.isfinite(f["liftoff"])
    print(f"  upper part off the ground (< {LIFTOFF_SHARE:.0%} of the weight) in {off.sum()} runs, at "
          f"{_pcts(f['liftoff'][off] / f['duration'][off] * 100)} % of the trajectory; base slide by then "
          f"{_pcts(f['slide_at_liftoff'][off] * 1e3)} mm of max {_pcts(f['slide_max'][off] * 1e3)} mm")
    print(f"  trajectory duration p50 {np.percentile(f['duration'], 50):.1f} s; correlation of max slide with "
          f"duration {np.corrcoef(f['slide_max'], f['duration'])[0, 1]:+.2f}, with min ZMP margin "
          f"{np.corrcoef(f['slide_max'], f['zmp_margin'])[0, 1]:+.2f}")


def confusion_table(results: list[TrackResult]) -> None:
    """Print the friction model's predicted slip (> SLIDE_TOL of dragged travel where the use
    exceeds 1, and where it exceeds 1 / FRICTION_SAFETY: the acceptance's refusal) against the
    measured slide (> SLIDE_LIMIT)."""
    slid = np.array([r.slide_max for r in results]) > SLIDE_LIMIT
    use = np.array([r.friction_use for r in results])
    print(f"friction model vs sim (measured slip: base slide > {SLIDE_LIMIT * 1e3:g} mm; predicted: > "
          f"{SLIDE_TOL * 1e3:g} mm of dragged travel where the friction use is over the line); largest use "
          f"p50 {np.percentile(use, 50):.2f}, max {use.max():.2f}")
    print("| predicted | measured slip | measured no slip |")
    print("|---|---|---|")
    for line, field in (("1", "predicted_slip"), (f"1/{FRICTION_SAFETY:g}, the acceptance's", "predicted_slip_margin")):
        pred = np.array([getattr(r, field) for r in results]) > SLIDE_TOL
        print(f"| slip (line: use > {line}) | {(pred & slid).sum()} | {(pred & ~slid).sum()} |")
        print(f"| no slip (line: use > {line}) | {(~pred & slid).sum()} | {(~pred & ~slid).sum()} |")


def _pcts(v: np.ndarray) -> str:
    """'p50 / p95 / max' of v, or '-' when empty."""
    if v.size == 0:
        return "-"
    return f"{np.percentile(v, 50):.1f} / {np.percentile(v, 95):.1f} / {v.max():.1f} (p50/p95/max)"
