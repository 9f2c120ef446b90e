"""Compile (or load) every kernel of the core now, so that nothing timed later pays it:
``python -m snake_head_planner.cli.compile_kernels`` (``./dev`` runs it when it makes the
environment; numba keeps the machine code on disk, so later processes only load it)."""

from __future__ import annotations

import logging
from pathlib import Path

from snake_head_planner.curves import backbone, bezier, energy
from snake_head_planner.discretize import discretization, modified
from snake_head_planner.judge import collision, fast_validity, friction, stability, zmp
from snake_head_planner.model import kinematics, primitives
from snake_head_planner.model.compiled import available
from snake_head_planner.motion import reference, timing

_log = logging.getLogger(__name__)


def warm_all() -> dict[str, bool]:
    """The window fit, the judge's cheap path, the arc lengths and their inversion, the local
    energies, the arc-length root, the upper curve's samples, the 2-D hull, the Bishop frame, the forward kinematics,
    the rate check's segment peaks, the support margins, the polygon margins, the friction check, the ZMP's momentum
    rates, the self-collision sweep's axis distances and separating axes, the timing's
    spline evaluation: which can run compiled here."""
    return {"window fit": available("window fit", modified._warm_window_kernel),
            "validity": available("validity", fast_validity._warm_validity_kernel),
            "arc lengths": available("arc lengths", bezier._warm_arclength),
            "local energies": available("local energies", energy.warm_energy_kernel),
            "2-D hull": available("2-D hull", primitives.warm_hull_kernel),
            "contact merge": available("contact merge", primitives.warm_merge_kernel),
            "Bishop frame": available("Bishop frame", primitives.warm_frame_kernel),
            "forward kinematics": available("forward kinematics", kinematics.warm_kinematics_kernel),
            "arc-length root": available("arc-length root", backbone.warm_backbone_kernel),
            "upper samples": available("upper samples", discretization.warm_sample_kernel),
            "segment peaks": available("segment peaks", reference.warm_peaks_kernel),
            "support margins": available("support margins", stability.warm_support_kernel),
            "friction": available("friction", friction.warm_friction_kernel),
            "polygon margins": available("polygon margins", stability.warm_margin_kernel),
            "ZMP": available("ZMP", zmp.warm_zmp_kernel),
            "axis distances": available("axis distances", collision.warm_collision_kernel),
            "separating axes": available("separating axes", primitives.warm_obb_kernel),
            "spline": available("spline", timing.warm_spline_kernel)}


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    _log.info("kernels of %s", Path(__file__).resolve().parents[1])
    for kernel_name, ok in warm_all().items():
        _log.info("%s: %s", kernel_name, "compiled" if ok else "numpy/SciPy twin")
