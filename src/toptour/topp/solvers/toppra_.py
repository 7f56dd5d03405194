"""The independent cross-check: toppra's reachability analysis on the same path and grid.

The path is wrapped as a toppra ``AbstractGeometricPath`` (single-valued: the right-hand
segment at a knot, the last segment at s = 1) and the constraints are toppra's own classes
built from the robot itself by each constraint object
(:meth:`toptour.constraints.Constraint.toppra_constraint`: ``JointTorqueConstraint`` calling the
robot's inverse dynamics point by point, ``JointVelocityConstraint``,
``JointAccelerationConstraint``, and a small ``LinearConstraint`` for the tool speed from the
robot's Jacobian), not from toptour's coefficient arrays, so agreement between the two is a
real cross-check.

toppra's forward pass is greedy, not optimal on coarse grids (measured 0.35% slower than the
convex optimum in the median at N = 200), so its certified results are "feasible", never
"optimal". toppra imposes only the two boundary speeds: interior knot speeds are refused.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from ..._validate import as_choice
from ...errors import SolverError
from ..discretization import bare_discretization
from ..grid import make_grid
from ..registry import InnerSolver, register
from ..result import SolverStats, Status, make_result


def _toppra():
    try:
        import toppra
        import toppra.algorithm
        import toppra.constraint
    except ImportError as exc:  # pragma: no cover - toppra is a hard dependency
        raise SolverError(f"method='toppra' needs the toppra package: {exc}") from None
    logging.getLogger("toppra").setLevel(logging.ERROR)
    return toppra


def _wrap_path(path):
    ta = _toppra()

    class ToppraPath(ta.interpolator.AbstractGeometricPath):
        """toptour path seen by toppra; single-valued (right-hand segment at knots)."""

        def __init__(self, p):
            self._p = p

        def __call__(self, path_positions, order=0):
            s = np.asarray(path_positions, dtype=float)
            out = self._p(np.atleast_1d(s), order=order)
            return out[0] if s.ndim == 0 else out

        @property
        def dof(self):
            return self._p.n_dof

        @property
        def path_interval(self):
            return np.array([0.0, 1.0])

        @property
        def waypoints(self):
            return self._p.knots, self._p.points

    return ToppraPath(path)


def toppra_constraints(timing, scheme: str):
    """toppra constraint objects for the timing problem's robot and limits."""
    ta = _toppra()
    kind = {"interpolation": ta.constraint.DiscretizationType.Interpolation,
            "collocation": ta.constraint.DiscretizationType.Collocation}[scheme]
    return [c.toppra_constraint(timing.robot, ta, kind)
            for c in timing.limits.timing_constraints]


@dataclass(frozen=True)
class ToppraOptions:
    """Options of the toppra cross-check: ``solver_wrapper``, toppra's LP back end."""

    solver_wrapper: str = "seidel"

    def __post_init__(self):
        as_choice("solver_wrapper", self.solver_wrapper, ("seidel", "hotqpoases", "qpoases",
                                                          "cvxpy", "ecos"))


def solve_toppra(timing, n_grid: int = 200, scheme: str = "interpolation",
                 options: ToppraOptions = ToppraOptions()):
    """toppra's TOPP-RA on the same path and grid as the convex solver (uncertified).

    Parameters
    ----------
    timing : TimingProblem
    n_grid : int
        Number of intervals (the grid contains every knot, as for the convex solver).
    scheme : {"interpolation", "collocation"}
        toppra's discretization scheme.
    options : ToppraOptions
    """
    ta = _toppra()
    t0 = time.perf_counter()
    grid = make_grid(timing.path.knots, n_grid)
    disc = bare_discretization(timing, grid, scheme)
    if disc.infeasible:
        return make_result(disc, None, Status.INFEASIBLE, SolverStats(solver="toppra"),
                           "toppra", disc.infeasible)
    factor = timing.tool_speed_factor(grid.s[[0, -1]])
    sd = []
    for v, f in zip(timing.boundary_speed, factor, strict=True):
        if v > 0 and f <= 0:
            return make_result(disc, None, Status.INFEASIBLE, SolverStats(solver="toppra"),
                               "toppra", "a non-zero boundary speed where the tool cannot move")
        sd.append(v / f if v > 0 else 0.0)
    path = _wrap_path(timing.path)
    instance = ta.algorithm.TOPPRA(toppra_constraints(timing, scheme), path,
                                   gridpoints=grid.s, solver_wrapper=options.solver_wrapper)
    t1 = time.perf_counter()
    sdd, sdv, _ = instance.compute_parameterization(sd[0], sd[1])
    t2 = time.perf_counter()
    stats = SolverStats(solver=f"toppra/{options.solver_wrapper}", setup_time=t1 - t0,
                        solve_time=t2 - t1, total_time=t2 - t0)
    if sdv is None or np.isnan(sdv).any():
        return make_result(disc, None, Status.INFEASIBLE, stats, "toppra",
                           "infeasible: toppra found the path not controllable (truly "
                           "infeasible, badly conditioned, or beyond toppra's built-in caps "
                           "sdot^2 <= 1e4 and |sddot| <= 1e4 in the path's own parameter)")
    a = np.asarray(sdv, dtype=float) ** 2
    param = ta.parametrizer.ParametrizeConstAccel(path, grid.s, np.asarray(sdv))
    return make_result(disc, a, Status.OPTIMAL, stats, "toppra",
                       "feasible (toppra's greedy pass: not proven optimal)",
                       b=np.asarray(sdd, dtype=float),
                       extra={"toppra_duration": float(param.duration)})


ENTRY = register(InnerSolver(
    name="toppra", options=ToppraOptions, schemes=("interpolation", "collocation"),
    default_scheme="interpolation", exact=False, knot_speeds=False,
    solve_timing=solve_toppra,
    description="toppra's reachability analysis on the same path and grid: the independent "
                "cross-check (greedy, not proven optimal)"))
