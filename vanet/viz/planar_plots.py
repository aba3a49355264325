"""Pictures in the paper's manner: stick figures of the arm along a motion, and curves against s or t.

Matplotlib only, with the non-interactive Agg backend, so every function works headless and returns
the figure it drew (and saves it when given a path).
"""

from __future__ import annotations

import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402


def _np(x) -> np.ndarray:
    return x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)


def _finish(
    fig: Figure, title: str | None, path: str | Path | None, ax: Axes | None = None
) -> Figure:
    """Title the figure (or ``ax``), lay it out, and save it to ``path`` (PNG) if given."""
    if title:
        if ax is not None:
            ax.set_title(title)
        else:
            fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120, bbox_inches="tight")
    return fig


def stick_figure(
    joints,
    points=None,
    goals=None,
    every: int | None = None,
    obstacles: Sequence[tuple[float, float, float]] = (),
    title: str | None = None,
    ax: Axes | None = None,
    path: str | Path | None = None,
) -> Figure:
    """Draw the arm along a motion, as in Figs. 8-10, 12 and 14.

    Args:
        joints: (T, m + 1, 2) base, joint and end-effector positions [m] along the motion.
        points: (T, n, 2) virtual end-points along the motion, marked at the final posture and traced.
        goals: (n, 2) or (2,) desired positions, marked "G" (NaN rows are skipped).
        every: Draw every ``every``-th posture (default: about 12 postures in all).
        obstacles: Circles (x, y, radius) [m].
        title: Axes title.
        ax: Axes to draw into (default: a new figure).
        path: Save the figure here (PNG) if given.

    Returns:
        The figure.
    """
    joints = _np(joints)
    if ax is None:
        fig, ax = plt.subplots(figsize=(5, 5))
    else:
        fig = typing.cast(Figure, ax.figure)
    t = joints.shape[0]
    step = every or max(1, t // 12)
    idx = list(range(0, t, step))
    if idx[-1] != t - 1:
        idx.append(t - 1)
    for k, i in enumerate(idx):
        last = i == t - 1
        shade = 0.75 * (1 - k / max(1, len(idx) - 1))
        ax.plot(
            joints[i, :, 0],
            joints[i, :, 1],
            "-o" if last else "-",
            color="k" if last else str(shade),
            lw=2.0 if last else 0.8,
            ms=3,
            zorder=3 if last else 2,
        )
    ax.plot(joints[:, -1, 0], joints[:, -1, 1], ":", color="tab:blue", lw=1, label="end-effector")
    if points is not None:
        pts = _np(points)
        for j in range(pts.shape[1]):
            ax.plot(pts[:, j, 0], pts[:, j, 1], ":", color="tab:orange", lw=0.8)
        ax.plot(pts[-1, :, 0], pts[-1, :, 1], "s", color="tab:orange", ms=4, label="virtual points")
    if goals is not None:
        g = np.atleast_2d(_np(goals))
        g = g[~np.isnan(g).any(axis=1)]
        ax.plot(g[:, 0], g[:, 1], "x", color="tab:red", ms=8, mew=2)
        for gx, gy in np.unique(np.round(g, 9), axis=0):
            ax.annotate("G", (gx, gy), textcoords="offset points", xytext=(5, 5), color="tab:red")
    for ox, oy, r in obstacles:
        ax.add_patch(plt.Circle((ox, oy), r, color="0.6", alpha=0.6, zorder=1))
    ax.plot([0], [0], "k^", ms=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, lw=0.3)
    if title:
        ax.set_title(title)
    if path is not None:
        fig.savefig(path, dpi=120, bbox_inches="tight")
    return fig


def curves(
    x,
    series: Mapping[str, object],
    xlabel: str,
    log: Sequence[str] = (),
    title: str | None = None,
    path: str | Path | None = None,
) -> Figure:
    """One panel per named series against ``x`` (e.g. V, E, λ, A against s; H, μ against t).

    Args:
        x: (T,) abscissa.
        series: Name -> (T,) or (T, k) values; a (T, k) series draws k lines.
        xlabel: Label of the abscissa.
        log: Names of the series drawn on a log scale.
        title: Figure title.
        path: Save the figure here (PNG) if given.

    Returns:
        The figure.
    """
    x = _np(x)
    fig, axes = plt.subplots(
        len(series), 1, figsize=(6, 1.8 * len(series)), sharex=True, squeeze=False
    )
    for ax, (name, y) in zip(axes[:, 0], series.items()):
        y = _np(y)
        ax.plot(x, y.reshape(len(x), -1), lw=1)
        if name in log:
            ax.set_yscale("log")
        ax.set_ylabel(name)
        ax.grid(True, lw=0.3)
    axes[-1, 0].set_xlabel(xlabel)
    return _finish(fig, title, path)


def learning_curves(
    runs: Mapping[str, tuple[object, object]],
    xlabel: str = "learning iterations",
    ylabel: str = "learning error E_v [m²]",
    title: str | None = None,
    path: str | Path | None = None,
) -> Figure:
    """Learning histories of several networks on one log-scale axis, in the manner of Fig. 6.

    The first run is drawn solid, the second dashed (Fig. 6: Fig. 5(a) solid, 5(b) dashed), further
    runs dotted and dash-dotted.

    Args:
        runs: Label -> (iterations (T,), learning error E_v (T,)).
        xlabel: Label of the abscissa.
        ylabel: Label of the ordinate.
        title: Axes title.
        path: Save the figure here (PNG) if given.

    Returns:
        The figure.
    """
    fig, ax = plt.subplots(figsize=(6, 4))
    for (label, (x, y)), style in zip(runs.items(), ["-", "--", ":", "-."] * len(runs)):
        ax.plot(_np(x), _np(y), style, color="k", lw=1.2, label=label)
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", lw=0.3)
    ax.legend()
    return _finish(fig, title, path, ax)


def control_curves(
    runs: Mapping[str, Any], title: str | None = None, path: str | Path | None = None
) -> Figure:
    """Fig. 13 and the energy of Sec. IV against t, one line per run.

    Panels: H (34), μ = γ(q), the squared sum of joint displacements ½|θ(0) − θ|² (first term of
    (47)), the manipulability √det(J Jᵀ) (first term of (48)) and the end-effector's distance to its
    goal.

    Args:
        runs: Name -> a :class:`vanet.control.ControlResult` (anything with ``t``, ``H``, ``mu``,
            ``displacement``, ``manipulability``, ``points`` and ``targets``).
        title: Figure title.
        path: Save the figure here (PNG) if given.

    Returns:
        The figure.
    """
    panels = ("H [J]", "μ", "½|θ(0) − θ|² [rad²]", "manipulability", "end-effector error [m]")
    fig, axes = plt.subplots(len(panels), 1, figsize=(6, 1.8 * len(panels)), sharex=True)
    for name, r in runs.items():
        error = np.linalg.norm(_np(r.points)[:, -1] - _np(r.targets)[-1], axis=-1)
        values = (r.H, r.mu, r.displacement, r.manipulability, error)
        for ax, y in zip(axes, values):
            ax.plot(_np(r.t), _np(y), lw=1, label=name)
    for ax, label in zip(axes, panels):
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
    axes[-1].set_yscale("log")
    axes[-1].set_xlabel("t [s]")
    if len(runs) > 1:
        axes[0].legend(fontsize=8)
    return _finish(fig, title, path)


def animation(
    joints,
    path: str | Path,
    goals=None,
    obstacles: Sequence[tuple[float, float, float]] = (),
    frames: int = 30,
    title: str | None = None,
) -> None:
    """An animated GIF of the arm along a motion (matplotlib's PillowWriter).

    Args:
        joints: (T, m + 1, 2) base, joint and end-effector positions [m] along the motion.
        path: The GIF to write.
        goals: (n, 2) or (2,) desired positions, marked "G" (NaN rows are skipped).
        obstacles: Circles (x, y, radius) [m].
        frames: Number of postures shown (evenly spaced rows, the last one included).
        title: Axes title.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    joints = _np(joints)
    fig = stick_figure(joints[:1], goals=goals, obstacles=obstacles, title=title, every=1)
    ax = fig.axes[0]
    reach = np.abs(joints).max() * 1.05 + 0.05
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    (line,) = ax.plot([], [], "-o", color="tab:blue", lw=2.0, ms=3, zorder=4)
    rows = np.unique(np.linspace(0, len(joints) - 1, frames).round().astype(int))

    def draw(i):
        line.set_data(joints[i, :, 0], joints[i, :, 1])
        return (line,)

    FuncAnimation(fig, draw, frames=rows, blit=True).save(path, writer=PillowWriter(fps=10), dpi=60)
    plt.close(fig)
