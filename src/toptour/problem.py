"""The multi-point traversal problem: task points, a robot and limits; evaluate one order."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._validate import as_choice, as_float_array
from .constraints import Limits
from .errors import ProblemError
from .path import PATH_KINDS, make_path
from .robots.base import Robot
from .robots.planar import PlanarTwoLink
from .timing import TimingProblem


def check_order(order, n_points: int) -> np.ndarray:
    """``order`` as an int array; must be a permutation of ``0 .. n_points - 1``."""
    try:
        arr = np.asarray(order)
    except Exception:  # noqa: BLE001 - anything unconvertible is a bad order
        raise ProblemError(f"order: expected a sequence of point indices, got {order!r}") from None
    if arr.ndim != 1 or arr.size != n_points:
        raise ProblemError(
            f"order: expected {n_points} point indices, got shape {arr.shape}: {arr.tolist()}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        if not np.issubdtype(arr.dtype, np.floating) or np.any(arr != np.round(arr)):
            raise ProblemError(f"order: indices must be integers, got {arr.tolist()}")
        arr = arr.astype(int)
    if sorted(arr.tolist()) != list(range(n_points)):
        raise ProblemError(
            f"order: must be a permutation of 0..{n_points - 1} (0-based point indices), "
            f"got {arr.tolist()}")
    return arr.astype(int)


@dataclass(frozen=True, eq=False)
class TraversalProblem:
    """Pass every task point once, in minimum time.

    Parameters
    ----------
    robot : Robot
    points : array (n_c, n)
        Joint-space task points (rad), one row per point; indexed 0..n_c-1.
    torque_limit, velocity_limit, acceleration_limit :
        Scalar, ``(n,)`` (symmetric) or ``(2, n)`` (lower; upper) in N·m, rad/s, rad/s^2;
        ``velocity_limit`` must be symmetric. None: the robot's ``effort_limit`` /
        ``velocity_limit`` if it has one (a URDF robot's limits), else not limited; ``inf``:
        not limited.
    tool_speed_limit : float, optional
        Tool linear speed bound (m/s).
    knot_speed : None, float or array (n_c - 2,)
        Tool speed (m/s) prescribed at each interior point of the order (the paper's 2 m/s).
    boundary_speed : (float, float)
        Tool speed (m/s) at the first and last point; (0, 0) is rest to rest.
    path : {"hermite", "cubic"}
        The paper's C1 Hermite path, or a C2 cubic spline.
    task_points : array (n_c, d), optional
        The Cartesian task points, if the joint points came from IK (for reports and plots).
    """

    robot: Robot
    points: np.ndarray
    torque_limit: object = None
    velocity_limit: object = None
    acceleration_limit: object = None
    tool_speed_limit: float | None = None
    knot_speed: object = None
    boundary_speed: tuple[float, float] = (0.0, 0.0)
    path: str = "hermite"
    task_points: np.ndarray | None = None
    limits: Limits = field(init=False, repr=False)

    def __post_init__(self):
        if not isinstance(self.robot, Robot):
            raise ProblemError(f"robot: expected a toptour Robot, got {type(self.robot).__name__}")
        Q = as_float_array("points", self.points, ndim=2)
        if Q.shape[0] < 2:
            raise ProblemError(f"points: need at least 2 points, got {Q.shape[0]}")
        if Q.shape[1] != self.robot.n_dof:
            raise ProblemError(
                f"points: expected shape (n_c, {self.robot.n_dof}) for a "
                f"{self.robot.n_dof}-joint robot, got {Q.shape}")
        diff = np.abs(Q[:, None, :] - Q[None, :, :]).max(axis=2)
        np.fill_diagonal(diff, np.inf)
        dup = np.argwhere(diff == 0)
        if dup.size:
            i, j = sorted(dup[0].tolist())
            raise ProblemError(f"points[{i}] and points[{j}] are the same point {Q[i].tolist()}")
        object.__setattr__(self, "points", Q)
        as_choice("path", self.path, PATH_KINDS)
        for lim, field_name in ((self.robot.position_lower, "position_lower"),
                                (self.robot.position_upper, "position_upper")):
            if lim is None:
                continue
            sign = 1.0 if field_name == "position_lower" else -1.0
            bad = np.argwhere(sign * (Q - np.asarray(lim)) < -1e-9)
            if bad.size:
                i, j = (int(x) for x in bad[0])
                raise ProblemError(
                    f"points[{i}, {j}] = {Q[i, j]} is outside the robot's joint limit "
                    f"{field_name}[{j}] = {lim[j]}")
        torque = self.torque_limit if self.torque_limit is not None else self.robot.effort_limit
        velocity = (self.velocity_limit if self.velocity_limit is not None
                    else self.robot.velocity_limit)
        limits = Limits.create(self.robot.n_dof, torque=torque,
                               velocity=velocity,
                               acceleration=self.acceleration_limit,
                               tool_speed=self.tool_speed_limit)
        object.__setattr__(self, "limits", limits)
        if self.task_points is not None:
            object.__setattr__(self, "task_points", as_float_array(
                "task_points", self.task_points, ndim=2))
        # validate speeds once, on the identity order
        self.timing(np.arange(Q.shape[0]))

    @property
    def n_points(self) -> int:
        return self.points.shape[0]

    def joint_path(self, order):
        """The path through the points in ``order`` (0-based indices)."""
        return make_path(self.points[check_order(order, self.n_points)], kind=self.path)

    def timing(self, order) -> TimingProblem:
        """The inner problem for one visiting order."""
        return TimingProblem(path=self.joint_path(order), robot=self.robot, limits=self.limits,
                             boundary_speed=self.boundary_speed, knot_speed=self.knot_speed)

    def evaluate(self, order, method: str = "convex", n_grid: int = 200,
                 scheme: str | None = None, **options):
        """Minimum traversal time along the path through the points in ``order``.

        Parameters
        ----------
        order : sequence of int
            A permutation of ``0 .. n_c - 1``.
        method : {"convex", "toppra"}
        n_grid : int
            Grid intervals N.
        scheme : str, optional
            Default "hull" (convex) / "interpolation" (toppra).

        Returns
        -------
        toptour.result.Parameterization
            Infeasible orders are results with ``status == "infeasible"``.
        """
        result = self.timing(order).solve(method=method, n_grid=n_grid, scheme=scheme,
                                          **options)
        result.extra["order"] = [int(i) for i in check_order(order, self.n_points)]
        return result


#: the path parameters of the paper's 11 task points (section 4): s = 0.18:0.08:0.98
PAPER_S = 0.18 + 0.08 * np.arange(11)


def paper_task_points() -> np.ndarray:
    """The paper's 11 Cartesian task points (m), shape (11, 2); index 0 is s = 0.18.

    ``x = sin(5 pi s) cos(pi s)``, ``y = 1.5 sin(5 pi s) sin(pi s)``.
    """
    s = PAPER_S
    return np.column_stack([np.sin(5 * np.pi * s) * np.cos(np.pi * s),
                            1.5 * np.sin(5 * np.pi * s) * np.sin(np.pi * s)])


def paper_example(model: str = "textbook", elbow: int = +1, knot_speed=None,
                  torque_limit: float = 140.0, path: str = "hermite") -> TraversalProblem:
    """Section 4's example: the paper's two-link arm, 11 points, torque limits +-140 N·m.

    Parameters
    ----------
    model : {"textbook", "paper"}
        Dynamics variant of :class:`~toptour.robots.PlanarTwoLink`.
    elbow : {+1, -1}
        IK branch for every point (the paper does not say which it used).
    knot_speed : float, optional
        ``2.0`` gives the paper's 2 m/s tool speed at the interior points; None leaves it
        free. No joint velocity limit (the paper gives none); rest to rest at the ends.
    """
    robot = PlanarTwoLink(model=model)
    task = paper_task_points()
    Q = robot.inverse_kinematics(task, elbow=elbow)
    return TraversalProblem(robot=robot, points=Q, torque_limit=torque_limit,
                            knot_speed=knot_speed, boundary_speed=(0.0, 0.0), path=path,
                            task_points=task)
