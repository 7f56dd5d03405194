"""The one adapter between shape optimisation and today's inner API.

Shape optimisation is a client of the inner problem: it builds a path, discretizes it, solves
the time program (or the phase-1 program) and reads the optimal primal and dual values. Every
call into :mod:`toptour.timing`, :mod:`toptour.path` (grids) and :mod:`toptour.topp.convex`
is in this module, so that porting to a redesigned inner API changes this file only.

What is used from today's API (for the integrator):

* ``TimingProblem(path, robot, limits, boundary_speed, knot_speed)`` and
  ``TimingProblem.discretize_on(grid, scheme)`` -> ``Discretization`` with the arrays
  ``interval, P, Q, lo, hi, names`` (rows ``lo <= P a_k + Q a_{k+1} <= hi``),
  ``bound_interval, bound_P, bound_Q, bound_hi`` (merged speed bounds, ``<= bound_hi``),
  ``fixed_index, fixed_value`` (prescribed ``a``), ``infeasible``, ``grid.ds``, ``n_intervals``;
  ``Discretization.timing.limits`` (``torque``, ``acceleration``) for the phase-1 limit scale.
* ``toptour.path.Grid(s, segment, knot_index)``.
* From ``toptour.topp.convex``: ``estimate_scale`` (sigma), ``_row_weight`` (row normalization),
  ``ScaledRows`` and the layout of ``scaled_rows`` (hi sides of the finite columns, then lo
  sides negated, then the merged bounds; a test checks that :func:`scaled` reproduces it),
  ``_ConePattern`` (the cone program's matrices, its row and variable layout: linear rows,
  then one 3-row SOC per free grid point for ``c_k <= sqrt(a_k)``, then one 3-row SOC per
  interval for ``d_k (c_k + c_{k+1}) >= 1``; variables ``a~`` (free), ``c`` (free), ``d``),
  ``_settings``, ``_STATUS``/``_status_name``, and ``solve_convex`` for the certified final
  result.
* From Clarabel: ``sol.x`` (primal) and ``sol.z`` (the duals of every cone row, in the row
  order above), ``sol.status``, ``sol.iterations``.

With an inner solver of its own that reports duals, the port needs, per solve: the optimal
value, the primal ``a`` (and the auxiliary ``c``, ``d``), the multiplier of every linear row
(in its scaled, normalized form together with the scale, or unscaled) and of the constant
parts of the objective cones (where prescribed ``a`` enter), so that :func:`interval_change`
can form ``dV = dq' x - z' (db - dA x)`` (the envelope theorem: the derivative of the optimal
value of a convex program with respect to its data, at fixed primal and dual optima).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import clarabel
import numpy as np

from .._util import lazy_module
from ..topp.discretization import Discretization
from ..topp.grid import Grid, grid_from_counts, make_grid
from ..topp.registry import solve_discretization
from ..topp.result import Parameterization
from ..topp.scaling import ScaledRows
from ..topp.scaling import row_weight as _row_weight
from ..topp.solvers.clarabel_ import _STATUS, _ConePattern, _settings, _status_name
from ..topp.timing import TimingProblem

sp = lazy_module("scipy.sparse")

_NO_BOUND = 1e29  # merged bound values at or above this stand for "no limit"
#: Clarabel's gap and feasibility tolerance for trust-region steps (a model, checked by a
#: true solve at the default 1e-8)
STEP_TOL = 1e-6


def timing_problem(problem, path, limits=None) -> TimingProblem:
    """The inner problem of ``path`` under ``problem``'s robot, limits (or ``limits``) and
    speeds."""
    return TimingProblem(path=path, robot=problem.robot,
                         limits=problem.limits if limits is None else limits,
                         boundary_speed=problem.boundary_speed, knot_speed=problem.knot_speed)


def tightened_limits(limits, margin: float):
    """``limits`` with every bound pulled in by the fraction ``margin``
    (:meth:`toptour.constraints.Constraint.tightened`)."""
    if margin == 0:
        return limits
    return dataclasses.replace(limits, constraints=tuple(c.tightened(margin)
                                                         for c in limits.constraints))


def grid_with_counts(knots, counts) -> Grid:
    """A grid with ``counts[i]`` uniform intervals on piece ``i`` (knots exact)."""
    return grid_from_counts(knots, counts)


def default_counts(knots, n_grid: int) -> np.ndarray:
    """Intervals per piece as the package's own grid gives them (``toptour.topp.make_grid``)."""
    return np.diff(make_grid(np.asarray(knots, dtype=float), n_grid).knot_index)


