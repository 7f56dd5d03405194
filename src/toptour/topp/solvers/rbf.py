"""The paper's own inner method: a(s) as a sum of Gaussian radial basis functions (section 3.1).

Eq. 15-21 of Zhang, Li & Guo: on a grid ``s_0 = 0 < ... < s_N = 1`` (toptour's grid, which
contains every knot of the path),

    a(s) = sum_k w_k phi_k(s) - eps,     phi_k(s) = exp(-(s - s_k)^2 / (2 delta^2)),  w >= 0,
    b(s) = a'(s) / 2 = (1/2) sum_k w_k phi_k'(s),

with one Gaussian centred on every grid point (the paper centres them on the interior points
only; toptour also centres one at each end), width ``delta`` and offset ``eps``. The program
solved is

    minimize    T_rect(w) = sum_k ds_k / sqrt(a(m_k))         (eq. 20, m_k interval midpoints)
    subject to  w >= 0,
                every canonical limit row at every grid point  (eq. 21: torque, joint velocity
                    in its linear form q'^2 a <= qd_max^2, and any acceleration / tool-speed
                    limit), evaluated with (a(s_k), b(s_k)) of the RBF profile; at an interior
                    knot of a Hermite path q'' jumps, so the rows are imposed with the path data
                    of both adjacent segments there,
                a(s_k) >= 0 at every grid point                 (eq. 12's a(s) > 0),
                a(s_i) = prescribed at the knots                (boundary and knot speeds, as
                    equalities).

The torque rows are linear in w (``tau = m b + c a + g`` with toptour's canonical ``m, c, g``)
and ``ds / sqrt(affine)`` is convex, so this is a convex program in w, solved by CVXPY/Clarabel
(``solver="cvxpy"``) or, as the analogue of the paper's fmincon, by SciPy's SLSQP with analytic
gradients (``solver="slsqp"``).

Formulation quirks, handled openly:

* With ``w >= 0`` and Gaussians positive everywhere, ``a(0) = 0`` forces
  ``sum_k w_k phi_k(0) = eps``. Since ``phi_k'(0) = (s_k / delta^2) phi_k(0)`` and ``s_k <= 1``,
  the acceleration from rest is capped: ``b(0) = a'(0) / 2 <= eps / (2 delta^2)`` (and, at a
  stop at s = 1, ``b(1) >= -eps / (2 delta^2)``). ``eps = 0`` would force ``a = 0`` everywhere.
  The cap is reported in ``extra["start_accel_cap"]`` beside the profile's ``b(0)``.
* The limits hold only at the grid points; between them the smooth a(s) may exceed them, and
  ``a(s) >= -eps`` is all that ``w >= 0`` guarantees between grid points.
* The rectangle rule underestimates ``int ds / sqrt(a)`` where a -> 0 (the first and last
  interval of a rest-to-rest motion: by a factor sqrt(2) on an interval where a is linear from
  0), so the program's objective is not the profile's traversal time.

How the result maps onto :class:`~toptour.result.Parameterization`: the RBF a(s) is smooth, not
piecewise linear in s as the result type assumes, so the result describes the RBF profile on a
*fine* grid: each interval of the solve grid is split into ``refine`` equal pieces, the exact
``a(s)`` is evaluated at the fine points, and the result is the piecewise-linear-in-s profile
through those values (``b`` the chord slopes). Its ``duration``, ``t``, ``sample()``, ``tau`` and
``limit_ratios()`` therefore describe the actual RBF profile to within the fine grid's
resolution (O(ds_fine^2) in a), and ``duration`` is the *true* traversal time of the RBF profile
(``extra["true_time"]``); the program's own rectangle-rule objective is
``extra["rectangle_time"]``. ``result.discretization`` is the fine grid's ``"endpoints"``
discretization (so the limit checks use real rows), ``result.scheme`` is ``"rbf-grid"``, and
``extra`` holds the weights, delta, eps, the solve grid and the program.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..._util import lazy_module
from ..._validate import as_choice, as_int, as_optional_limit, as_positive_float
from ..certify import GRID_TOL, Certificate
from ..grid import Grid, make_grid
from ..registry import InnerSolver, register
from ..result import SolverStats, Status, make_result
from ..scaling import typical_a as _typical_a
from .cvxpy_ import clarabel_name

sp = lazy_module("scipy.sparse")

SCHEME = "rbf-grid"
SOLVERS = ("cvxpy", "slsqp")
#: Gaussians are truncated where phi < 1e-16: |s - s_k| > sqrt(2 ln 1e16) delta
_CUTOFF = float(np.sqrt(2 * np.log(1e16)))
#: default width, in mean grid spacings
DELTA_FACTOR = 2.0
#: default offset, in units of the typical sdot^2 the limits allow
EPS_FACTOR = 0.1


def gaussian_basis(s, centres, delta: float):
    """Gaussian RBFs and their s-derivatives at ``s``, truncated below 1e-16.

    Parameters
    ----------
    s : array (E,)
        Evaluation points.
    centres : array (K,), increasing
    delta : float
        Width (units of s).

    Returns
    -------
    Phi, dPhi : scipy.sparse.csr_matrix (E, K)
        ``phi_k(s_e)`` and ``phi_k'(s_e) = -(s_e - s_k) / delta^2 phi_k(s_e)``.
    """
    s = np.asarray(s, dtype=float)
    c = np.asarray(centres, dtype=float)
    radius = _CUTOFF * delta
    lo = np.searchsorted(c, s - radius, side="left")
    hi = np.searchsorted(c, s + radius, side="right")
    counts = hi - lo
    rows = np.repeat(np.arange(s.size), counts)
    start = np.repeat(lo - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    cols = start + np.arange(rows.size)
    d = s[rows] - c[cols]
    phi = np.exp(-0.5 * (d / delta) ** 2)
    shape = (s.size, c.size)
    Phi = sp.csr_matrix((phi, (rows, cols)), shape=shape)
    dPhi = sp.csr_matrix((-d / delta**2 * phi, (rows, cols)), shape=shape)
    return Phi, dPhi


def refine_grid(grid: Grid, refine: int) -> Grid:
    """Split every interval of ``grid`` into ``refine`` equal pieces (knots stay grid points)."""
    r = int(refine)
    u = np.arange(r) / r
    s = np.append((grid.s[:-1, None] + grid.ds[:, None] * u[None, :]).ravel(), grid.s[-1])
    s[grid.knot_index * r] = grid.s[grid.knot_index]
    return Grid(s=s, segment=np.repeat(grid.segment, r), knot_index=grid.knot_index * r)


@dataclass(frozen=True, eq=False)
class RBFProgram:
    """Eq. 20-21 for one path and grid, in scaled weights ``x = w / sigma``.

    ``a(s) = sigma (Phi(s) x - eps / sigma)``; every array below is in these scaled units, and
    ``T_rect = rect_time(x) / sqrt(sigma)``.

    Attributes
    ----------
    grid : Grid
        The solve grid; centres are its points.
    delta, eps : float
        Width (units of s) and offset (1/s^2).
    sigma : float
        Scale of a (1/s^2): a typical sdot^2 allowed by the rows.
    ds : array (N,)
        Interval lengths (rectangle-rule weights).
    Phi_mid : csr (N, N+1)
        Basis at the interval midpoints.
    Phi_grid : csr (N+1, N+1)
        Basis at the grid points (for ``a >= 0``).
    G, h : csr (L, N+1), array (L,)
        Limit rows ``G x <= h``, each normalized by its largest coefficient.
    E, f : csr (F, N+1), array (F,)
        Prescribed ``a`` at knots: ``E x = f``.
    names : tuple of str (L,)
        The limit each row of G comes from, with its side and grid index.
    infeasible : str or None
        Set when the data alone prove infeasibility.
    """

    timing: object
    grid: Grid
    delta: float
    eps: float
    sigma: float
    ds: np.ndarray
    Phi_mid: sp.csr_matrix
    Phi_grid: sp.csr_matrix
    G: sp.csr_matrix
    h: np.ndarray
    E: sp.csr_matrix
    f: np.ndarray
    infeasible: str | None = None

    @property
    def eps_scaled(self) -> float:
        return self.eps / self.sigma

    @property
    def n_weights(self) -> int:
        return self.grid.s.size

    def rect_time_scaled(self, x) -> float:
        """``sum ds_k / sqrt(Phi(m_k) x - eps~)`` (inf outside the domain)."""
        am = self.Phi_mid @ x - self.eps_scaled
        if np.any(am <= 0):
            return float("inf")
        return float(np.sum(self.ds / np.sqrt(am)))

    def rectangle_time(self, w) -> float:
        """The program's objective (eq. 20) for weights ``w`` (1/s^2), in s."""
        return self.rect_time_scaled(np.asarray(w) / self.sigma) / np.sqrt(self.sigma)

    def profile(self, w, s):
        """The RBF profile at ``s``: ``a(s)`` (1/s^2) and ``b(s) = a'(s) / 2`` (1/s^2)."""
        Phi, dPhi = gaussian_basis(s, self.grid.s, self.delta)
        w = np.asarray(w, dtype=float)
        return Phi @ w - self.eps, 0.5 * (dPhi @ w)


