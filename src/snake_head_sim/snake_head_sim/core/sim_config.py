"""The settings of a :class:`~snake_head_sim.core.simulation.Simulation`: the physics world, the joint loop and the
stability outputs (defaults in config/sim.yaml, read by :mod:`~snake_head_sim.node.sim_params`). No ROS.
"""

from __future__ import annotations

from dataclasses import dataclass

from snake_head_planner.judge.acceptance import DEFAULT_MAX_OBSTACLES
from snake_head_sim.core.physics import WorldParams


@dataclass(frozen=True)
class SimParams:
    """Settings of :class:`Simulation`; defaults in config/sim.yaml (see :mod:`~snake_head_sim.node.sim_params`).

    Attributes:
        world: physics settings.
        pd_frequency: Hz, natural frequency of every joint's PD loop.
        pd_damping_ratio: damping ratio of the PD loops.
        pd_min_stiffness: N m/rad, diagonal floor of the PD stiffness (see
        :func:`~snake_head_sim.core.control.pd_gains`).
        gravity_compensation: add the model/ground gravity torques of :mod:`~snake_head_sim.core.control`.
        contact_band: m, height above the ground below which a box corner counts as support.
        model_period: steps between updates of the gravity feedforward and the PD gain
            matrices (>= 1).
        stability_period: steps between stability samples (0: none).
        stability_window: steps over which one stability sample is measured (>= 1).
        max_obstacles: the most spheres a set may hold (:meth:`.Acceptance.spheres_clear`).
        pd_integral_time: s, integral time ``T_i`` of the loop's integral action (0: a pure PD):
            ``tau_I <- tau_I (1 - dt / INTEGRAL_LEAK_S) + Kp (q_ref - q) dt / T_i`` (a leaky
            integrator: an error the ground's friction holds does not wind it up), each joint's
            ``tau_I`` held within ``INTEGRAL_SHARE`` of the effort limit. It removes the static error the gravity
            model's ground pressure leaves (joint 7 stayed 0.78 deg off holding the base flat
            under a raised head: 6 mm at the head).
    """

    world: WorldParams
    pd_frequency: float
    pd_damping_ratio: float
    pd_min_stiffness: float
    gravity_compensation: bool
    contact_band: float
    model_period: int
    stability_period: int
    stability_window: int
    max_obstacles: int = DEFAULT_MAX_OBSTACLES
    pd_integral_time: float = 0.0

    def __post_init__(self) -> None:
        if self.model_period < 1:
            raise ValueError(f"model_period must be >= 1 step, got {self.model_period}")
        if not 1 <= self.stability_window or (self.stability_period and self.stability_window > self.stability_period):
            raise ValueError(
                f"stability_window must be in 1..stability_period, got {self.stability_window} "
                f"with period {self.stability_period}"
            )