def discretize(timing: TimingProblem, grid: Grid, scheme: str) -> Discretization:
    return timing.discretize_on(grid, scheme)


# -- scaling held fixed ---------------------------------------------------------------------
@dataclass(frozen=True)
class Scale:
    """The convex solver's scaling of one discretization: ``sigma`` (1/s^2) and the divisor of
    every row side. The optimal value is invariant under both, so they are held fixed while
    a perturbed discretization is compared with the base one."""

    sigma: float
    w_hi: np.ndarray  # (E, R)
    w_lo: np.ndarray  # (E, R)
    w_b: np.ndarray  # (E1,)


def scale_of(disc: Discretization) -> Scale:
    sigma = disc.scale
    P, Q = disc.P * sigma, disc.Q * sigma
    return Scale(sigma=sigma, w_hi=_row_weight(P, Q, disc.hi), w_lo=_row_weight(P, Q, disc.lo),
                 w_b=_row_weight(disc.bound_P * sigma, disc.bound_Q * sigma, disc.bound_hi))


def _physical_limits(disc: Discretization):
    """Lower and upper physical limit of each row column (R,), for the phase-1 limit scale."""
    lim = disc.timing.limits
    lo, hi = [], []
    for name in disc.names:
        fam, _, rest = name.partition("[")
        j = int(rest.rstrip("]")) if rest else None
        pair = {"torque": lim.torque, "acceleration": lim.acceleration}.get(fam)
        if pair is None or j is None:
            raise NotImplementedError(f"phase 1: no physical limit known for row {name!r}")
        lo.append(pair[0][j])
        hi.append(pair[1][j])
    return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


def scaled(disc: Discretization, sc: Scale):
    """``ScaledRows`` of ``disc`` under the scaling ``sc`` (layout of ``convex.scaled_rows``),
    and each row's limit in the same units (the phase-1 ``lambda``: the row reads
    ``p a~_k + q a~_{k+1} <= rhs + (gamma - 1) lambda`` when every limit is scaled by gamma)."""
    sigma = sc.sigma
    P, Q = disc.P * sigma, disc.Q * sigma
    E, R = P.shape
    k = np.broadcast_to(disc.interval[:, None], (E, R))
    fin_hi = np.isfinite(disc.hi[0]) if R else np.zeros(0, bool)
    fin_lo = np.isfinite(disc.lo[0]) if R else np.zeros(0, bool)
    w_hi, w_lo = sc.w_hi, sc.w_lo
    try:
        phys_lo, phys_hi = _physical_limits(disc) if R else (np.zeros(0), np.zeros(0))
    except NotImplementedError:
        phys_lo = phys_hi = np.full(R, np.nan)
    lam_hi = np.broadcast_to(phys_hi, (E, R)) / w_hi
    lam_lo = -np.broadcast_to(phys_lo, (E, R)) / w_lo
    parts_k = [k[:, fin_hi].ravel(), k[:, fin_lo].ravel()]
    parts_p = [(P / w_hi)[:, fin_hi].ravel(), (-P / w_lo)[:, fin_lo].ravel()]
    parts_q = [(Q / w_hi)[:, fin_hi].ravel(), (-Q / w_lo)[:, fin_lo].ravel()]
    parts_r = [(disc.hi / w_hi)[:, fin_hi].ravel(), (-disc.lo / w_lo)[:, fin_lo].ravel()]
    parts_l = [lam_hi[:, fin_hi].ravel(), lam_lo[:, fin_lo].ravel()]
    if disc.bound_hi.size:
        wb = sc.w_b
        parts_k.append(disc.bound_interval)
        parts_p.append(disc.bound_P * sigma / wb)
        parts_q.append(disc.bound_Q * sigma / wb)
        rb = disc.bound_hi / wb
        parts_r.append(rb)
        parts_l.append(np.where(disc.bound_hi < _NO_BOUND, rb, 0.0))
    parts_w = [w_hi[:, fin_hi].ravel(), w_lo[:, fin_lo].ravel()]
    src = np.arange(E * R).reshape(E, R)
    parts_s = [src[:, fin_hi].ravel(), -src[:, fin_lo].ravel() - 1]
    if disc.bound_hi.size:
        parts_w.append(sc.w_b)
        parts_s.append(E * R + np.arange(disc.bound_hi.size))
    sr = ScaledRows(k=np.concatenate(parts_k), p=np.concatenate(parts_p),
                    q=np.concatenate(parts_q), rhs=np.concatenate(parts_r), sigma=sigma,
                    weight=np.concatenate(parts_w), source=np.concatenate(parts_s))
    return sr, np.concatenate(parts_l)