def _grid_points_both_sides(grid: Grid):
    """Evaluation points of the rbf-grid scheme: every grid point (right-hand segment; the last
    segment at s = 1), plus every interior knot again on its left-hand segment."""
    seg = np.append(grid.segment, grid.segment[-1])
    inner = grid.knot_index[1:-1]
    s_eval = np.concatenate([grid.s, grid.s[inner]])
    seg_eval = np.concatenate([seg, grid.segment[inner - 1]])
    index = np.concatenate([np.arange(grid.s.size), inner])
    return s_eval, seg_eval, index


def typical_a(timing, n_grid: int = 200) -> float:
    """The scale sigma (1/s^2) that ``eps`` defaults are relative to: the median over the grid
    points of the largest ``a`` each limit row allows with ``|b| ~ a``."""
    grid = make_grid(timing.path.knots, n_grid)
    s_eval, seg_eval, _ = _grid_points_both_sides(grid)
    return _typical_a(timing.rows_at(s_eval, seg_eval))


def build_program(timing, n_grid: int = 200, delta: float | None = None,
                  eps: float | None = None, grid: Grid | None = None) -> RBFProgram:
    """Assemble eq. 20-21 for ``timing`` on a grid of ``n_grid`` intervals.

    Parameters
    ----------
    timing : TimingProblem
    n_grid : int
        Intervals N (N + 1 Gaussians, one per grid point).
    delta : float, optional
        Gaussian width in units of s; default ``DELTA_FACTOR`` (2) mean grid spacings.
    eps : float, optional
        Offset in eq. 15 (1/s^2); default ``EPS_FACTOR * sigma`` (a tenth of the typical
        sdot^2 the limits allow, see :func:`toptour.topp.scaling.typical_a`). It caps the
        acceleration from rest at ``eps / (2 delta^2)``; too large an ``eps / delta`` makes the
        program infeasible (a positive Gaussian sum cannot stay flat at ``eps`` near a rest
        point, so ``a`` gets slopes of order ``eps / delta`` there that the limits may forbid).
    """
    grid = make_grid(timing.path.knots, n_grid) if grid is None else grid
    N = grid.n_intervals
    delta = DELTA_FACTOR / N if delta is None else as_positive_float("delta", delta)
    s_eval, seg_eval, _ = _grid_points_both_sides(grid)
    rows = timing.rows_at(s_eval, seg_eval)
    sigma = _typical_a(rows)
    eps = EPS_FACTOR * sigma if eps is None else as_positive_float("eps", eps)
    eps_t = eps / sigma
    Phi_e, dPhi_e = gaussian_basis(s_eval, grid.s, delta)
    # rows: A a + B b in [lo, hi] with a = sigma (Phi x - eps~), b = sigma dPhi x / 2
    blocks, rhs, names = [], [], []
    for r in range(rows.n_rows):
        A, B = rows.A[:, r], rows.B[:, r]
        Gr = sp.diags(A) @ Phi_e + sp.diags(0.5 * B) @ dPhi_e
        for side, bound, sign in (("hi", rows.hi[:, r], 1.0), ("lo", rows.lo[:, r], -1.0)):
            fin = np.isfinite(bound)
            if not fin.any():
                continue
            blocks.append(sign * Gr[np.flatnonzero(fin)])
            rhs.append(sign * (bound[fin] / sigma + A[fin] * eps_t))
            names += [f"{rows.names[r]}:{side}"] * int(fin.sum())
    if blocks:
        G = sp.vstack(blocks).tocsr()
        h = np.concatenate(rhs)
        scale = np.asarray(abs(G).max(axis=1).todense()).ravel()
        scale = np.where(scale > 0, scale, 1.0)
        G = (sp.diags(1.0 / scale) @ G).tocsr()
        h = h / scale
    else:
        G, h = sp.csr_matrix((0, grid.s.size)), np.zeros(0)
    mid = 0.5 * (grid.s[:-1] + grid.s[1:])
    Phi_mid, _ = gaussian_basis(mid, grid.s, delta)
    Phi_grid, _ = gaussian_basis(grid.s, grid.s, delta)
    fidx, fval, problem, _ = timing.fixed_speeds(grid)
    E = Phi_grid[fidx]
    f = fval / sigma + eps_t
    return RBFProgram(timing=timing, grid=grid, delta=float(delta), eps=float(eps),
                      sigma=sigma, ds=grid.ds, Phi_mid=Phi_mid, Phi_grid=Phi_grid, G=G, h=h,
                      E=E, f=f, infeasible=problem)


