"""Pictures of spatial arms: a 3-D stick figure along a motion among obstacles, and its GIF.

Matplotlib's 3-D axes (``mpl_toolkits.mplot3d``) with the Agg backend, as :mod:`vanet.viz.planar_plots`: every
function works headless and returns the figure it drew (and saves it when given a path). Obstacles
are the spatial ones of :mod:`vanet.planning.obstacles` (spheres, capsules, boxes), drawn as translucent
surfaces; a pose goal is drawn as its frame's three axes (x red, y green, z blue).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from vanet.planning.obstacles import Box3D, Capsule3D, Sphere  # noqa: E402

_GREY = "0.6"


def _np(x) -> np.ndarray:
    return x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x, dtype=float)


def _sphere_mesh(center, radius, n: int = 16):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2 + 1))
    x = center[0] + radius * np.cos(u) * np.sin(v)
    y = center[1] + radius * np.sin(u) * np.sin(v)
    return x, y, center[2] + radius * np.cos(v)


def _draw_obstacle(ax, ob) -> None:
    if isinstance(ob, Sphere):
        ax.plot_surface(*_sphere_mesh(ob.center, ob.radius), color=_GREY, alpha=0.35, lw=0)
    elif isinstance(ob, Capsule3D):
        a, b = np.asarray(ob.a, float), np.asarray(ob.b, float)
        axis = b - a
        length = np.linalg.norm(axis)
        w = axis / length if length > 0 else np.array([0.0, 0.0, 1.0])
        helper = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = np.cross(w, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(w, e1)
        ang, h = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, 1, 2))
        ring = ob.radius * (np.cos(ang)[..., None] * e1 + np.sin(ang)[..., None] * e2)
        side = a + h[..., None] * axis + ring
        ax.plot_surface(side[..., 0], side[..., 1], side[..., 2], color=_GREY, alpha=0.35, lw=0)
        for end in (a, b):
            ax.plot_surface(*_sphere_mesh(end, ob.radius, 12), color=_GREY, alpha=0.35, lw=0)
    elif isinstance(ob, Box3D):
        h = np.asarray(ob.half_extents, float)
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        corners = np.asarray(ob.center, float) + (signs * h) @ ob.rotation.numpy().T
        faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
        poly = Poly3DCollection([corners[f] for f in faces], alpha=0.18, facecolor=_GREY)
        poly.set_edgecolor("0.4")
        ax.add_collection3d(poly)
    else:
        raise TypeError(f"cannot draw a {type(ob).__name__} in 3-D (spheres, capsules, boxes)")


def _draw_frame(ax, position, rotation, size: float) -> None:
    p = np.asarray(position, float)
    for k, color in enumerate(("tab:red", "tab:green", "tab:blue")):
        q = p + size * np.asarray(rotation, float)[:, k]
        ax.plot([p[0], q[0]], [p[1], q[1]], [p[2], q[2]], color=color, lw=2)


def _limits(ax, joints: np.ndarray, extra: np.ndarray) -> None:
    """Equal scales on the three axes around everything drawn."""
    pts = np.concatenate((joints.reshape(-1, 3), extra.reshape(-1, 3)))
    lo, hi = pts.min(0), pts.max(0)
    mid, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.1) * 1.05
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def _view(ax, obstacles) -> None:
    """Look at the obstacles past the arm: the camera behind the base, 30° to the side, 25° up."""
    centres = [
        np.asarray(getattr(ob, "center", None) or np.add(ob.a, ob.b) / 2) for ob in obstacles
    ]
    if not centres:
        return
    c = np.mean(centres, 0)
    if np.hypot(c[0], c[1]) > 1e-9:
        ax.view_init(elev=25, azim=float(np.degrees(np.arctan2(c[1], c[0]))) + 180 + 30)


def _extent(obstacles) -> np.ndarray:
    """Points bounding the obstacles, (k, 3)."""
    out = [np.zeros((0, 3))]
    for ob in obstacles:
        if isinstance(ob, Sphere):
            out.append(np.asarray(ob.center) + ob.radius * np.array([[-1.0] * 3, [1.0] * 3]))
        elif isinstance(ob, Capsule3D):
            out.append(np.array([ob.a, ob.b]) + ob.radius * np.array([[-1.0] * 3, [1.0] * 3]))
        elif isinstance(ob, Box3D):
            r = float(np.linalg.norm(ob.half_extents))
            out.append(np.asarray(ob.center) + r * np.array([[-1.0] * 3, [1.0] * 3]))
    return np.concatenate(out)


def stick_figure_3d(
    joints,
    obstacles: Sequence = (),
    goals=None,
    goal_rotations=None,
    every: int | None = None,
    title: str | None = None,
    path: str | Path | None = None,
) -> Figure:
    """Draw a spatial arm along a motion: faded postures, the final one in black.

    Args:
        joints: (T, m + 1, 3) joint positions (joint 1 .. flange) [m] along the motion, e.g.
            ``ChainArm.joint_positions(trajectory.theta[0])``.
        obstacles: Spheres, capsules and boxes (:mod:`vanet.planning.obstacles`).
        goals: (n, 3) or (3,) goal positions [m], marked "G".
        goal_rotations: (n, 3, 3) or (3, 3) goal orientations, drawn as frames at the goals (NaN
            for a goal without one).
        every: Draw every ``every``-th posture (default: about 8 postures in all).
        title: Axes title.
        path: Save the figure here (PNG) if given.

    Returns:
        The figure.
    """
    joints = _np(joints)
    if joints.ndim != 3 or joints.shape[-1] != 3:
        raise ValueError(f"joints: expected (T, m + 1, 3), got {joints.shape}")
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    t = joints.shape[0]
    idx = list(range(0, t, every or max(1, t // 8)))
    if idx[-1] != t - 1:
        idx.append(t - 1)
    for k, i in enumerate(idx):
        last = i == t - 1
        shade = str(0.8 * (1 - k / max(1, len(idx) - 1)))
        x, y, z = joints[i].T
        ax.plot(
            x,
            y,
            z,
            "-o" if last else "-",
            color="k" if last else shade,
            lw=2.5 if last else 0.8,
            ms=3,
        )
    ax.plot(*joints[:, -1].T, ":", color="tab:blue", lw=1)
    ax.plot([joints[0, 0, 0]] * 2, [joints[0, 0, 1]] * 2, [0.0, joints[0, 0, 2]], color="k", lw=4)
    for ob in obstacles:
        _draw_obstacle(ax, ob)
    marks = np.zeros((0, 3))
    if goals is not None:
        marks = np.atleast_2d(_np(goals))
        ax.scatter(*marks.T, marker="x", color="tab:red", s=60)
        for g in marks:
            ax.text(*g, " G", color="tab:red")
        if goal_rotations is not None:
            rots = _np(goal_rotations).reshape(-1, 3, 3)
            for g, r in zip(marks, rots):
                if np.isfinite(r).all():  # NaN: a goal without an orientation
                    _draw_frame(ax, g, r, 0.1)
    _limits(ax, joints, np.concatenate((marks, _extent(obstacles), np.zeros((1, 3)))))
    _view(ax, obstacles)
    if title:
        ax.set_title(title)
    if path is not None:
        fig.savefig(path, dpi=100, bbox_inches="tight")
    return fig


def animation_3d(
    joints,
    path: str | Path,
    obstacles: Sequence = (),
    goals=None,
    goal_rotations=None,
    frames: int = 30,
    title: str | None = None,
) -> None:
    """An animated GIF of a spatial arm along a motion (the fixed view drawn once, PIL frames).

    Args:
        joints: (T, m + 1, 3) joint positions [m] along the motion.
        path: The GIF to write.
        obstacles: Spheres, capsules and boxes.
        goals: (n, 3) or (3,) goal positions [m].
        goal_rotations: (n, 3, 3) or (3, 3) goal orientations.
        frames: Number of postures shown (evenly spaced rows, the last one included).
        title: Axes title.
    """
    from PIL import Image

    joints = _np(joints)
    fig = stick_figure_3d(joints, obstacles, goals, goal_rotations, len(joints), title=title)
    fig.set_dpi(60)
    ax = fig.axes[0]
    for posture in ax.lines[: 1 if len(joints) == 1 else 2]:  # the first and last, shown per frame
        posture.set_alpha(0.0)
    line: Any = ax.plot([], [], [], "-o", color="tab:blue", lw=2.5, ms=3, animated=True)[0]
    rows = np.unique(np.linspace(0, len(joints) - 1, frames).round().astype(int))
    canvas: Any = fig.canvas  # an Agg canvas (blitting, RGBA buffer)
    canvas.draw()  # the fixed view once: axes, obstacles, goals (the arm is animated)
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for i in rows:
        canvas.restore_region(background)
        line.set_data_3d(*joints[i].T)
        ax.draw_artist(line)
        images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())).convert("RGB"))
    images[0].save(path, save_all=True, append_images=images[1:], duration=100, loop=0)
    plt.close(fig)