def _a_fixed(disc: Discretization, sigma: float) -> np.ndarray:
    a = np.zeros(disc.n_intervals + 1)
    a[disc.fixed_index] = disc.fixed_value / sigma
    return a


# -- solutions ------------------------------------------------------------------------------
@dataclass(eq=False)
class Solution:
    """One solve of the time program (``kind="time"``) or the phase-1 program.

    Attributes
    ----------
    status : str
        "optimal", "inaccurate", "infeasible" or "solver_error".
    value : float
        T (s) for the time program; the phase-1 value ``sum_i max(gamma_i, target)`` otherwise.
    a : array (N + 1,) or None
        sdot^2 (1/s^2) at the grid points.
    gamma : array (n_seg,) or None
        Phase 1: the smallest limit scale of every piece.
    """

    kind: str
    status: str
    value: float
    disc: Discretization
    scale: Scale
    sr: ScaledRows | None = None
    lam: np.ndarray | None = None
    x: np.ndarray | None = None
    z: np.ndarray | None = None
    a_full: np.ndarray | None = None  # a~ at every grid point (fixed ones included)
    a: np.ndarray | None = None
    gamma: np.ndarray | None = None
    d: np.ndarray | None = None  # time program: d_k on every interval
    iterations: int = 0
    solve_time: float = 0.0
    target: float = 1.0  # phase 1 only

    @property
    def ok(self) -> bool:
        return self.status in ("optimal", "inaccurate")


_patterns: OrderedDict = OrderedDict()


def _time_pattern(disc: Discretization, sr: ScaledRows) -> _ConePattern:
    """The cone pattern of a structure; unlike ``convex._pattern`` the key leaves out the grid
    values (a moving knot moves the grid but keeps the pattern)."""
    key = (disc.n_intervals, sr.k.tobytes(), disc.fixed_index.tobytes())
    pat = _patterns.get(key)
    if pat is None:
        pat = _ConePattern(disc.n_intervals, sr.k, disc.fixed_index)
        _patterns[key] = pat
        if len(_patterns) > 8:
            _patterns.popitem(last=False)
    else:
        _patterns.move_to_end(key)
    return pat


@dataclass(eq=False)
class _Program:
    """Cone data ``min 1/2 x'Px + q'x s.t. A x + s = b, s in cones`` of one program."""

    kind: str
    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    cones: list
    sr: ScaledRows
    lam: np.ndarray
    a_fix: np.ndarray  # (N + 1,) scaled prescribed a (0 where free)
    free: np.ndarray  # (N + 1,) bool
    d_rows: np.ndarray | None = None  # time: first row of each interval's objective cone
    n_seg: int = 0

    @property
    def nf(self) -> int:
        return int(self.free.sum())


