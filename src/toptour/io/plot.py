"""Figures: the paper's Fig. 3-7 equivalents (needs matplotlib).

Every function draws on a given matplotlib ``Axes`` (or a new figure) and returns the
``matplotlib.figure.Figure``. Figures are built with the object-oriented API
(``matplotlib.figure.Figure``), so no GUI backend or pyplot state is involved; save them with
``fig.savefig(path)``.

========================  ============================================================
paper                     function
========================  ============================================================
Fig. 3 (points)           :func:`plot_points_and_path` with ``order=None``
Fig. 4 (GA history)       :func:`plot_history`
Fig. 5 (traversal path)   :func:`plot_points_and_path` with the order
Fig. 6 (tool speed)       :func:`plot_tool_speed`
Fig. 7 (joint torques)    :func:`plot_torques`
========================  ============================================================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..tour.problem import check_order


def _axes(ax, figsize=(6.0, 4.0)):
    if ax is not None:
        return ax.figure, ax
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=100, layout="constrained")
    return fig, fig.add_subplot(1, 1, 1)


def _task_points(problem) -> np.ndarray:
    if problem.task_points is not None:
        return np.asarray(problem.task_points)
    return np.asarray(problem.robot.forward_kinematics(problem.points))


def _tool_trace(problem, path, n: int):
    s = np.linspace(0.0, 1.0, n)
    q = path.evaluate(s)[0]
    return np.asarray(problem.robot.forward_kinematics(q))[:, :2]


def plot_points_and_path(problem, order=None, result=None, ax=None, n: int = 800,
                         reference=None):
    """Task points in the plane and, given an order, the tool's path through them.

    Parameters
    ----------
    problem : TraversalProblem
        A planar problem (the first two tool coordinates are drawn, in m).
    order : sequence of int, optional
        Visiting order (0-based). None (Fig. 3): the points numbered by index (1-based, as in
        the paper). Given (Fig. 5): numbered in visiting order, the tool path drawn through them.
    result : Parameterization, optional
        The path drawn is the one it timed (``result.path``: an optimised shape, say), and its
        traversal time goes in the title; without it, the problem's own path of ``order``.
    reference : Parameterization, optional
        A second result drawn dashed for comparison (the paper's path of the same points).
    n : int
        Path samples.
    """
    fig, ax = _axes(ax, (5.5, 5.0))
    pts = _task_points(problem)[:, :2]
    ax.plot(pts[:, 0], pts[:, 1], "o", color="tab:red", ms=6, zorder=3, label="task points")
    if order is None:
        for i, p in enumerate(pts):
            ax.annotate(str(i + 1), p, textcoords="offset points", xytext=(5, 5), fontsize=9)
        ax.set_title("Task points (numbered by index)")
    else:
        order = check_order(order, problem.n_points)
        timing = result.timing if result is not None else problem.timing(order)
        if reference is not None and reference.has_profile:
            ref = _tool_trace(problem, reference.path, n)
            ax.plot(ref[:, 0], ref[:, 1], "--", color="0.55", lw=1.1,
                    label=f"paper's path, T = {reference.duration:.4f} s")
        tool = _tool_trace(problem, timing.path, n)
        label = "tool path" if reference is None else "optimised path"
        if reference is not None and result is not None and result.success:
            label += f", T = {result.duration:.4f} s"
        ax.plot(tool[:, 0], tool[:, 1], "-", color="tab:blue", lw=1.5, label=label)
        ax.plot(*tool[0], "s", color="k", ms=7, zorder=4, label="start")
        for rank, i in enumerate(order):
            ax.annotate(str(rank + 1), pts[i], textcoords="offset points", xytext=(5, 5),
                        fontsize=9)
        title = f"Traversal path, length {timing.tool_path_length():.3f} m"
        if result is not None and result.success:
            title += f", T = {result.duration:.4f} s"
        ax.set_title(title)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig


def plot_history(history, ax=None, label: str | None = None, x: str | None = None):
    """Best traversal time per generation (Fig. 4).

    Parameters
    ----------
    history : list of dict
        Each with ``"best"`` (s) and ``"generation"`` or ``"stage"`` (x axis; the list index
        if neither), optionally ``"evaluations"`` (its last value goes in the title).
    x : str, optional
        The key to put on the x axis instead (e.g. ``"evaluations"``).
    """
    fig, ax = _axes(ax)
    key = x or ("generation" if history and "generation" in history[0] else "stage")
    xs, ys = [], []
    for i, h in enumerate(history):
        xs.append(h.get(key, i))
        ys.append(h["best"])
    ys = np.asarray(ys, dtype=float)
    ok = np.isfinite(ys)
    ax.step(np.asarray(xs)[ok], ys[ok], where="post", marker="o", ms=3, label=label)
    ax.set_xlabel(key)
    ax.set_ylabel("best T (s)")
    if history and "evaluations" in history[-1]:
        ax.set_title(f"Best solution history ({history[-1]['evaluations']} evaluations)")
    else:
        ax.set_title("Best solution history")
    ax.grid(True, alpha=0.3)
    if label:
        ax.legend(fontsize=8)
    return fig


def _knot_times(result):
    grid = result.discretization.grid
    return result.t[grid.knot_index]


def plot_tool_speed(result, dt: float = 0.001, ax=None, label: str | None = None):
    """Tool linear speed (m/s) against time (Fig. 6); dotted lines where a task point is passed."""
    fig, ax = _axes(ax)
    traj = result.sample(dt)
    ax.plot(traj.t, traj.tool_speed, lw=1.3, label=label or f"{result.method}/{result.scheme}")
    for tk in _knot_times(result):
        ax.axvline(tk, color="0.7", lw=0.6, ls=":")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("tool speed (m/s)")
    ax.set_title(f"Tool speed, T = {result.duration:.4f} s")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def plot_torques(result, dt: float = 0.001, ax=None):
    """Joint torques (N·m) against time with the torque limits (Fig. 7)."""
    fig, ax = _axes(ax)
    traj = result.sample(dt)
    for j in range(traj.tau.shape[1]):
        ax.plot(traj.t, traj.tau[:, j], lw=1.2, label=f"joint {j + 1}")
    lim = result.timing.limits.torque
    if lim is not None:
        for v in np.unique(np.concatenate([lim[0], lim[1]])):
            ax.axhline(v, color="k", ls="--", lw=0.8)
    for tk in _knot_times(result):
        ax.axvline(tk, color="0.7", lw=0.6, ls=":")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("torque (N·m)")
    ax.set_title("Joint torques (dashed: limits)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def save_paper_figures(problem, order, result, out_dir, history=None,
                       dpi: int = 100, history_x: str | None = None,
                       reference=None) -> list[Path]:
    """Write the Fig. 3-7 equivalents as PNG files in ``out_dir``; returns their paths.

    ``history_x`` is passed to :func:`plot_history` as ``x``; ``reference`` (the paper's path
    of the same points, when ``result`` is an optimised shape) is drawn dashed in Fig. 5 and
    Fig. 6.
    Files: ``fig3_points.png``, ``fig4_history.png`` (only with a ``history`` of two or more
    entries; an exact search's single stage has nothing to draw),
    ``fig5_path.png``, ``fig6_tool_speed.png``, ``fig7_torques.png``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = [("fig3_points.png", plot_points_and_path(problem))]
    if history and len(history) >= 2:
        figs.append(("fig4_history.png", plot_history(history, x=history_x)))
    speed = plot_tool_speed(result, label="optimised path" if reference is not None else None)
    if reference is not None and reference.has_profile:
        plot_tool_speed(reference, ax=speed.axes[0], label="paper's path")
        speed.axes[0].set_title(f"Tool speed: T = {result.duration:.4f} s (paper's path "
                                f"{reference.duration:.4f} s)")
    figs += [("fig5_path.png", plot_points_and_path(problem, order, result,
                                                    reference=reference)),
             ("fig6_tool_speed.png", speed),
             ("fig7_torques.png", plot_torques(result))]
    paths = []
    for name, fig in figs:
        path = out / name
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths
