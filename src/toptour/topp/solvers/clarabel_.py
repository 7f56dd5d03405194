"""The convex inner solver (Verscheure et al. 2009), as a second-order cone program.

Variables are ``a_k = sdot(s_k)^2`` on the grid (``b_k`` is eliminated:
``b_k = (a_{k+1} - a_k) / (2 ds_k)``). The traversal time is

    T = sum_k 2 ds_k / (sqrt(a_k) + sqrt(a_{k+1})),

convex in ``a`` (``inv_pos`` of a concave sum of square roots). As a cone program, with
``c_k <= sqrt(a_k)`` and ``d_k >= 1 / (c_k + c_{k+1})`` (both second-order cones)::

    minimize    sum_k 2 ds_k d_k
    subject to  a_k >= 0,  ||(2 c_k, a_k - 1)|| <= a_k + 1,
                ||(2, c_k + c_{k+1} - d_k)|| <= c_k + c_{k+1} + d_k,
                lo <= P a_k + Q a_{k+1} <= hi        (every constraint row),
                a_i = prescribed                     (boundary and knot speeds).

Here the cone matrices go to Clarabel directly. Their sparsity depends only on the grid, the
scheme, the finite bounds and the prescribed points, not on the visiting order, so the pattern
is computed once per structure and each solve only fills in values. The same program written
in CVXPY is :mod:`toptour.topp.solvers.cvxpy_` (the readable reference). Scaling:
:mod:`toptour.topp.scaling`.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import clarabel
import numpy as np

from ..._util import lazy_module
from ..._validate import as_int, as_optional_limit
from ..diagnose import explain_fixed, explain_static
from ..discretization import SCHEMES
from ..registry import InnerSolver, alias, register
from ..result import SolverStats, Status, make_result
from ..scaling import ScaledRows, scaled_rows

sp = lazy_module("scipy.sparse")

_CACHE_SIZE = 16


# -- Clarabel, direct -------------------------------------------------------------------------
class _ConePattern:
    """Sparsity of the cone program for one structure; fills in values per solve.

    Prescribed ``a_i`` are substituted, not constrained: their ``c_i = sqrt(a_i)`` is a constant,
    so no cone sits on its boundary (``a_0 = 0`` with ``c_0^2 <= a_0`` as a constraint would
    leave no strictly feasible point, which slows an interior-point method).
    Variables: ``a~`` and ``c`` at the free grid points, ``d`` on every interval.
    """

    def __init__(self, N: int, k_rows: np.ndarray, fixed_index: np.ndarray):
        N1 = N + 1
        self.N, self.N1 = N, N1
        free = np.ones(N1, dtype=bool)
        free[fixed_index] = False
        nf = int(free.sum())
        var = np.full(N1, -1)
        var[free] = np.arange(nf)
        self.free, self.nf = free, nf
        self.n_var = 2 * nf + N
        ic, id_ = nf, 2 * nf
        L = k_rows.size
        rows, cols, vals = [], [], []
        # linear rows (values per solve): P at a_k, Q at a_{k+1}, free ones only
        r = np.arange(L)
        self.lin_p = free[k_rows]
        self.lin_q = free[k_rows + 1]
        rows += [r[self.lin_p], r[self.lin_q]]
        cols += [var[k_rows[self.lin_p]], var[k_rows[self.lin_q] + 1]]
        n_lin_vals = int(self.lin_p.sum() + self.lin_q.sum())
        vals.append(np.zeros(n_lin_vals))
        self.k_rows = k_rows
        r0 = L
        # SOC c_k^2 <= a_k (free k): s = (a + 1, a - 1, 2 c)
        kk = np.arange(nf)
        base = r0 + 3 * kk
        rows += [base, base + 1, base + 2]
        cols += [kk, kk, ic + kk]
        vals += [-np.ones(nf), -np.ones(nf), -2 * np.ones(nf)]
        r0 += 3 * nf
        # SOC d_k (c_k + c_{k+1}) >= 1: s = (w + d, w - d, 2), w = c_k + c_{k+1}
        k = np.arange(N)
        base = r0 + 3 * k
        for left in (True, False):
            kc = k if left else k + 1
            m = free[kc]
            rows += [base[m], base[m] + 1]
            cols += [ic + var[kc[m]], ic + var[kc[m]]]
            vals += [-np.ones(m.sum()), -np.ones(m.sum())]
        rows += [base, base + 1]
        cols += [id_ + k, id_ + k]
        vals += [-np.ones(N), np.ones(N)]
        self.d_base = base
        self.m = r0 + 3 * N
        rows = np.concatenate(rows)
        cols = np.concatenate(cols)
        self.const_vals = np.concatenate(vals)
        self.n_lin_vals = n_lin_vals
        order = np.lexsort((rows, cols))  # COO -> CSC order
        self.perm = order
        self.indices = rows[order].astype(np.int64)
        counts = np.bincount(cols, minlength=self.n_var)
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        b = np.zeros(self.m)
        b[L + 3 * kk] = 1.0
        b[L + 3 * kk + 1] = -1.0
        b[base + 2] = 2.0
        self.b_const = b
        self.L = L
        self.cones = [clarabel.NonnegativeConeT(L)] + [clarabel.SecondOrderConeT(3)] * (nf + N)
        self.P = sp.csc_matrix((self.n_var, self.n_var))
        self.solver = None  # a Clarabel solver kept for data updates (same pattern)
        self.lock = threading.Lock()
        self.fast_settings = _settings(None, None)

    def matrices(self, sr: ScaledRows, a_fixed: np.ndarray, ds: np.ndarray):
        """Cone data for one solve; ``a_fixed`` (N+1,) holds the scaled prescribed values."""
        vals = self.const_vals.copy()
        vals[: self.n_lin_vals] = np.concatenate([sr.p[self.lin_p], sr.q[self.lin_q]])
        A = sp.csc_matrix((vals[self.perm], self.indices, self.indptr), shape=(self.m, self.n_var))
        b = self.b_const.copy()
        k = self.k_rows
        b[: self.L] = sr.rhs - sr.p * a_fixed[k] - sr.q * a_fixed[k + 1]
        c_fixed = np.sqrt(a_fixed)
        w = c_fixed[:-1] + c_fixed[1:]  # constant part of c_k + c_{k+1}
        b[self.d_base] += w
        b[self.d_base + 1] += w
        q = np.zeros(self.n_var)
        q[2 * self.nf:] = 2 * ds
        return A, b, q

    def a_values(self, x: np.ndarray, a_fixed: np.ndarray) -> np.ndarray:
        a = a_fixed.copy()
        a[self.free] = x[: self.nf]
        return a


_patterns: OrderedDict = OrderedDict()


def _pattern(disc, sr: ScaledRows) -> _ConePattern:
    key = disc.structure_key()
    pat = _patterns.get(key)
    if pat is None:
        pat = _ConePattern(disc.n_intervals, sr.k, disc.fixed_index)
        _patterns[key] = pat
        if len(_patterns) > _CACHE_SIZE:
            _patterns.popitem(last=False)
    else:
        _patterns.move_to_end(key)
    return pat


def _settings(tol: float | None, max_iter: int | None, careful: bool = False):
    """Clarabel settings. The fast pass skips iterative refinement (measured: about half of
    Clarabel's time on these problems, with T unchanged to ~1e-9); ``careful`` turns it back
    on for the retry after a status other than Solved or PrimalInfeasible."""
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.presolve_enable = False  # keep every row, so the pattern and data updates stay valid
    # Our own scaling (sigma, rows normalized with their bounds) replaces Clarabel's
    # equilibration on the fast pass: a solver reused through data updates then returns
    # bit-for-bit what a fresh one would (measured: identical x, identical iterations, and
    # no more iterations than with equilibration), so T is a pure function of the data.
    st.equilibrate_enable = careful
    st.iterative_refinement_enable = careful
    if tol is not None:
        st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = tol
    if max_iter is not None:
        st.max_iter = int(max_iter)
    return st


_STATUS = {
    "Solved": Status.OPTIMAL,
    "AlmostSolved": Status.INACCURATE,
    "PrimalInfeasible": Status.INFEASIBLE,
    "AlmostPrimalInfeasible": Status.INFEASIBLE,
    "DualInfeasible": Status.SOLVER_ERROR,
    "AlmostDualInfeasible": Status.SOLVER_ERROR,
}


def _status_name(status) -> str:
    return str(status).split(".")[-1]


def _run_clarabel(pat: _ConePattern, q, A, b, settings, reuse: bool):
    """Solve, reusing the pattern's solver (only values change) when allowed and free."""
    if reuse and pat.lock.acquire(blocking=False):
        try:
            if pat.solver is None:
                pat.solver = clarabel.DefaultSolver(pat.P, q, A, b, pat.cones, settings)
            else:  # values only: the sparsity pattern is the pattern's own
                pat.solver.update(A=A.data, b=b)  # q = 2 ds: fixed by the grid, in the key
            return pat.solver.solve()
        finally:
            pat.lock.release()
    return clarabel.DefaultSolver(pat.P, q, A, b, pat.cones, settings).solve()


def _solve_clarabel(disc, tol, max_iter, reuse=True):
    t0 = time.perf_counter()
    sr = scaled_rows(disc)
    pat = _pattern(disc, sr)
    a_fixed = np.zeros(pat.N1)
    a_fixed[disc.fixed_index] = disc.fixed_value / sr.sigma
    A, b, q = pat.matrices(sr, a_fixed, disc.grid.ds)
    default = tol is None and max_iter is None
    t1 = time.perf_counter()
    sol = _run_clarabel(pat, q, A, b, _settings(tol, max_iter) if not default else
                        pat.fast_settings, reuse=default and reuse)
    raw = _status_name(sol.status)
    iterations = int(sol.iterations)
    retried = False
    if raw not in ("Solved", "PrimalInfeasible"):
        # one careful retry: iterative refinement on, a fresh solver
        sol = _run_clarabel(pat, q, A, b, _settings(tol, max_iter, careful=True), reuse=False)
        raw = _status_name(sol.status)
        iterations += int(sol.iterations)
        retried = True
    t2 = time.perf_counter()
    a = duals = None
    if raw in ("Solved", "AlmostSolved"):
        a = pat.a_values(np.asarray(sol.x), a_fixed) * sr.sigma
        duals = np.asarray(sol.z)[: pat.L].copy()
    stats = SolverStats(solver="clarabel", iterations=iterations,
                        setup_time=t1 - t0, solve_time=t2 - t1, total_time=t2 - t0,
                        extra={"clarabel_status": raw, "sigma": sr.sigma, "retried": retried,
                               "objective": float(sol.obj_val) / np.sqrt(sr.sigma)})
    return a, raw, stats, duals, sr


@dataclass(frozen=True)
class ClarabelOptions:
    """Options of the Clarabel back end.

    Attributes
    ----------
    tol : float, optional
        Clarabel's gap and feasibility tolerances (default Clarabel's 1e-8).
    max_iter : int, optional
    reuse : bool
        Reuse the structure's Clarabel solver through data updates (default; saves its
        set-up, ~15% of a solve). Without Clarabel's equilibration (see ``_settings``) a
        reused solver returns exactly what a fresh one returns, so T is a pure function of
        the data either way, as a search that must give the same result serially and in
        parallel needs; ``reuse=False`` builds a fresh solver.
    """

    tol: float | None = None
    max_iter: int | None = None
    reuse: bool = True

    def __post_init__(self):
        as_optional_limit("tol", self.tol)
        if self.max_iter is not None:
            as_int("max_iter", self.max_iter, minimum=1)
        if not isinstance(self.reuse, bool):
            from ...errors import ProblemError

            raise ProblemError(f"reuse: expected True or False, got {self.reuse!r}")


def status_of(raw: str, disc) -> tuple[Status, str]:
    """toptour's status and message for a Clarabel status name (shared with CVXPY's)."""
    status = _STATUS.get(raw, Status.SOLVER_ERROR)
    if status == Status.INFEASIBLE:
        message = explain_fixed(disc) or explain_static(disc) or (
            f"infeasible: no motion along this path respects the limits (Clarabel: {raw})")
    elif status == Status.OPTIMAL:
        message = "optimal"
    elif status == Status.INACCURATE:
        message = f"Clarabel stopped at reduced accuracy ({raw})"
    else:
        message = f"solver error: Clarabel returned {raw}"
    return Status(status), message


def solve_clarabel(disc, options: ClarabelOptions = ClarabelOptions()):
    """Solve a :class:`~toptour.topp.discretization.Discretization` as the cone program above.

    Returns
    -------
    Parameterization
        Uncertified (:func:`toptour.topp.solve` certifies): status "optimal", "inaccurate"
        (Clarabel's AlmostSolved), "infeasible" or "solver_error", the message naming
        Clarabel's own status; ``extra["duals"]`` holds the multipliers of the scaled rows
        ``extra["rows"]`` (:class:`~toptour.topp.scaling.ScaledRows`).
    """
    if disc.infeasible:
        return make_result(disc, None, Status.INFEASIBLE, SolverStats(solver="clarabel"),
                           "convex", disc.infeasible)
    a, raw, stats, duals, sr = _solve_clarabel(disc, options.tol, options.max_iter,
                                               reuse=options.reuse)
    status, message = status_of(raw, disc)
    return make_result(disc, a, status, stats, "convex", message,
                       extra={"backend": "clarabel", "duals": duals, "rows": sr})


ENTRY = register(InnerSolver(
    name="clarabel", options=ClarabelOptions, schemes=SCHEMES, default_scheme="hull",
    exact=True, duals=True, knot_speeds=True, solve_discretization=solve_clarabel,
    description="the SOCP (Verscheure et al. 2009), cone matrices handed to Clarabel directly"))
alias("convex", "clarabel")