def _time_program(disc: Discretization, sc: Scale) -> _Program:
    sr, lam = scaled(disc, sc)
    pat = _time_pattern(disc, sr)
    a_fix = _a_fixed(disc, sc.sigma)
    A, b, q = pat.matrices(sr, a_fix, disc.grid.ds)
    d_rows = sr.k.size + 3 * pat.nf + 3 * np.arange(disc.n_intervals)
    return _Program("time", pat.P, q, A, b, list(pat.cones), sr, lam, a_fix, pat.free.copy(),
                    d_rows=d_rows)


def _phase1_program(disc: Discretization, sc: Scale, target: float) -> _Program:
    """See :func:`solve_phase1`. Variables: a~ at the free grid points, gamma, t."""
    sr, lam = scaled(disc, sc)
    if np.isnan(lam).any():
        raise NotImplementedError("phase 1 needs the physical limit of every row")
    N = disc.n_intervals
    n_seg = int(disc.grid.segment[-1]) + 1
    a_fix = _a_fixed(disc, sc.sigma)
    free = np.ones(N + 1, bool)
    free[disc.fixed_index] = False
    var = np.full(N + 1, -1)
    nf = int(free.sum())
    var[free] = np.arange(nf)
    L = sr.k.size
    k = sr.k
    seg = disc.grid.segment[k]
    ig, it = nf, nf + n_seg
    n_var = nf + 2 * n_seg
    r = np.arange(L)
    rows = [r[free[k]], r[free[k + 1]], r]
    cols = [var[k[free[k]]], var[k[free[k + 1]] + 1], ig + seg]
    vals = [sr.p[free[k]], sr.q[free[k + 1]], -lam]
    b_lin = sr.rhs - lam - sr.p * a_fix[k] - sr.q * a_fix[k + 1]
    # -a~ <= 0, gamma - t <= 0, -t <= -target, -gamma <= 0
    r0 = L
    rows.append(r0 + np.arange(nf))
    cols.append(np.arange(nf))
    vals.append(-np.ones(nf))
    r0 += nf
    j = np.arange(n_seg)
    rows += [r0 + j, r0 + j]
    cols += [ig + j, it + j]
    vals += [np.ones(n_seg), -np.ones(n_seg)]
    r0 += n_seg
    rows += [r0 + j, r0 + n_seg + j]
    cols += [it + j, ig + j]
    vals += [-np.ones(n_seg), -np.ones(n_seg)]
    m = r0 + 2 * n_seg
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(m, n_var))
    b = np.concatenate([b_lin, np.zeros(nf), np.zeros(n_seg), np.full(n_seg, -target),
                        np.zeros(n_seg)])
    q = np.zeros(n_var)
    q[it:] = 1.0
    return _Program("phase1", sp.csc_matrix((n_var, n_var)), q, A, b,
                    [clarabel.NonnegativeConeT(m)], sr, lam, a_fix, free, n_seg=n_seg)


_solvers: OrderedDict = OrderedDict()
_solver_lock = threading.Lock()


def _clarabel(P, q, A, b, cones, signature=None, tol=None):
    """Solve with Clarabel's fast settings (``convex._settings``), retrying once carefully.

    With a ``signature`` (the cone sizes), a solver built earlier for the same sparsity is
    reused through a data update (no symbolic set-up); without equilibration a reused solver
    returns what a fresh one returns (see ``convex._settings``).
    """
    sol = None
    if signature is not None and _solver_lock.acquire(blocking=False):
        try:
            key = (signature, tol, A.shape, A.indptr.tobytes(), A.indices.tobytes(),
                   P.indptr.tobytes(), P.indices.tobytes())
            solver = _solvers.get(key)
            if solver is None:
                solver = clarabel.DefaultSolver(P, q, A, b, cones, _settings(tol, None))
                _solvers[key] = solver
                if len(_solvers) > 8:
                    _solvers.popitem(last=False)
            else:
                _solvers.move_to_end(key)
                if P.nnz:
                    solver.update(P=P.data, q=q, A=A.data, b=b)
                else:
                    solver.update(q=q, A=A.data, b=b)
            sol = solver.solve()
        finally:
            _solver_lock.release()
    if sol is None:
        sol = clarabel.DefaultSolver(P, q, A, b, cones, _settings(tol, None)).solve()
    raw = _status_name(sol.status)
    its = int(sol.iterations)
    if raw not in ("Solved", "PrimalInfeasible"):
        sol = clarabel.DefaultSolver(P, q, A, b, cones, _settings(tol, None, careful=True)).solve()
        raw = _status_name(sol.status)
        its += int(sol.iterations)
    return sol, _STATUS.get(raw, "solver_error"), its


