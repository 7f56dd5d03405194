"""The inner SOCP written in CVXPY: the readable reference definition, solved by Clarabel.

The same program as :mod:`toptour.topp.solvers.clarabel_` (same scaling, same substitution of
prescribed speeds), stated with CVXPY's atoms: ``T = sum 2 ds / (sqrt(a_k) + sqrt(a_{k+1}))``
as ``inv_pos`` of a sum of ``sqrt``. DPP-parameterized: every order-dependent value is a
parameter, so the problem is canonicalized once per structure. A test checks that both back
ends agree to 1e-6 on T.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..._util import lazy_module
from ..._validate import as_int, as_optional_limit
from ..discretization import SCHEMES
from ..registry import InnerSolver, register
from ..result import SolverStats, Status, make_result
from ..scaling import ScaledRows, scaled_rows
from .clarabel_ import status_of

sp = lazy_module("scipy.sparse")

_CACHE_SIZE = 16
_cvx_problems: OrderedDict = OrderedDict()


def clarabel_name(cvxpy_status: str) -> str:
    """A CVXPY status as the Clarabel status name it stands for (for :func:`status_of`)."""
    import cvxpy as cp

    return {cp.OPTIMAL: "Solved", cp.OPTIMAL_INACCURATE: "AlmostSolved",
            cp.INFEASIBLE: "PrimalInfeasible", cp.INFEASIBLE_INACCURATE: "AlmostPrimalInfeasible",
            cp.UNBOUNDED: "DualInfeasible"}.get(cvxpy_status, str(cvxpy_status))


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
    raw = clarabel_name(prob.status)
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


@dataclass(frozen=True)
class CvxpyOptions:
    """Options of the CVXPY reference: Clarabel's tolerances and iteration cap."""

    tol: float | None = None
    max_iter: int | None = None

    def __post_init__(self):
        as_optional_limit("tol", self.tol)
        if self.max_iter is not None:
            as_int("max_iter", self.max_iter, minimum=1)


def solve_cvxpy(disc, options: CvxpyOptions = CvxpyOptions()):
    """The CVXPY definition of the program on ``disc``, solved by Clarabel (uncertified)."""
    if disc.infeasible:
        return make_result(disc, None, Status.INFEASIBLE, SolverStats(solver="cvxpy+clarabel"),
                           "convex", disc.infeasible)
    a, raw, stats = _solve_cvxpy(disc, options.tol, options.max_iter)
    status, message = status_of(raw, disc)
    return make_result(disc, a, status, stats, "convex", message, extra={"backend": "cvxpy"})


ENTRY = register(InnerSolver(
    name="cvxpy", options=CvxpyOptions, schemes=SCHEMES, default_scheme="hull", exact=True,
    knot_speeds=True, solve_discretization=solve_cvxpy,
    description="the same SOCP written in CVXPY (DPP), solved by Clarabel: the readable "
                "reference"))
