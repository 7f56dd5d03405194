"""Reference computations beyond toptour's fixed-path timing (optional extra ``[ocp]``).

:func:`free_path_ocp` solves the free-path minimum-time optimal control problem through the
task points in a given order (CasADi + IPOPT): no path through the points, in that order and
under the same limits, is faster, so its optimum bounds what any path shape can gain.
:func:`free_path_bound` solves it at several resolutions with an error estimate.
"""

from .casadi_dynamics import SymbolicRobot, register_symbolic, symbolic_robot
from .ocp import OCP_SCHEMES, OcpResult, free_path_bound, free_path_ocp

__all__ = ["OCP_SCHEMES", "OcpResult", "SymbolicRobot", "free_path_bound", "free_path_ocp",
           "register_symbolic", "symbolic_robot"]