# -- solvers ----------------------------------------------------------------------------------
def _solve_cvxpy(prog: RBFProgram, tol, max_iter):
    import cvxpy as cp

    n = prog.n_weights
    x = cp.Variable(n, nonneg=True, name="w_scaled")
    am = prog.Phi_mid @ x - prog.eps_scaled
    objective = cp.Minimize(cp.sum(cp.multiply(prog.ds, cp.power(am, -0.5))))
    cons = [prog.Phi_grid @ x >= prog.eps_scaled, prog.E @ x == prog.f]
    if prog.G.shape[0]:
        cons.append(prog.G @ x <= prog.h)
    problem = cp.Problem(objective, cons)
    opts = {"verbose": False}
    if tol is not None:
        opts.update(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol)
    if max_iter is not None:
        opts["max_iter"] = int(max_iter)
    try:
        problem.solve(solver=cp.CLARABEL, **opts)
    except cp.error.SolverError as exc:
        return None, "solver_error", f"solver error: {exc}", {}
    raw = clarabel_name(problem.status)
    status = {"Solved": "optimal", "AlmostSolved": "inaccurate",
              "PrimalInfeasible": "infeasible", "AlmostPrimalInfeasible": "infeasible"}.get(
                  raw, "solver_error")
    info = {"iterations": problem.solver_stats.num_iters,
            "compile_time": problem.compilation_time, "cvxpy_status": problem.status}
    message = {"optimal": "optimal", "inaccurate": "Clarabel stopped at reduced accuracy",
               "infeasible": "infeasible: no RBF profile meets the limits at the grid points "
                             "(Clarabel, via CVXPY)"}.get(
                  status, f"solver error: CVXPY status {problem.status}")
    xv = None if x.value is None or status not in ("optimal", "inaccurate") else \
        np.maximum(np.asarray(x.value), 0.0)
    return xv, status, message, info


