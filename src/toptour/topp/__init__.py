"""Time-optimal path parameterization of one path: the inner problem.

:class:`TimingProblem` (the data) -> :class:`Discretization` (rows on a grid, per scheme) ->
an inner solver from the registry (:func:`solve`) -> a certified :class:`Parameterization`.
"""

from . import sequential, solvers  # noqa: F401 - register the back ends, third-order method
from .certify import Certificate
from .discretization import DENSE_SCHEMES, SCHEMES, Discretization
from .grid import Grid, make_grid
from .registry import InnerSettings, InnerSolver, exact_solver, get, names, register, solve
from .result import STATUSES, USABLE, Parameterization, SolverStats, Status, Trajectory
from .timing import TimingProblem

__all__ = ["Certificate", "DENSE_SCHEMES", "Discretization", "Grid", "InnerSettings",
           "InnerSolver", "Parameterization", "SCHEMES", "STATUSES", "SolverStats", "Status",
           "TimingProblem", "Trajectory", "USABLE", "exact_solver", "get", "make_grid",
           "names", "register", "solve"]
