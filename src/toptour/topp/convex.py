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

Two back ends solve the same program:

``backend="clarabel"`` (default)
    The cone matrices handed to Clarabel directly. Their sparsity depends only on the grid,
    the scheme, the finite bounds and the prescribed points, not on the visiting order, so the
    pattern is computed once per structure and each solve only fills in values.
``backend="cvxpy"``
    The readable definition in CVXPY (DPP: parameters for every order-dependent value, so the
    problem is canonicalized once per structure), solved by Clarabel through CVXPY.

Scaling: the program is solved in ``a / sigma`` with ``sigma`` a typical sdot^2 estimated from
the rows (the median over the evaluation points of the largest ``a`` each row allows with
``|b| ~ a``), and each row is divided by its largest coefficient, so that Clarabel converges
to "optimal" whether sdot^2 is 1e-4 or 1e4.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from .._validate import as_choice
from ..result import SolverStats, make_result

BACKENDS = ("clarabel", "cvxpy")
_CACHE_SIZE = 16


@dataclass(frozen=True)
class ScaledRows:
    """Finite, normalized linear rows ``coef_p a~_k + coef_q a~_{k+1} <= rhs`` (a~ = a/sigma)."""

    k: np.ndarray  # (L,) interval index of each row
    p: np.ndarray  # (L,)
    q: np.ndarray  # (L,)
    rhs: np.ndarray  # (L,)
    sigma: float


def estimate_scale(disc) -> float:
    """A typical sdot^2 (1/s^2) for scaling: see the module docstring."""
    if disc.P.shape[1] == 0 and disc.bound_hi.size == 0:
        return 1.0
    margin = np.minimum(disc.hi, -disc.lo)  # distance of a = b = 0 from the bounds
    ds = disc.grid.ds[disc.interval][:, None]
    # |A| + |B| of the canonical row, recovered from the pair (P, Q)
    den = np.abs(disc.P + disc.Q) + np.abs(disc.Q - disc.P) * ds
    with np.errstate(divide="ignore", invalid="ignore"):
        est = np.where((margin > 0) & (den > 0), margin / den, np.inf)
    per_row = est.min(axis=1) if est.shape[1] else np.zeros(0)
    if disc.bound_hi.size:  # merged speed bounds: a <= bound
        with np.errstate(divide="ignore", invalid="ignore"):
            per_row = np.concatenate(
                [per_row, disc.bound_hi / (disc.bound_P + disc.bound_Q)])
    per_row = per_row[np.isfinite(per_row) & (per_row > 0) & (per_row < 1e29)]
    if per_row.size == 0:
        fixed = disc.fixed_value[disc.fixed_value > 0]
        return float(np.median(fixed)) if fixed.size else 1.0
    sigma = float(np.median(per_row))
    return sigma if np.isfinite(sigma) and sigma > 0 else 1.0


def _row_weight(P, Q, bound):
    """Each row side's divisor: the largest of |P|, |Q| and |bound| (in units where a~ ~ 1),
    so a row whose coefficients are tiny against its bound (a joint that barely moves)
    becomes a harmless row, not one with an enormous right-hand side."""
    with np.errstate(invalid="ignore"):
        w = np.maximum(np.maximum(np.abs(P), np.abs(Q)),
                       np.where(np.isfinite(bound), np.abs(bound), 0.0))
    return np.where(w > 0, w, 1.0)