def _solve_slsqp(prog: RBFProgram, tol, max_iter):
    """SciPy SLSQP (the analogue of the paper's fmincon), analytic gradients, dense Jacobians.

    The objective ``sum ds / sqrt(am)`` is continued below ``am = tau`` by its second-order
    Taylor polynomial (convex, C2 at tau), so that SLSQP's iterates, which may leave the domain
    ``am > 0`` between line searches, see finite values and gradients; at a solution
    ``am >= tau`` is imposed, so the objective there is the paper's. Start: constant weights
    giving a(s) a tenth of the typical sdot^2 in the interior (infeasible at the rest points;
    SLSQP restores feasibility).
    """
    from scipy.optimize import minimize

    n = prog.n_weights
    ds, e = prog.ds, prog.eps_scaled
    Pm = prog.Phi_mid
    Pm_dense = Pm.toarray()
    tau = 1e-4  # scaled a (a / sigma) below which the objective is continued

    def parts(x):
        am = Pm @ x - e
        low = am < tau
        d = np.where(low, am - tau, 0.0)
        r = np.sqrt(np.where(low, tau, am))
        f = np.where(low, 1 / r - 0.5 * d / r**3 + 0.375 * d**2 / r**5, 1 / r)
        g = np.where(low, -0.5 / r**3 + 0.75 * d / r**5, -0.5 / r**3)
        return f, g

    def fun(x):
        return float(np.sum(ds * parts(x)[0]))

    def jac(x):
        return Pm.T @ (ds * parts(x)[1])

    G = prog.G.toarray()
    Pg = prog.Phi_grid.toarray()
    E = prog.E.toarray()
    cons = [{"type": "ineq", "fun": lambda x: prog.h - G @ x, "jac": lambda x: -G},
            {"type": "ineq", "fun": lambda x: Pg @ x - e, "jac": lambda x: Pg},
            {"type": "ineq", "fun": lambda x: Pm_dense @ x - e - tau,
             "jac": lambda x: Pm_dense},
            {"type": "eq", "fun": lambda x: E @ x - prog.f, "jac": lambda x: E}]
    level = np.median(np.asarray(Pm.sum(axis=1)).ravel())
    x0 = np.full(n, (1e-1 + e) / level)
    res = minimize(fun, x0, jac=jac, method="SLSQP", bounds=[(0.0, None)] * n,
                   constraints=cons,
                   options={"maxiter": 1000 if max_iter is None else int(max_iter),
                            "ftol": 1e-10 if tol is None else float(tol)})
    x = np.maximum(res.x, 0.0)
    viol = max(float(np.max(G @ x - prog.h, initial=0.0)),
               float(np.max(e - Pg @ x, initial=0.0)),
               float(np.max(np.abs(E @ x - prog.f), initial=0.0)))
    info = {"iterations": int(res.nit), "slsqp_status": int(res.status),
            "slsqp_message": str(res.message), "max_violation": viol,
            "n_fun": int(res.nfev), "n_jac": int(getattr(res, "njev", 0) or 0)}
    feasible = viol <= 1e-6
    if res.success and feasible:
        return x, "optimal", "optimal (SLSQP)", info
    if res.status == 4 or not feasible:  # "Inequality constraints incompatible"
        return None, "infeasible", (
            f"infeasible according to SLSQP ({res.message}; largest scaled row violation "
            f"{viol:.2g}); a local verdict, not a certificate"), info
    return x, "inaccurate", f"SLSQP stopped: {res.message}", info


