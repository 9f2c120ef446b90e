"""PNG figures of the Section 3 studies (matplotlib, Agg backend): Figs. 15, 16 and 17."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .types import FloatArray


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


def plot_threshold_study(log10_t: FloatArray, enm: FloatArray, path: Path, title: str) -> None:
    """Fig. 17: E_nm per log10 E_t (K,) over the curves, enm (curves, K): min, quartiles, max."""
    plt = _pyplot()
    q = np.quantile(enm, [0.0, 0.25, 0.5, 0.75, 1.0], axis=0)
    fig, ax = plt.subplots(figsize=(8, 5))
    ax.fill_between(log10_t, q[1], q[3], color="tab:blue", alpha=0.3, label="quartiles")
    ax.plot(log10_t, q[2], "o-", color="tab:blue", label="median")
    ax.plot(log10_t, q[0], "v--", color="tab:green", label="min")
    ax.plot(log10_t, q[4], "^--", color="tab:red", label="max")
    ax.set_xlabel("log10 E_t (E_t in 1/m)")
    ax.set_ylabel("discretization error E_nm (modified method)")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