def scaled_rows(disc) -> ScaledRows:
    """The rows with finite bounds, scaled by sigma and normalized, as ``... <= rhs``."""
    sigma = estimate_scale(disc)
    P = disc.P * sigma
    Q = disc.Q * sigma
    E, R = P.shape
    k = np.broadcast_to(disc.interval[:, None], (E, R))
    fin_hi = np.isfinite(disc.hi[0]) if R else np.zeros(0, bool)
    fin_lo = np.isfinite(disc.lo[0]) if R else np.zeros(0, bool)
    w_hi, w_lo = _row_weight(P, Q, disc.hi), _row_weight(P, Q, disc.lo)
    parts_k = [k[:, fin_hi].ravel(), k[:, fin_lo].ravel()]
    parts_p = [(P / w_hi)[:, fin_hi].ravel(), (-P / w_lo)[:, fin_lo].ravel()]
    parts_q = [(Q / w_hi)[:, fin_hi].ravel(), (-Q / w_lo)[:, fin_lo].ravel()]
    parts_r = [(disc.hi / w_hi)[:, fin_hi].ravel(), (-disc.lo / w_lo)[:, fin_lo].ravel()]
    if disc.bound_hi.size:  # merged speed bounds, scaled and normalized the same way
        bp, bq, bh = disc.bound_P * sigma, disc.bound_Q * sigma, disc.bound_hi
        wb = _row_weight(bp, bq, bh)
        parts_k.append(disc.bound_interval)
        parts_p.append(bp / wb)
        parts_q.append(bq / wb)
        parts_r.append(bh / wb)
    return ScaledRows(k=np.concatenate(parts_k), p=np.concatenate(parts_p),
                      q=np.concatenate(parts_q), rhs=np.concatenate(parts_r), sigma=sigma)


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
    "Solved": "optimal",
    "AlmostSolved": "inaccurate",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible",
    "DualInfeasible": "solver_error",
    "AlmostDualInfeasible": "solver_error",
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
    a = None
    if raw in ("Solved", "AlmostSolved"):
        a = pat.a_values(np.asarray(sol.x), a_fixed) * sr.sigma
    stats = SolverStats(solver="clarabel", iterations=iterations,
                        setup_time=t1 - t0, solve_time=t2 - t1, total_time=t2 - t0,
                        extra={"clarabel_status": raw, "sigma": sr.sigma, "retried": retried,
                               "objective": float(sol.obj_val) / np.sqrt(sr.sigma)})
    return a, raw, stats


# -- CVXPY, the readable definition ---------------------------------------------------------
_cvx_problems: OrderedDict = OrderedDict()


def _cvxpy_problem(disc, sr: ScaledRows):
    """The program in CVXPY, DPP-parameterized: built and canonicalized once per structure.

    Prescribed ``a_i`` enter as parameters (with their square roots as parameters too), not
    as equality constraints, for the reason given in :class:`_ConePattern`.
    """
    import cvxpy as cp

    key = disc.structure_key()
    entry = _cvx_problems.get(key)
    if entry is not None:
        _cvx_problems.move_to_end(key)
        return entry
    N = disc.n_intervals
    N1 = N + 1
    L = sr.k.size
    fixed = disc.fixed_index
    free = np.setdiff1d(np.arange(N1), fixed)
    F, nf = fixed.size, free.size
    S_free = sp.csr_matrix((np.ones(nf), (free, np.arange(nf))), shape=(N1, nf))
    S_fixed = sp.csr_matrix((np.ones(F), (fixed, np.arange(F))), shape=(N1, max(F, 1)))
    x = cp.Variable(nf, nonneg=True, name="a_free")  # a / sigma at the free grid points
    root_fix = cp.Parameter(max(F, 1), nonneg=True, name="sqrt_a_fixed")
    p = cp.Parameter(L, name="p")
    q = cp.Parameter(L, name="q")
    rhs = cp.Parameter(L, name="rhs")
    two_ds = 2 * disc.grid.ds  # the grid is part of the structure key: a constant here
    a_free = S_free @ x  # a at every grid point, 0 where prescribed (moved into rhs)
    root = S_free @ cp.sqrt(x) + S_fixed @ root_fix
    k = sr.k
    cons = []
    if L:
        cons.append(cp.multiply(p, a_free[k]) + cp.multiply(q, a_free[k + 1]) <= rhs)
    # T = sum 2 ds / (sqrt(a_k) + sqrt(a_{k+1})), up to the constant 1/sqrt(sigma)
    time_ = cp.sum(cp.multiply(two_ds, cp.inv_pos(root[:-1] + root[1:])))
    prob = cp.Problem(cp.Minimize(time_), cons)
    entry = (prob, x, free, root_fix, p, q, rhs)
    _cvx_problems[key] = entry
    if len(_cvx_problems) > _CACHE_SIZE:
        _cvx_problems.popitem(last=False)
    return entry