def _finish(out: Solution, prog: _Program, sol, n_var: int):
    x = np.asarray(sol.x)[:n_var]
    out.x, out.z = x, np.asarray(sol.z)
    a = prog.a_fix.copy()
    a[prog.free] = x[:prog.nf]
    out.a_full = a
    out.a = np.maximum(a * out.scale.sigma, 0.0)
    nf = prog.nf
    if prog.kind == "time":
        out.d = x[2 * nf:]
        out.value = float(prog.q @ x) / np.sqrt(out.scale.sigma)
    else:
        out.gamma = x[nf:nf + prog.n_seg].copy()
        out.value = float(np.sum(x[nf + prog.n_seg:]))
    return out


def solve_time(disc: Discretization, scale: Scale | None = None) -> Solution:
    """The convex time program of ``disc`` with its primal and dual solution."""
    sc = scale_of(disc) if scale is None else scale
    if disc.infeasible:
        return Solution("time", "infeasible", float("inf"), disc, sc)
    t0 = time.perf_counter()
    prog = _time_program(disc, sc)
    sol, status, its = _clarabel(prog.P, prog.q, prog.A, prog.b, prog.cones,
                                 signature=("time", prog.sr.k.size, prog.nf))
    out = Solution("time", status, float("inf"), disc, sc, sr=prog.sr, lam=prog.lam,
                   iterations=its, solve_time=time.perf_counter() - t0)
    if out.ok:
        _finish(out, prog, sol, prog.q.size)
    return out


def solve_phase1(disc: Discretization, target: float, scale: Scale | None = None) -> Solution:
    """The phase-1 program: every limit scaled by a factor ``gamma_i`` per piece,

        minimize  sum_i max(gamma_i, target)
        s.t.      p a~_k + q a~_{k+1} <= rhs + (gamma_{piece(k)} - 1) lambda  (every row),
                  a~ >= 0, gamma >= 0, prescribed a fixed,

    an LP for a fixed path (value ``n_seg * target`` iff every piece is feasible with its
    limits scaled by ``target``). ``gamma_i`` of a piece whose limits are not the binding ones
    may be anything below ``target``.
    """
    sc = scale_of(disc) if scale is None else scale
    if disc.infeasible:
        return Solution("phase1", "infeasible", float("inf"), disc, sc)
    t0 = time.perf_counter()
    prog = _phase1_program(disc, sc, target)
    sol, status, its = _clarabel(prog.P, prog.q, prog.A, prog.b, prog.cones,
                                 signature=("phase1", prog.A.shape[0]))
    out = Solution("phase1", status, float("inf"), disc, sc, sr=prog.sr, lam=prog.lam,
                   iterations=its, solve_time=time.perf_counter() - t0)
    out.target = target
    if out.ok:
        _finish(out, prog, sol, prog.q.size)
    return out


def _row_values(sr: ScaledRows, lam, a_full, gamma_rows) -> np.ndarray:
    """``p a~_k + q a~_{k+1} - rhs - (gamma - 1) lambda`` of every linear row."""
    k = sr.k
    g = sr.p * a_full[k] + sr.q * a_full[k + 1] - sr.rhs
    if gamma_rows is not None:
        g = g - (gamma_rows - 1.0) * lam
    return g


@dataclass(frozen=True)
class DataChange:
    """Change of a program's data between ``sol.disc`` and a perturbed discretization, at the
    solution's fixed primal values (scaled units).

    Attributes
    ----------
    rows : (L,) change of every linear row's value ``p a~_k + q a~_{k+1} - rhs (- ...)``.
    w : (N,) time program: change of the constant part of each objective cone's
        ``c_k + c_{k+1}`` (the square roots of prescribed a~).
    ds : (N,) change of the interval lengths.
    """

    rows: np.ndarray
    w: np.ndarray
    ds: np.ndarray


