"""The plots of ``snake-head report``: PNGs and a GIF, each with a title, labelled axes and units.

Every function takes arrays already computed by :mod:`~snake_head_sim.tools.report_data` (world frame, metres,
seconds of sim time, degrees for angles shown to people) and writes one file. matplotlib's Agg
backend, no display needed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_DPI = 110
_GIF_FRAMES = 48  # frames of the animation at most (a few MB at most, seconds to write)
_GIF_FPS = 8


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _sphere_mesh(centre, radius, n: int = 14):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2 + 1))
    return (centre[0] + radius * np.cos(u) * np.sin(v), centre[1] + radius * np.sin(u) * np.sin(v),
            centre[2] + radius * np.cos(v))


def plot_dmin(path: Path, t_s, per_sphere_m, sphere_ids, sim_t_s=None, sim_dmin_m=None,
              other: tuple | None = None) -> None:
    """d_min over time per sphere (the paper's Fig. 22), mm. ``per_sphere_m`` (N, M) recomputed
    link-envelope clearances; ``sim_*`` the sim's own min distance; ``other`` = (t_s, (N', M))
    of the run without avoidance, drawn dashed."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, sid in enumerate(sphere_ids):
        ax.plot(t_s, 1e3 * per_sphere_m[:, j], color=colours[j % len(colours)], label=f"sphere {sid}")
        if other is not None and other[1].shape[1] > j:
            ax.plot(other[0], 1e3 * other[1][:, j], "--", color=colours[j % len(colours)],
                    label=f"sphere {sid}, no avoidance")
    if sim_t_s is not None and len(sim_t_s):
        ax.plot(sim_t_s, 1e3 * np.asarray(sim_dmin_m), ":", color="k", lw=1, label="sim min_obstacle_distance")
    ax.axhline(0.0, color="r", lw=0.8)
    ax.set(title="Link-envelope distance to each sphere (Fig. 22)", xlabel="sim time (s)",
           ylabel="d_min (mm), < 0 = collision")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)


def plot_stability_time(path: Path, t_s, zmp_margin, com_margin, cop_margin) -> None:
    """ZMP, CoM and contact-CoP margins to their polygons over time (Fig. 23, left), mm."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(t_s, 1e3 * np.asarray(zmp_margin), label="ZMP margin (support polygon)")
    ax.plot(t_s, 1e3 * np.asarray(com_margin), label="CoM margin (support polygon)")
    ax.plot(t_s, 1e3 * np.asarray(cop_margin), label="contact CoP margin (contact hull)")
    ax.axhline(0.0, color="r", lw=0.8)
    ax.set(title="Stability margins over time (Fig. 23)", xlabel="sim time (s)",
           ylabel="signed distance inside polygon (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)


def plot_stability_top(path: Path, polygon, zmp, com, cop, base_points=None) -> None:
    """Top view: the support polygon (last sample), ZMP, CoM and CoP paths (Fig. 23, right), m."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 6))
    poly = np.vstack((polygon, polygon[:1]))
    ax.fill(poly[:, 0], poly[:, 1], alpha=0.15, color="tab:blue")
    ax.plot(poly[:, 0], poly[:, 1], color="tab:blue", label="support polygon (last sample)")
    if base_points is not None:
        ax.plot(base_points[:, 0], base_points[:, 1], "o-", color="0.5", ms=3, label="base chain (first joint state)")
    ax.plot(zmp[:, 0], zmp[:, 1], ".", ms=2, label="ZMP")
    ax.plot(com[:, 0], com[:, 1], ".", ms=2, label="CoM projection")
    good = np.all(np.isfinite(cop), axis=1)
    ax.plot(cop[good, 0], cop[good, 1], ".", ms=2, label="contact CoP")
    ax.set(title="ZMP, CoM and CoP in the support polygon, top view", xlabel="x (m)", ylabel="y (m)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, markerscale=4)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)


def plot_tracking(path: Path, t_s, error_deg, joint_names) -> None:
    """Commanded minus measured joint angle per joint over time, and the RMS per joint, degrees."""
    plt = _pyplot()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(9, 7))
    for j, name in enumerate(joint_names):
        ax.plot(t_s, error_deg[:, j], lw=0.8, label=name)
    ax.set(title="Joint tracking error (measured − commanded)", xlabel="sim time (s)", ylabel="error (deg)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=4)
    rms = np.sqrt(np.mean(error_deg**2, axis=0)) if len(error_deg) else np.zeros(len(joint_names))
    bx.bar(np.arange(len(joint_names)), rms)
    bx.axhline(1.0, color="r", lw=0.8, label="1° target")
    bx.set_xticks(np.arange(len(joint_names)), [n.replace("joint_", "") for n in joint_names])
    bx.set(title="RMS tracking error per joint", xlabel="joint", ylabel="RMS error (deg)")
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)


def _draw_scene(ax, spheres, chain=None, polygon=None, ground_z: float = 0.0) -> None:
    for s in spheres:
        x, y, z = _sphere_mesh(np.asarray(s.centre), s.radius)
        ax.plot_wireframe(x, y, z, color="tab:red", lw=0.4, alpha=0.6)
    if chain is not None:
        ax.plot(chain[:, 0], chain[:, 1], chain[:, 2], "o-", color="0.3", ms=2, lw=2)
    if polygon is not None and len(polygon):
        poly = np.vstack((polygon, polygon[:1]))
        ax.plot(poly[:, 0], poly[:, 1], np.full(len(poly), ground_z), color="tab:blue", lw=1)


def _box_axes(ax, points) -> None:
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * max((hi - lo).max(), 0.1)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(max(centre[2] - half, -0.05), max(centre[2] - half, -0.05) + 2 * half)
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")


def plot_head_path(path: Path, head, spheres, final_chain) -> None:
    """The head tip path in 3-D with the spheres and the final pose of the chain, m."""
    plt = _pyplot()
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    _draw_scene(ax, spheres, final_chain)
    ax.plot(head[:, 0], head[:, 1], head[:, 2], color="tab:green", lw=1.5, label="head tip path")
    ax.scatter(*head[-1], color="tab:green", s=20)
    pts = np.vstack([head, final_chain] + [np.asarray(s.centre)[None] for s in spheres])
    _box_axes(ax, pts)
    ax.set_title("Head tip path with the spheres (world frame)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)


def write_animation(path: Path, t_s, chains, spheres, polygons, ground_z: float) -> int:
    """GIF of the robot (chain polyline) with the spheres and the support polygon; returns the
    number of frames. ``chains`` (N, 18, 3) m; ``polygons`` one (K, 2) array or None per frame."""
    import imageio.v2 as imageio

    plt = _pyplot()
    idx = np.unique(np.linspace(0, len(chains) - 1, min(_GIF_FRAMES, len(chains))).round().astype(int))
    pts = np.vstack([chains.reshape(-1, 3)] + [np.asarray(s.centre)[None] for s in spheres])
    frames = []
    fig = plt.figure(figsize=(5, 4.5))
    for i in idx:
        fig.clf()
        ax = fig.add_subplot(projection="3d")
        _draw_scene(ax, spheres, chains[i], polygons[i], ground_z)
        _box_axes(ax, pts)
        ax.set_title(f"snake_head run, t = {t_s[i]:.2f} s (sim)")
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    imageio.mimsave(path, frames, duration=1.0 / _GIF_FPS, loop=0)
    return len(frames)
