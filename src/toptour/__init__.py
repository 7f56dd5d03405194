"""toptour: minimum-time multi-point traversal for robot manipulators.

Pick the visiting order of a set of task points and the time-optimal motion through them,
without a full stop at each point (Zhang, Li & Guo, IFAC). The inner problem for one order --
a cubic Hermite path through the joint-space points, then time-optimal path parameterization --
is solved as a second-order cone program (Clarabel), and cross-checked against toppra.
"""

from . import plot  # matplotlib is imported only when a figure is drawn
from .constraints import Limits
from .errors import NoSolutionError, ProblemError, SolverError, ToptourError
from .examples import six_axis_example
from .ik import inverse_kinematics, select_configurations, task_configurations
from .path import CubicSplinePath, Grid, HermitePath, make_grid, make_path
from .problem import TraversalProblem, check_order, paper_example, paper_task_points
from .result import Parameterization, SolverStats, Trajectory
from .robots import PlanarTwoLink, Robot, UrdfRobot
from .timing import SCHEMES, Discretization, TimingProblem
from .topp import solve
from .topp.rbf import solve_rbf
from .tour import SearchResult, reversal_symmetry, search

__version__ = "0.1.0"

__all__ = [
    "CubicSplinePath", "Discretization", "Grid", "HermitePath", "Limits", "NoSolutionError",
    "Parameterization", "PlanarTwoLink", "ProblemError", "Robot", "SCHEMES", "SolverError",
    "SolverStats", "TimingProblem", "Trajectory", "TraversalProblem", "ToptourError",
    "check_order", "make_grid", "make_path", "paper_example", "paper_task_points", "solve",
    "solve_rbf", "plot",
    "__version__",
    # any robot (URDF, IK, the six-axis example)
    "UrdfRobot", "inverse_kinematics", "select_configurations", "six_axis_example",
    "task_configurations",
    # tour search
    "SearchResult", "reversal_symmetry", "search",
]