def data_change(sol: Solution, disc_p: Discretization) -> DataChange:
    """The data change of ``disc_p`` against ``sol.disc`` (same structure required)."""
    N = sol.disc.n_intervals
    sr_p, lam_p = scaled(disc_p, sol.scale)
    sigma = sol.scale.sigma
    fixed = disc_p.fixed_index
    a_fix_p = _a_fixed(disc_p, sigma)
    a_p = sol.a_full.copy()
    a_p[fixed] = a_fix_p[fixed]
    g_rows = sol.gamma[sol.disc.grid.segment[sol.sr.k]] if sol.kind == "phase1" else None
    rows = _row_values(sr_p, lam_p, a_p, g_rows) - _row_values(sol.sr, sol.lam, sol.a_full,
                                                                g_rows)
    c0 = np.zeros(N + 1)
    c1 = np.zeros(N + 1)
    c0[fixed] = np.sqrt(_a_fixed(sol.disc, sigma)[fixed])
    c1[fixed] = np.sqrt(a_fix_p[fixed])
    w = (c1[:-1] + c1[1:]) - (c0[:-1] + c0[1:])
    return DataChange(rows=rows, w=w, ds=disc_p.grid.ds - sol.disc.grid.ds)


def value_change(sol: Solution, ch: DataChange) -> np.ndarray:
    """First-order change of the optimal value for a data change, split by grid interval
    (the envelope theorem; no re-solve).

    With the cone program ``min q'x s.t. A x + s = b, s in K`` and its optimum ``(x, z)``,
    ``dV = dq' x - z' (db - dA x)``: the change of the objective vector at the primal optimum
    plus the dual-weighted change of every constraint's slack at fixed ``x``. Each term
    belongs to one interval: a linear row to its ``k``, an objective cone and ``d_k`` to
    interval ``k``.

    Returns
    -------
    array (N,)
        s for the time program (T = V / sqrt(sigma)); the phase-1 value's unit otherwise.
    """
    N = sol.disc.n_intervals
    L = sol.sr.k.size
    contrib = np.bincount(sol.sr.k, weights=sol.z[:L] * ch.rows, minlength=N)
    if sol.kind == "time":
        nf = (sol.x.size - N) // 2
        base = L + 3 * nf + 3 * np.arange(N)
        contrib = contrib + 2.0 * ch.ds * sol.d - (sol.z[base] + sol.z[base + 1]) * ch.w
        contrib = contrib / np.sqrt(sol.scale.sigma)
    return contrib


def interval_change(sol: Solution, disc_p: Discretization) -> np.ndarray:
    """:func:`value_change` of ``disc_p`` against ``sol.disc``, per interval (N,)."""
    return value_change(sol, data_change(sol, disc_p))


@dataclass(frozen=True)
class Linearization:
    """How a program's data move with step variables ``xi`` (nxi,), to first order.

    Attributes
    ----------
    rows : sparse (L, nxi)
        d(row value)/d xi of every linear row (scaled units, at the solution's fixed a~).
    w : sparse (N, nxi)
        Time program: d(constant part of c_k + c_{k+1})/d xi.
    ds : sparse (N, nxi)
        d ds_k / d xi.
    """

    rows: sp.csc_matrix
    w: sp.csc_matrix
    ds: sp.csc_matrix


