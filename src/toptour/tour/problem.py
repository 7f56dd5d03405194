"""The multi-point traversal problem: task points, a robot and limits; evaluate one order."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .._validate import as_choice, as_float_array, as_permutation
from ..constraints.limits import Limits, parse_bounds
from ..constraints.third_order import JerkLimit, TorqueRateLimit
from ..errors import ProblemError
from ..model.path import PATH_KINDS, make_path
from ..model.robot import Robot
from ..topp.grid import resolve_n_grid
from ..topp.registry import solve
from ..topp.timing import TimingProblem


def check_order(order, n_points: int) -> np.ndarray:
    """``order`` as an int array; must be a permutation of ``0 .. n_points - 1``
    (:func:`toptour._validate.as_permutation`)."""
    return as_permutation("order", order, n_points)


#: the ``shape=`` values of :meth:`TraversalProblem.evaluate`
SHAPES = ("uniform", "chord", "centripetal", "optimize")


@dataclass(frozen=True, eq=False)
class TraversalProblem:
    """Pass every task point once, in minimum time.

    Parameters
    ----------
    robot : Robot
    points : array (n_c, n)
        Joint-space task points (rad), one row per point; indexed 0..n_c-1.
    torque_limit, velocity_limit, acceleration_limit :
        Scalar, ``(n,)`` (symmetric) or ``(2, n)`` (lower; upper) in N·m, rad/s, rad/s^2
        (a velocity limit must allow both directions, ``lower < 0 < upper``). None: the
        robot's ``effort_limit`` / ``velocity_limit`` if it has one (a URDF robot's limits),
        else not limited; ``inf``: not limited. At least one limit must be finite.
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
    constraints : sequence of Constraint, optional
        Further limits as :class:`toptour.constraints.Constraint` objects.
    jerk_limit, torque_rate_limit :
        Third-order limits: scalar, ``(n,)`` (symmetric) or ``(2, n)`` (lower; upper, with
        ``lower < 0 < upper``) in rad/s^3 and N·m/s; None: not limited. They need a path with
        continuous ``q''`` (``path="cubic"``) and the inner method ``"sequential"``, which
        ``evaluate`` picks by default when they are given.
    configurations : sequence of n_c arrays (k_i, n), optional
        Alternative joint configurations (rad) of each point (e.g. both elbow branches, or
        joint angles shifted by 2 pi); ``points[i]`` must be one of the rows of
        ``configurations[i]`` and is the default. Methods taking ``configs`` (one row index
        per point, indexed by point, not by position in the order) use the chosen rows;
        without ``configs`` they use ``points``. The tour search picks one per point.

    The robot's joint position limits (a URDF's) bound the task points and, as a
    :class:`~toptour.constraints.PositionLimit`, the whole path between them.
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
    configurations: tuple | None = field(default=None, repr=False)
    constraints: tuple = field(default=(), repr=False)
    jerk_limit: object = None
    torque_rate_limit: object = None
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
        position = None
        if self.robot.position_lower is not None or self.robot.position_upper is not None:
            n = self.robot.n_dof
            lo, hi = self.robot.position_lower, self.robot.position_upper
            position = (np.full(n, -np.inf) if lo is None else lo,
                        np.full(n, np.inf) if hi is None else hi)
        third = []
        for name, value, kind in (("jerk_limit", self.jerk_limit, JerkLimit),
                                  ("torque_rate_limit", self.torque_rate_limit,
                                   TorqueRateLimit)):
            bounds = parse_bounds(name, value, self.robot.n_dof)
            if bounds is not None:
                third.append(kind(*bounds))
        if any(c.active for c in third) and self.path == "hermite":
            raise ProblemError(
                "path: jerk_limit / torque_rate_limit need a path with continuous q'' "
                "(path='cubic'); the Hermite path's q'' jumps at every task point, where the "
                "joint accelerations would jump unless the arm stopped")
        limits = Limits.create(self.robot.n_dof, torque=torque,
                               velocity=velocity,
                               acceleration=self.acceleration_limit,
                               tool_speed=self.tool_speed_limit, position=position,
                               extra=tuple(self.constraints) + tuple(third))
        if not limits.timing_constraints:
            raise ProblemError(
                "limits: no finite torque, velocity, acceleration or tool speed limit; the "
                "minimum traversal time would be 0 (give torque_limit=, velocity_limit=, ...)")
        object.__setattr__(self, "limits", limits)
        if self.task_points is not None:
            object.__setattr__(self, "task_points", as_float_array(
                "task_points", self.task_points, ndim=2))
        if self.configurations is not None:
            object.__setattr__(self, "configurations", self._check_configurations())
        # validate speeds once, on the identity order
        self.timing(np.arange(Q.shape[0]))

    def _check_configurations(self) -> tuple:
        conf = self.configurations
        n_c, n = self.points.shape
        if isinstance(conf, np.ndarray) and conf.ndim == 3:
            conf = list(conf)
        if not isinstance(conf, (list, tuple)) or len(conf) != n_c:
            raise ProblemError(
                f"configurations: expected one array (k_i, {n}) per point ({n_c} points), got "
                f"{type(conf).__name__} of length {len(conf) if hasattr(conf, '__len__') else '?'}")
        out = []
        for i, c in enumerate(conf):
            C = as_float_array(f"configurations[{i}]", c)
            C = C[None, :] if C.ndim == 1 else C
            if C.ndim != 2 or C.shape[1] != n or C.shape[0] < 1:
                raise ProblemError(
                    f"configurations[{i}]: expected shape (k, {n}), got {np.shape(c)}")
            d = np.abs(C[:, None, :] - C[None, :, :]).max(axis=2)
            np.fill_diagonal(d, np.inf)
            if np.any(d == 0):
                a, b = sorted(np.argwhere(d == 0)[0].tolist())
                raise ProblemError(f"configurations[{i}]: rows {a} and {b} are the same "
                                   f"configuration {C[a].tolist()}")
            tol = 1e-12 * (1.0 + np.abs(self.points[i]).max())
            if not np.any(np.abs(C - self.points[i]).max(axis=1) <= tol):
                raise ProblemError(
                    f"configurations[{i}]: must contain points[{i}] = {self.points[i].tolist()} "
                    f"(the default configuration) as one of its rows")
            C.setflags(write=False)
            out.append(C)
        return tuple(out)

    @property
    def n_points(self) -> int:
        return self.points.shape[0]

    @property
    def n_configurations(self) -> tuple[int, ...]:
        """Number of alternative configurations of each point (all 1 without any)."""
        if self.configurations is None:
            return (1,) * self.n_points
        return tuple(int(c.shape[0]) for c in self.configurations)

    @property
    def default_configs(self) -> tuple[int, ...]:
        """Row of ``configurations[i]`` that equals ``points[i]``, per point (zeros without)."""
        if self.configurations is None:
            return (0,) * self.n_points
        return tuple(int(np.argmin(np.abs(c - p).max(axis=1)))
                     for c, p in zip(self.configurations, self.points, strict=True))

    def config_points(self, configs=None) -> np.ndarray:
        """Joint points (n_c, n) with configuration ``configs[i]`` for point ``i`` (rad).

        ``configs`` holds one row index of ``configurations[i]`` per point ``i`` (indexed by
        point); None gives ``points``.
        """
        if configs is None:
            return self.points
        ks = self.n_configurations
        try:
            c = np.asarray(configs)
            ok = c.shape == (self.n_points,) and np.issubdtype(c.dtype, np.integer)
        except Exception:  # noqa: BLE001 - anything unconvertible is bad input
            ok = False
        if not ok:
            raise ProblemError(
                f"configs: expected {self.n_points} integer configuration indices (one per "
                f"point), got {configs!r}")
        bad = np.flatnonzero((c < 0) | (c >= np.asarray(ks)))
        if bad.size:
            i = int(bad[0])
            raise ProblemError(f"configs[{i}]: point {i} has {ks[i]} configuration(s), got "
                               f"index {int(c[i])}")
        if self.configurations is None:
            return self.points
        return np.stack([self.configurations[i][int(k)] for i, k in enumerate(c)])

    def joint_path(self, order, configs=None):
        """The path through the points in ``order`` (0-based indices)."""
        points = self.config_points(configs)
        return make_path(points[check_order(order, self.n_points)], kind=self.path)

    def timing(self, order, configs=None) -> TimingProblem:
        """The inner problem for one visiting order (and configuration choice)."""
        return TimingProblem(path=self.joint_path(order, configs), robot=self.robot,
                             limits=self.limits, boundary_speed=self.boundary_speed,
                             knot_speed=self.knot_speed)

    @property
    def default_method(self) -> str:
        """The inner method ``evaluate`` uses by default: ``"convex"``, or ``"sequential"``
        when the problem has third-order limits (jerk, torque rate)."""
        return "sequential" if self.limits.of_order(3) else "convex"

    def evaluate(self, order, method: str | None = None, n_grid: int | None = None,
                 scheme: str | None = None, *, configs=None,
                 intervals_per_segment: int | None = None, shape: str | None = None,
                 shape_options: dict | None = None, **options):
        """Minimum traversal time along the path through the points in ``order``.

        Parameters
        ----------
        order : sequence of int
            A permutation of ``0 .. n_c - 1``.
        method : str, optional
            An inner method (:func:`toptour.topp.names`): ``"convex"``, ``"toppra"``,
            ``"rbf"``, ``"sequential"``, ...; default :attr:`default_method`.
        n_grid : int, optional
            Grid intervals N in total (shared among the segments by
            :func:`toptour.topp.grid.make_grid`).
        scheme : str, optional
            Default: the method's own ("hull" for convex, "interpolation" for toppra).
        intervals_per_segment : int, optional
            Grid intervals per path segment instead of a total (not both); neither given: 20
            per segment (:func:`toptour.topp.grid.resolve_n_grid`), so the paper's 11 points
            get N = 200.
        configs : sequence of int (n_c,), optional
            Configuration per point (see ``configurations``); default ``points``.
        shape : str, optional
            The path through the points: None (default) the problem's own (``path=``, the
            paper's Hermite spline on uniform knots); ``"uniform"``, ``"chord"``,
            ``"centripetal"``: the paper's Hermite path on those knots; ``"optimize"``: the
            shape optimised for this order (:func:`toptour.optimize_shape`, the convex
            inner method), with ``shape_options`` passed to it.
        **options
            The inner method's options (e.g. ``tol``; ``backend="cvxpy"`` for convex).

        Returns
        -------
        toptour.topp.Parameterization
            Certified; infeasible orders are results with ``status == "infeasible"``;
            ``order`` and ``configs`` record what was evaluated, ``path`` the path timed.
        """
        order = check_order(order, self.n_points)
        n_grid = resolve_n_grid(self.n_points - 1, n_grid, intervals_per_segment)
        if method is None:
            method = self.default_method
        if shape is not None:
            return self._shaped(order, shape, method, n_grid, scheme, configs,
                                shape_options or {}, options)
        if shape_options:
            raise ProblemError("shape_options: given without a shape (shape='optimize')")
        result = solve(self.timing(order, configs), method=method, n_grid=n_grid,
                       scheme=scheme, **options)
        return replace(result, order=[int(i) for i in order],
                       configs=None if configs is None else [int(k) for k in configs])

    def _shaped(self, order, shape, method, n_grid, scheme, configs, shape_options, options):
        from ..shape import optimize_shape

        as_choice("shape", shape, SHAPES)
        if method != "convex" or options:
            raise ProblemError(f"shape: {shape!r} is timed by the convex inner method without "
                               f"options; got method={method!r}, options {sorted(options)}")
        if shape == "optimize":
            return optimize_shape(self, order, n_grid=n_grid, scheme=scheme or "hull",
                                  configs=configs, **shape_options)
        if shape_options:
            raise ProblemError(f"shape_options: only for shape='optimize', got shape={shape!r}")
        return optimize_shape(self, order, shape=shape, n_grid=n_grid,
                              scheme=scheme or "hull", configs=configs)
