"""toptour: minimum-time multi-point traversal for robot manipulators.

Pick the visiting order of a set of task points and the time-optimal motion through them,
without a full stop at each point (Zhang, Li & Guo, IFAC). The inner problem for one order --
a joint path through the points, then time-optimal path parameterization -- is solved as a
second-order cone program, certified in the original units and cross-checked against toppra;
the outer problem is a search over orders.

Layout (imports point down this list only): ``model`` (robots, IK, paths) -> ``constraints``
(limits as objects) -> ``topp`` (timing problem, discretization, solver registry, results) ->
``tour`` (traversal problem, evaluator, searchers) -> ``io`` (problem files, store, figures)
-> ``cli``.
"""

from . import topp  # noqa: F401 - registers the inner solvers
from .constraints import (
    AccelerationLimit,
    Constraint,
    JerkLimit,
    Limits,
    PositionLimit,
    ToolSpeedLimit,
    TorqueLimit,
    TorqueRateLimit,
    VelocityLimit,
)
from .errors import NoSolutionError, ProblemError, SolverError, ToptourError
from .examples import paper_example, paper_task_points, six_axis_example
from .io import plot
from .model import (
    CubicSplinePath,
    HermitePath,
    PiecewiseCubicPath,
    PlanarTwoLink,
    Robot,
    UrdfRobot,
    inverse_kinematics,
    make_path,
    planar_configurations,
    select_configurations,
    shifted_configurations,
    task_configurations,
)
from .topp import (
    SCHEMES,
    Certificate,
    Discretization,
    Grid,
    InnerSettings,
    Parameterization,
    SolverStats,
    Status,
    TimingProblem,
    Trajectory,
    make_grid,
    solve,
)
from .tour import SearchResult, TraversalProblem, check_order, reversal_symmetry, search

__version__ = "0.2.0"

__all__ = [
    "AccelerationLimit", "Certificate", "Constraint", "CubicSplinePath", "Discretization",
    "Grid", "HermitePath", "InnerSettings", "JerkLimit", "Limits", "NoSolutionError",
    "Parameterization",
    "PiecewiseCubicPath", "PlanarTwoLink", "PositionLimit", "ProblemError", "Robot", "SCHEMES",
    "SearchResult", "SolverError", "SolverStats", "Status", "TimingProblem", "ToolSpeedLimit",
    "ToptourError", "TorqueLimit", "TorqueRateLimit", "Trajectory", "TraversalProblem", "UrdfRobot",
    "VelocityLimit", "__version__", "check_order", "inverse_kinematics", "make_grid",
    "make_path", "paper_example", "paper_task_points", "planar_configurations", "plot",
    "reversal_symmetry", "search", "select_configurations", "shifted_configurations",
    "six_axis_example", "solve", "task_configurations",
]