def solve_step(sol: Solution, lin: Linearization, radius: np.ndarray, prox: float = 0.0,
               margin: float = 0.0):
    """The trust-region subproblem: the program of ``sol.disc`` with its data linearized in
    the step ``xi`` (bilinear terms at the solution), ``|xi_j| <= radius_j``, plus
    ``prox / 2 |xi|^2`` in the objective, and (time program) every row tightened by
    ``margin`` times its limit (room for the second-order change the model leaves out, which
    matters where prescribed speeds leave ``a`` no freedom to absorb it).

    Returns
    -------
    xi : array (nxi,) or None
    predicted : float
        The linearized program's value at its optimum (T in s, or the phase-1 value), the
        proximal term excluded.
    status : str
    """
    sc = sol.scale
    prog = (_time_program(sol.disc, sc) if sol.kind == "time"
            else _phase1_program(sol.disc, sc, sol.target))
    nxi = lin.rows.shape[1]
    m, n0 = prog.A.shape
    L = prog.sr.k.size
    # the step's columns, assembled in COO with explicit zeros kept (a fixed sparsity lets
    # the solver be reused): linear rows get + rows(xi); time: the first two rows of every
    # objective cone get + w(xi) in b, i.e. - w(xi) in A
    R = lin.rows.tocoo()
    r_, c_, v_ = [R.row], [R.col], [R.data]
    if prog.kind == "time":
        W = lin.w.tocoo()
        r_ += [prog.d_rows[W.row], prog.d_rows[W.row] + 1]
        c_ += [W.col, W.col]
        v_ += [-W.data, -W.data]
        q_xi = 2.0 * (lin.ds.T @ sol.d)
    else:
        q_xi = np.zeros(nxi)
    A0 = prog.A.tocoo()
    j = np.arange(nxi)
    rows = np.concatenate([A0.row] + r_ + [m + j, m + nxi + j])
    cols = np.concatenate([A0.col] + [n0 + c for c in c_] + [n0 + j, n0 + j])
    vals = np.concatenate([A0.data] + v_ + [np.ones(nxi), -np.ones(nxi)])
    A = sp.csc_matrix((vals, (rows, cols)), shape=(m + 2 * nxi, n0 + nxi))
    b0 = prog.b.copy()
    if margin and prog.kind == "time":
        b0[:L] -= margin * np.where(np.isnan(prog.lam), 0.0, prog.lam)
    b = np.concatenate([b0, radius, radius])
    q = np.concatenate([prog.q, q_xi])
    n_all = n0 + nxi
    if prox > 0:
        P = sp.csc_matrix((np.full(nxi, float(prox)), (n0 + j, n0 + j)), shape=(n_all, n_all))
    else:
        P = sp.csc_matrix((n_all, n_all))
    cones = prog.cones + [clarabel.NonnegativeConeT(2 * nxi)]
    res, status, _ = _clarabel(P, q, A, b, cones, signature=(prog.kind + "-step", L, nxi),
                               tol=STEP_TOL)
    if status not in ("optimal", "inaccurate"):
        return None, float("inf"), status
    x = np.asarray(res.x)
    xi = x[n0:]
    pred = float(q @ x)
    if prog.kind == "time":
        pred /= np.sqrt(sc.sigma)
    else:
        pred = float(np.sum(x[prog.nf + prog.n_seg:n0]))
    return xi, pred, status


def dense_piece_ratios(res: Parameterization, n_dense: int = 16) -> np.ndarray:
    """Worst limit use on each piece (n_seg,) on the dense resampling of
    ``Parameterization.limit_ratios`` (``a`` linear in s and ``b`` constant per interval,
    ``n_dense`` points per interval, the path on the interval's own piece)."""
    grid = res.discretization.grid
    N = grid.n_intervals
    u = np.linspace(0.0, 1.0, max(int(n_dense), 2))
    k = np.repeat(np.arange(N), u.size)
    s = (grid.s[:-1, None] + grid.ds[:, None] * u[None, :]).ravel()
    a = np.maximum((res.a[:-1, None] + 2 * (res.b * grid.ds)[:, None] * u).ravel(), 0.0)
    rows = res.timing.rows_at(s, grid.segment[k])
    r = rows.ratios(a, res.b[k])
    per_point = r.max(axis=1) if r.shape[1] else np.zeros(s.size)
    n_seg = int(grid.segment[-1]) + 1
    out = np.zeros(n_seg)
    np.maximum.at(out, grid.segment[k], per_point)
    return out


def certified(disc: Discretization) -> Parameterization:
    """The package's own certified convex solve of ``disc`` (the result a user gets)."""
    return solve_discretization(disc, "convex")
