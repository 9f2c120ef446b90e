"""PNG figures of the Section 3 studies (matplotlib, Agg backend): Figs. 15, 16 and 17."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from snake_head_planner.model.types import FloatArray

PAPER_PLATEAU = 0.3649  # Sec. 3.2: the max E_nm of Fig. 17 for log10 E_t >= 3.21


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_head_points(points: FloatArray, path: Path, title: str) -> None:
    """Fig. 15: the valid head points (N, 3), m, in the world frame."""
    plt = _pyplot()
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    step = max(1, points.shape[0] // 20000)  # a readable cloud; the hull uses every point
    p = points[::step]
    sc = ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=p[:, 2], s=1, cmap="viridis")
    fig.colorbar(sc, ax=ax, shrink=0.6, label="head z (m)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_hull(points: FloatArray, path: Path, title: str, curve: FloatArray | None = None) -> None:
    """Fig. 16: the convex hull (polyhedron) of points (N, 3), m; ``curve`` drawn as a line."""
    from scipy.spatial import ConvexHull

    plt = _pyplot()
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    if points.shape[0] >= 4:
        hull = ConvexHull(points)
        ax.plot_trisurf(points[:, 0], points[:, 1], points[:, 2], triangles=hull.simplices,
                        alpha=0.35, color="tab:blue", edgecolor="k", linewidth=0.2)
    if curve is not None:
        ax.plot(curve[:, 0], curve[:, 1], curve[:, 2], color="tab:red", lw=1.5, label="head trajectory")
        ax.legend(loc="upper left")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_threshold_study(log10_t: FloatArray, enm: FloatArray, path: Path, title: str,
                         enm_eq17: FloatArray | None = None, bound: float | None = None) -> None:
    """Fig. 17: E_nm per log10 E_t (K,) over the curves, enm (curves, K): min, quartiles, max;
    ``enm_eq17`` (curves, K) adds the max of Eq. (17) itself, ``bound`` its upper bound, and the
    paper's plateau 0.3649 is drawn for reference."""
    plt = _pyplot()
    q = np.quantile(enm, [0.0, 0.25, 0.5, 0.75, 1.0], axis=0)
    fig, ax = plt.subplots(figsize=(8, 5))
    ax.fill_between(log10_t, q[1], q[3], color="tab:blue", alpha=0.3, label="quartiles")
    ax.plot(log10_t, q[2], "o-", color="tab:blue", label="median")
    ax.plot(log10_t, q[0], "v--", color="tab:green", label="min")
    ax.plot(log10_t, q[4], "^--", color="tab:red", label="max")
    if enm_eq17 is not None:
        ax.plot(log10_t, enm_eq17.max(axis=0), ":", color="tab:purple", label="max, Eq. (17) (L normalised)")
    if bound is not None:
        ax.axhline(bound, color="k", lw=1, label=f"bound of Eq. (17): {bound:.4f}")
    ax.axhline(PAPER_PLATEAU, color="tab:orange", lw=1, ls="-.", label=f"paper's plateau {PAPER_PLATEAU}")
    ax.set_xlabel("log10 E_t (E_t in 1/m)")
    ax.set_ylabel("discretization error E_nm (modified method)")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_readings(log10_t: FloatArray, readings: dict, path: Path, title: str, bound: float | None = None) -> None:
    """Fig. 17 of several readings side by side: ``readings`` maps a name to (E_nm headline,
    E_nm of Eq. 17), each (curves, K); median and max of both per log10 E_t (K,)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(11, 5))
    colours = ("tab:blue", "tab:red", "tab:green", "tab:purple")
    for colour, (name, (headline, eq17)) in zip(colours, readings.items()):
        ax.plot(log10_t, np.median(headline, axis=0), "o-", color=colour, label=f"{name}: median, s(t_m)")
        ax.plot(log10_t, headline.max(axis=0), "^--", color=colour, label=f"{name}: max, s(t_m)")
        ax.plot(log10_t, np.median(eq17, axis=0), "s:", color=colour, alpha=0.6, label=f"{name}: median, Eq. (17)")
        ax.plot(log10_t, eq17.max(axis=0), "v:", color=colour, alpha=0.6, label=f"{name}: max, Eq. (17)")
    if bound is not None:
        ax.axhline(bound, color="k", lw=1, label=f"bound of Eq. (17): {bound:.4f}")
    ax.axhline(PAPER_PLATEAU, color="tab:orange", lw=1, ls="-.", label=f"paper's plateau {PAPER_PLATEAU}")
    ax.set_xlabel("log10 E_t (E_t in 1/m)")
    ax.set_ylabel("discretization error E_nm")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
