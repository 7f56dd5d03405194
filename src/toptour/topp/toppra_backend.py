"""The independent cross-check: toppra's reachability analysis on the same path and grid.

The path is wrapped as a toppra ``AbstractGeometricPath`` (single-valued: the right-hand
segment at a knot, the last segment at s = 1) and the constraints are toppra's own classes
built from the robot itself (``JointTorqueConstraint`` calling the robot's inverse dynamics
point by point, ``JointVelocityConstraint``, ``JointAccelerationConstraint``), not from
toptour's coefficient arrays, so agreement between the two is a real cross-check. A tool speed
limit is a small toppra ``LinearConstraint`` computing its velocity bound from the robot's
Jacobian.

toppra imposes only the two boundary speeds: interior knot speeds raise :class:`ProblemError`.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from ..errors import ProblemError, SolverError
from ..result import SolverStats, make_result

_BIG = 1e12  # stands for an infinite bound in toppra's solvers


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


def _bounds(lo, hi):
    return np.column_stack([np.clip(lo, -_BIG, _BIG), np.clip(hi, -_BIG, _BIG)])


def toppra_constraints(timing, scheme: str):
    """toppra constraint objects for the timing problem's robot and limits."""
    ta = _toppra()
    dt = ta.constraint.DiscretizationType
    kind = {"interpolation": dt.Interpolation, "collocation": dt.Collocation}[scheme]
    robot, lim = timing.robot, timing.limits
    n = robot.n_dof
    out = []
    if lim.torque is not None:
        def inv_dyn(q, qd, qdd):
            return robot.inverse_dynamics(q, qd, qdd)

        out.append(ta.constraint.JointTorqueConstraint(
            inv_dyn, _bounds(*lim.torque), np.zeros(n), discretization_scheme=kind))
    if lim.velocity is not None:
        v = np.clip(lim.velocity, 0, _BIG)
        out.append(ta.constraint.JointVelocityConstraint(np.column_stack([-v, v])))
    if lim.acceleration is not None:
        out.append(ta.constraint.JointAccelerationConstraint(
            _bounds(*lim.acceleration), discretization_scheme=kind))
    if lim.needs_tool_jacobian:
        vmax = lim.tool_speed

        class ToolSpeed(ta.constraint.LinearConstraint):
            """x = sdot^2 <= v_max^2 / |J(q) q'|^2, from the robot's Jacobian."""

            def __init__(self):
                super().__init__()
                self.dof = n

            def compute_constraint_params(self, path, gridpoints):
                q = path(gridpoints, 0)
                dq = path(gridpoints, 1)
                f2 = np.sum(np.einsum("kdn,kn->kd", robot.jacobian(q), dq) ** 2, axis=1)
                with np.errstate(divide="ignore"):
                    xmax = np.where(f2 > 0, vmax**2 / np.where(f2 > 0, f2, 1.0), _BIG)
                xbound = np.column_stack([np.zeros_like(xmax), np.minimum(xmax, _BIG)])
                return None, None, None, None, None, None, xbound

        out.append(ToolSpeed())
    return out


def solve_toppra(timing, n_grid: int = 200, scheme: str = "interpolation",
                 solver_wrapper: str = "seidel"):
    """toppra's TOPP-RA on the same path and grid as the convex solver.

    Parameters
    ----------
    timing : TimingProblem
    n_grid : int
        Number of intervals (the grid contains every knot, as for the convex solver).
    scheme : {"interpolation", "collocation"}
        toppra's discretization scheme.
    solver_wrapper : str
        toppra's LP back end ("seidel", its fastest).
    """
    if scheme not in ("interpolation", "collocation"):
        raise ProblemError(
            f"scheme: toppra supports 'interpolation' or 'collocation', got {scheme!r}")
    if timing.knot_speed is not None:
        raise ProblemError(
            "knot_speed: method='toppra' cannot impose interior knot speeds; "
            "use method='convex' (or knot_speed=None)")
    ta = _toppra()
    t0 = time.perf_counter()
    disc = timing.discretize(n_grid, scheme)  # same grid; used for the result's diagnostics
    # boundary speeds as toppra's sdot
    factor = timing.tool_speed_factor(disc.grid.s[[0, -1]])
    sd = []
    for v, f in zip(timing.boundary_speed, factor, strict=True):
        if v > 0 and f <= 0:
            return make_result(disc, None, "infeasible", SolverStats(solver="toppra"), "toppra",
                               "a non-zero boundary speed where the tool cannot move")
        sd.append(v / f if v > 0 else 0.0)
    path = _wrap_path(timing.path)
    instance = ta.algorithm.TOPPRA(toppra_constraints(timing, scheme), path,
                                   gridpoints=disc.grid.s, solver_wrapper=solver_wrapper)
    t1 = time.perf_counter()
    sdd, sdv, _ = instance.compute_parameterization(sd[0], sd[1])
    t2 = time.perf_counter()
    stats = SolverStats(solver=f"toppra/{solver_wrapper}", setup_time=t1 - t0,
                        solve_time=t2 - t1, total_time=t2 - t0)
    if sdv is None or np.isnan(sdv).any():
        return make_result(disc, None, "infeasible", stats, "toppra",
                           "infeasible: toppra found the path not controllable (truly "
                           "infeasible, badly conditioned, or beyond toppra's built-in caps "
                           "sdot^2 <= 1e4 and |sddot| <= 1e4 in the path's own parameter)")
    a = np.asarray(sdv, dtype=float) ** 2
    param = ta.parametrizer.ParametrizeConstAccel(path, disc.grid.s, np.asarray(sdv))
    return make_result(disc, a, "optimal", stats, "toppra", "optimal (toppra)",
                       b=np.asarray(sdd, dtype=float),
                       extra={"toppra_duration": float(param.duration)})
