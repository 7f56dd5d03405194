"""The inner problem for one path: time-optimal motion along q(s) under the robot's limits.

:class:`TimingProblem` holds the data (path, robot, limits, boundary and knot speeds);
:meth:`TimingProblem.discretize` returns the :class:`~toptour.topp.discretization.Discretization`
every inner solver reads (schemes: :mod:`toptour.topp.discretization`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_float_array, as_positive_float
from ..constraints.base import PathData, RowSet
from ..constraints.limits import Limits
from ..errors import ProblemError
from ..model.path import PiecewiseCubicPath
from ..model.robot import Robot
from .discretization import Discretization, discretize_on
from .grid import Grid, make_grid

#: below this tool-speed factor |J q'| (m per unit s) a prescribed non-zero speed is infeasible
_TINY_TOOL_FACTOR = 1e-12


@dataclass(frozen=True, eq=False)
class TimingProblem:
    """Minimum-time motion along one joint path.

    Parameters
    ----------
    path : PiecewiseCubicPath
        The joint path q(s), s in [0, 1], through the ordered points.
    robot : Robot
    limits : Limits
    boundary_speed : (float, float)
        Tool speed (m/s) at s = 0 and s = 1; (0, 0) is rest to rest.
    knot_speed : None, float or array (n_c - 2,)
        Prescribed tool speed (m/s) at each interior knot (the paper's 2 m/s); None leaves
        the speed at the knots free.
    """

    path: PiecewiseCubicPath
    robot: Robot
    limits: Limits
    boundary_speed: tuple[float, float] = (0.0, 0.0)
    knot_speed: np.ndarray | None = None

    def __post_init__(self):
        n = self.path.n_dof
        if self.robot.n_dof != n:
            raise ProblemError(
                f"points: robot has {self.robot.n_dof} joints but the points have {n} columns")
        if self.limits.n_dof != n:
            raise ProblemError(f"limits: built for {self.limits.n_dof} joints, robot has {n}")
        bs = as_float_array("boundary_speed", self.boundary_speed, shape=(2,))
        for i, v in enumerate(bs):
            as_positive_float(f"boundary_speed[{i}]", v, allow_zero=True)
        object.__setattr__(self, "boundary_speed", (float(bs[0]), float(bs[1])))
        if self.knot_speed is not None:
            n_int = self.path.knots.size - 2
            ks = as_float_array("knot_speed", self.knot_speed)
            if ks.ndim == 0:
                ks = np.full(n_int, float(ks))
            if ks.shape != (n_int,):
                raise ProblemError(
                    f"knot_speed: expected a scalar or shape ({n_int},) for the interior "
                    f"points, got shape {ks.shape}")
            bad = np.flatnonzero(ks < 0)
            if bad.size:
                raise ProblemError(f"knot_speed[{bad[0]}]: must be >= 0, got {ks[bad[0]]}")
            object.__setattr__(self, "knot_speed", ks)

    # -- path data --------------------------------------------------------------------------
    def path_data(self, s, segment) -> PathData:
        """Path quantities (q, q', q'', m, c, g, J q') at ``s`` on ``segment``, on demand."""
        return PathData(self.path, self.robot, np.atleast_1d(np.asarray(s, dtype=float)),
                        np.atleast_1d(np.asarray(segment)))

    def rows_at(self, s, segment) -> RowSet:
        """Canonical constraint rows (orders 1 and 2) at path points ``s`` on ``segment``."""
        return self.limits.rows(self.path_data(s, segment))

    def tool_speed_factor(self, s, segment=None) -> np.ndarray:
        """``|J(q(s)) q'(s)|`` (m per unit s), shape (K,): tool speed = factor * sdot."""
        q, dq, _ = self.path.evaluate(s, segment=segment)
        return np.linalg.norm(self.robot.tool_velocity(q, dq), axis=1)

    # -- discretization ---------------------------------------------------------------------
    def prescribed_speeds(self, grid: Grid):
        """Grid indices (F,) with a prescribed tool speed, the speeds (m/s, F) and the name
        of each prescribed point (``"boundary_speed[0]"``, ``"knot_speed[2] (at order[3])"``)."""
        kidx = grid.knot_index
        speeds = [self.boundary_speed[0]]
        index = [kidx[0]]
        names = ["boundary_speed[0]"]
        if self.knot_speed is not None:
            speeds += list(self.knot_speed)
            index += list(kidx[1:-1])
            names += [f"knot_speed[{i}] (at order[{i + 1}])"
                      for i in range(self.knot_speed.size)]
        speeds.append(self.boundary_speed[1])
        index.append(kidx[-1])
        names.append("boundary_speed[1]")
        return np.asarray(index, dtype=int), np.asarray(speeds, dtype=float), tuple(names)

    def fixed_speeds(self, grid: Grid):
        """Grid indices with prescribed ``a``, its values (1/s^2), a reason if impossible, and
        the name of each prescribed point."""
        index, speeds, names = self.prescribed_speeds(grid)
        value = np.zeros_like(speeds)
        moving = speeds > 0
        if not moving.any():  # at rest everywhere prescribed: a = 0, whatever the path
            return index, value, None, tuple(names)
        factor = self.tool_speed_factor(grid.s[index])
        problem = None
        stuck = moving & (factor < _TINY_TOOL_FACTOR)
        if stuck.any():
            j = int(np.flatnonzero(stuck)[0])
            problem = (f"{names[j]} = {speeds[j]} m/s cannot be reached: the tool does not move "
                       f"along the path there (|J q'| = {factor[j]:.3g})")
        ok = moving & ~stuck
        value[ok] = (speeds[ok] / factor[ok]) ** 2
        return index, value, problem, tuple(names)

    def discretize(self, n_grid: int = 200, scheme: str = "hull") -> Discretization:
        """Grid of ``n_grid`` intervals (containing every knot) and the scheme's rows."""
        return self.discretize_on(make_grid(self.path.knots, n_grid), scheme)

    def discretize_on(self, grid: Grid, scheme: str = "hull") -> Discretization:
        """The scheme's rows on a given grid (it must contain every knot of the path)."""
        return discretize_on(self, grid, scheme)

    def tool_path_length(self, n: int = 4000) -> float:
        """Length of the tool's path (m), trapezoid rule over ``n`` points."""
        s = np.linspace(0.0, 1.0, n)
        return float(np.trapezoid(self.tool_speed_factor(s), s))