def _solve_cvxpy(disc, tol, max_iter):
    import cvxpy as cp

    t0 = time.perf_counter()
    sr = scaled_rows(disc)
    prob, x, free, root_fix, p, q, rhs = _cvxpy_problem(disc, sr)
    a_fixed = np.zeros(disc.n_intervals + 1)
    a_fixed[disc.fixed_index] = disc.fixed_value / sr.sigma
    if sr.k.size:
        p.value, q.value = sr.p, sr.q
        rhs.value = sr.rhs - sr.p * a_fixed[sr.k] - sr.q * a_fixed[sr.k + 1]
    root_fix.value = np.sqrt(a_fixed[disc.fixed_index]) if disc.fixed_index.size else np.zeros(1)
    opts = {"verbose": False}
    if tol is not None:
        opts.update(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol)
    if max_iter is not None:
        opts["max_iter"] = int(max_iter)
    t1 = time.perf_counter()
    try:
        prob.solve(solver=cp.CLARABEL, **opts)
    except cp.error.SolverError as exc:
        stats = SolverStats(solver="cvxpy+clarabel", setup_time=t1 - t0,
                            total_time=time.perf_counter() - t0, extra={"error": str(exc)})
        return None, "SolverError", stats
    t2 = time.perf_counter()
    raw = {cp.OPTIMAL: "Solved", cp.OPTIMAL_INACCURATE: "AlmostSolved",
           cp.INFEASIBLE: "PrimalInfeasible", cp.INFEASIBLE_INACCURATE: "AlmostPrimalInfeasible",
           cp.UNBOUNDED: "DualInfeasible"}.get(prob.status, str(prob.status))
    a = None
    if x.value is not None:
        a = np.zeros(disc.n_intervals + 1)
        a[free] = np.asarray(x.value)
        a[disc.fixed_index] = disc.fixed_value / sr.sigma
        a *= sr.sigma
    st = prob.solver_stats
    stats = SolverStats(solver="cvxpy+clarabel", iterations=st.num_iters,
                        setup_time=t1 - t0, solve_time=st.solve_time or (t2 - t1),
                        total_time=t2 - t0,
                        extra={"clarabel_status": raw, "sigma": sr.sigma,
                               "compile_time": prob.compilation_time})
    return (a if raw in ("Solved", "AlmostSolved") else None), raw, stats


def solve_convex(disc, backend: str = "clarabel", tol: float | None = None,
                 max_iter: int | None = None, reuse: bool = True):
    """Solve a :class:`~toptour.timing.Discretization` as the cone program above.

    Parameters
    ----------
    disc : Discretization
    backend : {"clarabel", "cvxpy"}
    tol : float, optional
        Clarabel's gap and feasibility tolerances (default Clarabel's 1e-8).
    max_iter : int, optional
    reuse : bool
        Reuse the structure's Clarabel solver through data updates (default; saves its
        set-up, ~15% of a solve). Without Clarabel's equilibration (see ``_settings``) a
        reused solver returns exactly what a fresh one returns, so T is a pure function of
        the data either way, as a search that must give the same result serially and in
        parallel needs; ``reuse=False`` builds a fresh solver.

    Returns
    -------
    Parameterization
        status "optimal", "inaccurate" (Clarabel's AlmostSolved), "infeasible" or
        "solver_error", with the message naming Clarabel's own status.
    """
    as_choice("backend", backend, BACKENDS)
    method = "convex"
    if disc.infeasible:
        return make_result(disc, None, "infeasible", SolverStats(solver=backend), method,
                           disc.infeasible)
    if backend == "clarabel":
        a, raw, stats = _solve_clarabel(disc, tol, max_iter, reuse=reuse)
    else:
        a, raw, stats = _solve_cvxpy(disc, tol, max_iter)
    status = _STATUS.get(raw, "solver_error")
    if status == "infeasible":
        message = disc.explain_fixed() or (
            f"infeasible: no motion along this path respects the limits (Clarabel: {raw})")
    elif status == "optimal":
        message = "optimal"
    elif status == "inaccurate":
        message = f"Clarabel stopped at reduced accuracy ({raw})"
    else:
        message = f"solver error: Clarabel returned {raw}"
    return make_result(disc, a, status, stats, method, message,
                       extra={"backend": backend})
