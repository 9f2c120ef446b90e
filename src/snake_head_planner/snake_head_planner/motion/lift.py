"""Lifting the links that rest on the ground off it, by the pitch joints alone.

The first (and, reversed, the last) part of a joint-space motion from a state with resting
links (:func:`~snake_head_planner.motion.joint_space.plan_joint_motion`): sampling cannot find it — the stable states with
links on the ground are a slab one contact height thick — so :func:`lift_path` searches a grid of
the pitch joints (:mod:`~snake_head_planner.judge.ground_contact` tells which points rest and which slide).

Units: rad.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable

import numpy as np

from snake_head_planner.judge import ground_contact
from snake_head_planner.judge.joint_checks import Budget, MotionChecks, default_moving_joints, segment_valid
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray, JointVector

# rad, grid step of the pitch joints on a lift off the ground: 99 deg / 9, so a joint reaches
# its limit in nine steps; each step is checked every `step` rad like any edge
LIFT_STEP = math.radians(11.0)
# rad: lift states stay this far inside the joint limits. A goal that supersedes a running lift
# splices onto it while a joint is still moving toward its next grid state; on a limit, any
# new motion from there overshot it (0.18 mrad, refused), and the quintic through two states
# on a limit landed round-off beyond it
_LIMIT_INSET = math.radians(3.0)

# lifts found so far (K, 16): the rest pose's, mostly. A start within _REUSE_TOL of one (a measured
# rest pose: the sim's joints sag by ~1e-5 rad; a state part-way along it) reuses its grid steps.
_LIFT_CACHE: list[FloatArray] = []
_LIFT_CACHE_SIZE = 16
_REUSE_TOL = 0.01  # rad


def lift_path(robot: Robot, q0: JointVector, checks: MotionChecks, step: float, budget: Budget) -> FloatArray | None:
    """A path (K, 16) rad from ``q0`` that lifts every resting link 10-17 off the ground
    (:mod:`~snake_head_planner.judge.ground_contact`), moving the upper pitch joints alone, to a state ``checks.air``
    accepts; None if none is found before ``budget`` is used up (``checks`` must count their
    states in ``budget.calls``: :class:`~snake_head_planner.judge.joint_checks.Guarded`) or the grid holds none
    (``budget.exhausted()`` tells which).

    Sampling cannot do this: the stable states with links resting on the ground are a slab
    one contact height thick. A lazy Dijkstra search does, on the grid ``q0 + k LIFT_STEP`` of
    the pitch joints (joints 9, 11, 13, 15; the yaw joints keep ``q0``'s angles, so in the
    rest pose the upper part curls up in its vertical plane, folding over the links still on
    the ground): states by ``checks.lift``, the fewest grid steps first; the edges of a found
    path are then checked every ``step`` rad and for sliding links, a failed edge removed and
    the search repeated. A lift found is kept and reused, checked again, from any start within
    0.01 rad of it (the measured rest pose, or a state part-way along it: a new goal spliced onto
    a running lift); a reuse costs the budget its recheck only.
    """
    q0 = np.asarray(q0, dtype=float)
    for kept in _LIFT_CACHE:
        reused = _rest_of_lift(robot, kept, q0)
        if reused is not None and _first_bad_edge(robot, reused, checks.lift, step) is None and checks.air(reused[-1]):
            return reused
    grid = _LiftGrid(robot, q0, checks)
    bad_edges: set[tuple] = set()
    while not budget.exhausted():
        nodes = grid.search(bad_edges, budget)
        if nodes is None:
            return None
        path = np.array([grid.state(n) for n in nodes])
        bad = _first_bad_edge(robot, path, checks.lift, step)
        if bad is None:
            if len(_LIFT_CACHE) >= _LIFT_CACHE_SIZE:
                _LIFT_CACHE.pop(0)
            _LIFT_CACHE.append(path)
            return path
        bad_edges.add((nodes[bad], nodes[bad + 1]))
    return None


class _LiftGrid:
    """The grid ``q0 + k LIFT_STEP`` of the upper pitch joints (inside the limits by
    ``_LIMIT_INSET``), its states judged lazily by ``checks.lift`` and remembered across
    searches, with how many points of each still rest on the ground."""

    def __init__(self, robot: Robot, q0: JointVector, checks: MotionChecks) -> None:
        self.robot, self.q0, self.checks = robot, q0, checks
        moving = default_moving_joints(robot)
        self.pitch = np.array([j for j in moving if robot.joint_types[j] == "pitch"])
        self.low = np.ceil((robot.lower_limits[self.pitch] - q0[self.pitch]) / LIFT_STEP - 1e-9).astype(int)
        self.high = np.floor((robot.upper_limits[self.pitch] - q0[self.pitch]) / LIFT_STEP + 1e-9).astype(int)
        self.origin = (0,) * self.pitch.size
        self.valid: dict[tuple[int, ...], bool] = {}
        self.resting = {self.origin: int(ground_contact.resting_points(robot, q0).sum())}
        self.good_edges: set[tuple] = set()  # half-way state checked

    def state(self, node: tuple[int, ...]) -> JointVector:
        q = self.q0.copy()
        lo, hi = self.robot.lower_limits[self.pitch], self.robot.upper_limits[self.pitch]
        q[self.pitch] = np.clip(q[self.pitch] + LIFT_STEP * np.array(node), lo + _LIMIT_INSET, hi - _LIMIT_INSET)
        return q

    def _step_ok(self, node: tuple[int, ...], nxt: tuple[int, ...], bad_edges: set[tuple]) -> bool:
        """Whether the grid step node -> nxt may be taken: nxt valid, and the half-way state too
        (checked first: most edges that fail, fail there)."""
        if nxt not in self.valid:
            q = self.state(nxt)
            self.valid[nxt] = self.checks.lift(q)
            if self.valid[nxt]:
                self.resting[nxt] = int(ground_contact.resting_points(self.robot, q).sum())
        if self.valid[nxt] and (node, nxt) not in self.good_edges:
            if not self.checks.lift(0.5 * (self.state(node) + self.state(nxt))):
                bad_edges.add((node, nxt))
                return False
            self.good_edges.add((node, nxt))
        return self.valid[nxt]

    def search(self, bad_edges: set[tuple], budget: Budget) -> list[tuple[int, ...]] | None:
        """Grid nodes from the origin to the first node with nothing resting that
        ``checks.air`` accepts, avoiding ``bad_edges``; None when none is found before
        ``budget`` is used up."""
        origin = self.origin
        steps, prev, queue = {origin: 0}, {}, [(self.resting[origin], 0, origin)]
        while queue and not budget.exhausted():
            _, d, node = heapq.heappop(queue)
            if d > steps[node]:
                continue
            if node != origin and self.resting[node] == 0 and self.checks.air(self.state(node)):
                nodes = [node]
                while nodes[-1] in prev:
                    nodes.append(prev[nodes[-1]])
                return nodes[::-1]
            for k in range(self.pitch.size):
                for sign in (1, -1):
                    nxt = node[:k] + (node[k] + sign,) + node[k + 1 :]
                    if not self.low[k] <= nxt[k] <= self.high[k] or (node, nxt) in bad_edges \
                            or steps.get(nxt, d + 2) <= d + 1 or not self._step_ok(node, nxt, bad_edges):
                        continue
                    steps[nxt], prev[nxt] = d + 1, node
                    # best first: a step costs 1, a point still on the ground 1 (A* with an
                    # inadmissible heuristic: a short lift fast, not the shortest)
                    heapq.heappush(queue, (d + 1 + self.resting[nxt], d + 1, nxt))
        return None


def _rest_of_lift(robot: Robot, kept: FloatArray, q0: JointVector) -> FloatArray | None:
    """The part of a kept lift ``kept`` (K, 16) still ahead of ``q0``, moved by ``q0``'s offset
    from it, with ``q0`` first; None if ``q0`` is more than ``_REUSE_TOL`` (max-abs) from every
    segment of it. A measured rest pose lies near its start; a goal that supersedes a running
    lift splices onto it part-way."""
    a, b = kept[:-1], kept[1:]
    d = b - a
    u = np.clip(np.einsum("kj,kj->k", q0 - a, d) / np.maximum(np.einsum("kj,kj->k", d, d), 1e-30), 0.0, 1.0)
    nearest = a + u[:, None] * d
    gap = np.abs(q0 - nearest).max(axis=1)
    k = int(np.argmin(gap))
    if gap[k] > _REUSE_TOL:
        return None
    ahead = kept[k + 1 :] + (q0 - nearest[k])
    ahead = np.clip(ahead, robot.lower_limits + _LIMIT_INSET, robot.upper_limits - _LIMIT_INSET)
    return np.vstack((q0, ahead))


def _edge_samples(a: JointVector, b: JointVector, step: float) -> FloatArray:
    count = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
    return a + (b - a) * (np.arange(count + 1)[:, None] / count)


def _first_bad_edge(robot: Robot, path: FloatArray, is_valid: Callable[[JointVector], bool], step: float) -> int | None:
    """Index of the first edge of ``path`` with an invalid state every ``step`` rad or a
    sliding link (:func:`~snake_head_planner.judge.ground_contact.slides`), else None."""
    for i, (a, b) in enumerate(zip(path[:-1], path[1:])):
        if not segment_valid(a, b, step, is_valid) or ground_contact.slides(robot, _edge_samples(a, b, step)):
            return i
    return None