@dataclass(frozen=True)
class RbfOptions:
    """Options of the RBF method (see :func:`solve_rbf`)."""

    delta: float | None = None
    eps: float | None = None
    solver: str = "cvxpy"
    refine: int = 16
    tol: float | None = None
    max_iter: int | None = None

    def __post_init__(self):
        if self.delta is not None:
            as_positive_float("delta", self.delta)
        if self.eps is not None:
            as_positive_float("eps", self.eps)
        as_choice("solver", self.solver, SOLVERS)
        as_int("refine", self.refine, minimum=1)
        as_optional_limit("tol", self.tol)
        if self.max_iter is not None:
            as_int("max_iter", self.max_iter, minimum=1)


def _certificate(timing, prog: RBFProgram, a_grid, b_grid) -> Certificate:
    """The RBF profile itself (a(s), a'(s)/2) at the points its program constrains."""
    s_eval, seg_eval, index = _grid_points_both_sides(prog.grid)
    rows = timing.rows_at(s_eval, seg_eval)
    r = rows.ratios(a_grid[index], b_grid[index])
    if r.size == 0:
        return Certificate(ok=True, worst_grid=0.0, worst_dense=None, worst_name="",
                           worst_s=0.0)
    e, j = np.unravel_index(int(np.argmax(r)), r.shape)
    return Certificate(ok=bool(r[e, j] <= 1 + GRID_TOL), worst_grid=float(r[e, j]),
                       worst_dense=None, worst_name=rows.names[j], worst_s=float(s_eval[e]))


def solve_rbf(timing, n_grid: int = 200, scheme: str = SCHEME,
              options: RbfOptions = RbfOptions()):
    """The paper's RBF method (eq. 15-21) on ``timing``'s path; see the module docstring.

    Parameters
    ----------
    timing : TimingProblem
    n_grid : int
        Intervals N of the solve grid (N + 1 Gaussians).
    scheme : {"rbf-grid"}
        Limits at the grid points, both sides at interior knots (the only scheme).
    options : RbfOptions
        With the fields:
    delta : float, optional
        Gaussian width (units of s); default 2 mean grid spacings.
    eps : float, optional
        Offset of eq. 15 (1/s^2); default a tenth of the typical sdot^2 the limits allow.
    solver : {"cvxpy", "slsqp"}
        CVXPY with Clarabel, or SciPy's SLSQP (the paper used fmincon's SQP).
    refine : int
        Fine-grid pieces per interval on which the true a(s) is represented (default 16).
    tol, max_iter : optional
        Clarabel's gap/feasibility tolerance, or SLSQP's ``ftol``; iteration cap.

    Returns
    -------
    Parameterization
        ``duration`` is the true traversal time of the RBF profile; ``extra`` has
        ``rectangle_time`` (eq. 20's objective, s), ``true_time``, ``weights`` (w, 1/s^2),
        ``delta``, ``eps``, ``solver``, ``grid`` (the solve grid), ``a_grid`` and ``b_grid``
        (exact a and a'/2 at its points), ``start_accel`` (b(0)) and ``start_accel_cap``
        (``eps / (2 delta^2)``), ``min_a`` (smallest a on the fine grid), ``program``.
    """
    delta, eps, solver, refine = options.delta, options.eps, options.solver, options.refine
    tol, max_iter = options.tol, options.max_iter
    t0 = time.perf_counter()
    prog = build_program(timing, n_grid=n_grid, delta=delta, eps=eps)
    fine = refine_grid(prog.grid, refine)
    disc = timing.discretize_on(fine, "endpoints")
    base_extra = {"delta": prog.delta, "eps": prog.eps, "solver": solver, "grid": prog.grid,
                  "refine": int(refine), "program": prog,
                  "start_accel_cap": prog.eps / (2 * prog.delta**2)}
    t1 = time.perf_counter()
    if prog.infeasible:
        x, status, message, info = None, "infeasible", prog.infeasible, {}
    else:
        run = _solve_cvxpy if solver == "cvxpy" else _solve_slsqp
        x, status, message, info = run(prog, tol, max_iter)
    t2 = time.perf_counter()
    stats = SolverStats(solver="cvxpy+clarabel" if solver == "cvxpy" else "scipy-slsqp",
                        iterations=info.get("iterations"), setup_time=t1 - t0,
                        solve_time=t2 - t1, total_time=t2 - t0, extra=info)
    if x is None:
        return make_result(disc, None, status, stats, "rbf", message, extra=base_extra,
                           scheme=SCHEME)
    w = x * prog.sigma
    a_fine, _ = prog.profile(w, fine.s)
    a_grid, b_grid = prog.profile(w, prog.grid.s)
    min_a = float(a_fine.min())
    a_fine[disc.fixed_index] = np.where(disc.fixed_value == 0, 0.0, a_fine[disc.fixed_index])
    inner = np.ones(fine.s.size, dtype=bool)
    inner[[0, -1]] = False
    scale_a = max(float(np.abs(a_fine).max()), 1e-300)
    if np.any(a_fine[inner] < -1e-9 * scale_a):
        status = "inaccurate"
        message = (f"{message}; the RBF a(s) dips below zero between grid points (min "
                   f"{min_a:.3g} 1/s^2): the profile stops there, clipped at 0")
    extra = dict(base_extra, weights=w, rectangle_time=prog.rect_time_scaled(x)
                 / np.sqrt(prog.sigma), a_grid=a_grid, b_grid=b_grid,
                 start_accel=float(b_grid[0]), min_a=min_a)
    res = make_result(disc, a_fine, status, stats, "rbf", message, extra=extra, scheme=SCHEME,
                      certificate=_certificate(timing, prog, a_grid, b_grid))
    if res.status == Status.SOLVER_ERROR:
        # a(s) <= 0 on a whole fine interval: the program's optimum is not a motion
        return make_result(disc, None, Status.SOLVER_ERROR, stats, "rbf",
                           f"{message}; the RBF optimum is not a traversal: a(s) <= 0 on an "
                           "interval between grid points", extra=extra, scheme=SCHEME)
    extra["true_time"] = res.duration
    return res


def _solve(timing, n_grid, scheme, options):
    return solve_rbf(timing, n_grid, scheme, options)


ENTRY = register(InnerSolver(
    name="rbf", options=RbfOptions, schemes=(SCHEME,), default_scheme=SCHEME, optimal=True,
    knot_speeds=True, solve_timing=_solve,
    description="the paper's radial-basis-function discretization of a(s) (eq. 15-21)"))
