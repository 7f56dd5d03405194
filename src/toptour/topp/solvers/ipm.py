"""A banded primal-dual interior-point solver for the convex inner program.

The program (the same as :mod:`toptour.topp.solvers.clarabel_` solves through Clarabel), in
the scaled units of :func:`toptour.topp.scaling.scaled_rows`: grid values ``a_k >= 0``
(k = 0..N), and

    minimize    T(a) = sum_k 2 ds_k / (sqrt(a_k) + sqrt(a_{k+1}))
    subject to  p_e a_{k_e} + q_e a_{k_e + 1} <= r_e      (rows e = 0..L-1)
                a_i = prescribed                         (i in fixed_index)

Every row couples one interval, and T is a sum of terms in (a_k, a_{k+1}), so the Newton
system reduced to ``a`` is tridiagonal: one iteration costs O(L + N).

Algorithm (:func:`solve_ipm`):

1. Prescribed values are substituted (no variable, no barrier sits at ``a = 0``: the term
   ``2 ds_0 / (0 + sqrt(a_1))`` is then smooth in the free ``a_1 > 0``).
2. Exact feasibility by interval propagation (toppra's controllable sets): backwards from
   ``k = N``, the set of ``a_k`` from which rows of intervals k..N-1 can be met is an interval,
   the projection of a 2-D polygon. An empty set proves infeasibility; the two bounds that
   contradict are traced back through the levels that produced them into a Farkas vector
   ``y >= 0`` with ``G^T y >= 0`` on the free ``a`` and ``r^T y < 0``, checked before
   "infeasible" is reported. The sets also give the scale of ``a``.
   In the same pass each interval's rows are reduced to those not implied by the others,
   ``a_k >= 0`` and ``a_{k+1}`` in the next set (a 2-D clipping test; the reduced polygon is
   used only if a point of it meets every row of the interval): 2400 -> ~830 rows for the
   paper example at N = 200, 8800 -> ~500 for the six-axis one.
3. Mehrotra predictor-corrector on the smooth program in ``x = a / scale`` with rows
   normalized: Newton on the exact (tridiagonal) Hessian of T, slacks for the rows and
   multipliers for ``x >= 0``; one LDL^T of the tridiagonal matrix per iteration. The loops
   are compiled with numba (:mod:`._ipm_kernels`).
4. "optimal" only when the IPM met ``tol`` on the relative primal and dual residuals and
   the relative gap ``(s.y + a.z) / T`` and the same residuals, recomputed from the returned
   ``a, y, z`` in the given units (every row, dropped ones too), are within ``10 tol``;
   within 1e-6 it is "inaccurate", else "solver_error" (the caller falls back to Clarabel).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ..._validate import as_int, as_optional_limit
from ...errors import ProblemError
from .. import _hull
from ..diagnose import explain_fixed, explain_static
from ..discretization import SCHEMES
from ..registry import InnerSolver, alias, get, register
from ..result import SolverStats, Status, make_result
from ..scaling import scaled_rows
from . import _ipm_kernels as _k

#: True when the kernels are compiled (numba installed); without numba they run as plain
#: Python (correct, ~100x slower): an integration should then prefer Clarabel
FAST = _k.HAVE_NUMBA

#: kernel status codes -> text
_KERNEL = {_k.IPM_OPTIMAL: "converged", _k.IPM_MAX_ITER: "iteration limit",
           _k.IPM_STALLED: "stalled", _k.IPM_NUMERICAL: "Newton matrix not positive definite"}

#: relative width below which an empty t-range is taken as rounding, not as infeasibility
_MARGIN = 1e-9


@dataclass(frozen=True, eq=False)
class Farkas:
    """Proof of infeasibility: a combination of rows that reads ``0 <= negative``.

    Attributes
    ----------
    y : array (L,)
        Nonnegative row weights (the rows as given). With the prescribed ``a`` substituted,
        ``sum_e y_e (p_e a_{k_e} + q_e a_{k_e+1}) >= 0`` for every ``a >= 0`` (the
        combination's coefficients on the free ``a``, ``G_free^T y``, are >= 0) while
        ``sum_e y_e (r_e - prescribed terms) = bound < 0``.
    bound : float
        ``sum_e y_e r'_e`` (units of the rows), negative.
    interval : int
        The interval at which the controllable set became empty (-1 for a row alone, or
        an interval between two prescribed rests).
    kind : str
        ``"farkas"`` (rows combined), ``"row"`` (one row with both ends prescribed), or
        ``"rest"`` (an interval whose both ends are prescribed at rest: no finite time).
    """

    y: np.ndarray
    bound: float
    interval: int
    kind: str = "farkas"


@dataclass(frozen=True, eq=False)
class IpmResult:
    """Result of :func:`solve_ipm`, in the units of the arrays given.

    Attributes
    ----------
    status : {"optimal", "inaccurate", "infeasible", "solver_error"}
    a : array (N + 1,) or None
        The grid values (prescribed ones exact); None when infeasible or on error.
    y : array (L,) or None
        Row multipliers, >= 0, for the rows as given: ``dT/dr_e = -y_e``.
    z : array (N + 1,) or None
        Multipliers of ``a >= 0`` (0 at prescribed points).
    objective : float
        ``T(a)`` (units of ds / sqrt(a)); ``inf`` without a solution.
    iterations : int
    primal_residual, dual_residual, gap : float
        ``max_e max(row_e(a) - r_e, 0) / (1 + max|r|)``; ``max_free |grad T + G^T y - z| /
        (1 + max_free |grad T|)``; ``(sum_e y_e |r_e - row_e(a)| + a.z) / T``.
    certificate : Farkas or None
        For "infeasible".
    scale : float
        The internal unit of ``a`` (geometric mean of the finite controllable-set maxima).
    message : str
    times : dict
        Seconds in "propagation" (with substitution and sorting), "reduce+setup" (row
        reduction, scaling, start), "ipm" (the iterations) and "total".
    """

    status: str
    a: np.ndarray | None
    y: np.ndarray | None
    z: np.ndarray | None
    objective: float
    iterations: int
    primal_residual: float
    dual_residual: float
    gap: float
    certificate: Farkas | None
    scale: float
    message: str
    times: dict


@dataclass(frozen=True, eq=False)
class CanonicalArrays:
    """The inner program of a :class:`~toptour.timing.Discretization` as plain arrays.

    ``ds`` (N,), rows ``k, p, q, r`` (L,) as :func:`~toptour.topp.scaling.scaled_rows` gives
    them (``a`` in units of ``sigma``), ``fixed_index`` (F,) and ``fixed_value`` (F,) in
    units of ``sigma`` as well. Physical time is ``T / sqrt(sigma)``, physical ``a`` is
    ``a * sigma``.
    """

    ds: np.ndarray
    k: np.ndarray
    p: np.ndarray
    q: np.ndarray
    r: np.ndarray
    fixed_index: np.ndarray
    fixed_value: np.ndarray
    sigma: float

    def args(self):
        """Positional arguments of :func:`solve_ipm`."""
        return (self.ds, self.k, self.p, self.q, self.r, self.fixed_index, self.fixed_value)


def canonical_arrays(disc) -> CanonicalArrays:
    """The one place that turns a Discretization into :func:`solve_ipm`'s arrays."""
    sr = scaled_rows(disc)
    return CanonicalArrays(ds=disc.grid.ds, k=sr.k, p=sr.p, q=sr.q, r=sr.rhs,
                           fixed_index=np.asarray(disc.fixed_index),
                           fixed_value=np.asarray(disc.fixed_value, dtype=float) / sr.sigma,
                           sigma=sr.sigma)


def _c_array(a, dtype):
    a = np.ascontiguousarray(a, dtype=dtype)
    return a if a.flags.writeable else a.copy()


def _fail(status, message, t0, certificate=None, iterations=0, scale=1.0, times=None):
    times = dict(times or {})
    times["total"] = time.perf_counter() - t0
    return IpmResult(status=status, a=None, y=None, z=None, objective=float("inf"),
                     iterations=iterations, primal_residual=float("nan"),
                     dual_residual=float("nan"), gap=float("nan"), certificate=certificate,
                     scale=scale, message=message, times=times)


def solve_ipm(ds, k, p, q, r, fixed_index, fixed_value, *, tol: float = 1e-9,
              max_iter: int = 80, warm_start=None, reduce: bool = True) -> IpmResult:
    """Solve the inner program (module docstring) by a banded interior-point method.

    Parameters
    ----------
    ds : array (N,)
        Grid interval lengths (> 0).
    k : int array (L,)
        Interval of each row, in 0..N-1.
    p, q, r : arrays (L,)
        Rows ``p_e a_{k_e} + q_e a_{k_e+1} <= r_e``, finite.
    fixed_index : int array (F,)
        Grid points with prescribed ``a``.
    fixed_value : array (F,)
        Their values (>= 0), same units as ``a``.
    tol : float
        Relative tolerance on the primal and dual residuals and on the gap (the gap bounds
        the error of T relative to the optimum: ``T - T* <= gap * T``).
    max_iter : int
    warm_start : IpmResult, optional
        A previous solution of a problem with the same ``k`` and ``fixed_index``: its
        ``a, y, z`` (floored at 1e-2 in internal units) start the IPM. Measured
        (``benchmarks/ipm.py --warm``): no fewer iterations across different visiting
        orders; about a third fewer when re-solving nearly the same data.
    reduce : bool
        Drop rows implied by the other rows of their interval, ``a >= 0`` and the
        controllable set of the interval's right end before the IPM (default). The feasible
        set is unchanged; dropped rows get ``y = 0`` and are still checked in the residuals.

    Returns
    -------
    IpmResult
    """
    t0 = time.perf_counter()
    # writable C arrays of one dtype each: a read-only array (the grid's ds is one) would
    # make numba compile a second version of every kernel
    ds = _c_array(ds, float)
    N = ds.size
    k = _c_array(k, np.int64)
    p = _c_array(p, float)
    q = _c_array(q, float)
    r = _c_array(r, float)
    L = k.size
    fixed_index = _c_array(fixed_index, np.int64)
    fixed_value = _c_array(fixed_value, float)
    if not (p.shape == q.shape == r.shape == (L,)):
        raise ValueError(f"k, p, q, r: shapes differ ({k.shape}, {p.shape}, {q.shape}, "
                         f"{r.shape})")
    if fixed_value.shape != fixed_index.shape:
        raise ValueError("fixed_index, fixed_value: same shape and values >= 0 required")
    bad = 1 if N < 1 else _k.input_error(ds, k, p, q, r, fixed_value)
    if bad:
        raise ValueError({1: f"ds: need N >= 1 positive intervals, got {ds}",
                          2: f"k: row intervals must lie in 0..{N - 1}",
                          3: "fixed_index, fixed_value: same shape and values >= 0 required",
                          4: "p, q, r, fixed_value: must be finite"}[bad])
    code, info, free, af, p2, q2, r2, order, ptr, ps, qs, rs = _k.prepare(
        ds, k, p, q, r, fixed_index, fixed_value, _MARGIN)
    clo = np.empty(N + 1)
    chi = np.empty(N + 1)
    keep = np.ones(ps.size, dtype=bool)
    if code == _k.CORE_IPM:
        info = _k.backward(ptr, ps, qs, rs, free, af, clo, chi, _MARGIN, bool(reduce), 1e-12,
                           keep)
        if info >= 0:
            code = _k.CORE_EMPTY
    t1 = time.perf_counter()
    times = {"propagation": t1 - t0}
    if code == _k.CORE_ROW:
        y = np.zeros(L)
        y[info] = 1.0
        return _fail("infeasible", f"infeasible: row {info} of interval {int(k[info])} fails "
                     f"at the prescribed values ({r2[info]:.3g} < 0)", t0,
                     Farkas(y=y, bound=float(r2[info]), interval=int(k[info]), kind="row"),
                     times=times)
    if code == _k.CORE_REST:
        return _fail("infeasible", f"infeasible: interval {info} has both ends prescribed at "
                     f"rest (no finite time)", t0,
                     Farkas(y=np.zeros(L), bound=-np.inf, interval=int(info), kind="rest"),
                     times=times)
    if code == _k.CORE_EMPTY:
        ys = np.zeros(order.size)
        _k.farkas(ptr, ps, qs, rs, free, clo, chi, info, _MARGIN, ys)
        y = np.zeros(L)
        y[order] = ys
        cert = _check_farkas(y, k, p2, q2, r2, free, info)
        if cert is not None:
            return _fail("infeasible", f"infeasible: no a_{info} can meet the rows of "
                         f"intervals {info}..{N - 1} (Farkas bound {cert.bound:.3g})",
                         t0, cert, times=times)
        return _fail("solver_error", f"propagation found interval {info} infeasible but "
                     f"its Farkas vector does not verify", t0, times=times)
    if reduce:
        ptr, ps, qs, rs, order = _k.compact(ptr, ps, qs, rs, order, keep)
    scale, wn, x, s, yv, zv = _k.setup(ptr, ps, qs, rs, free, af, chi, fixed_value)
    if warm_start is not None and warm_start.a is not None:
        _warm(warm_start, order, ptr, ps, qs, rs, free, wn, scale, x, s, yv, zv, L)
    t1b = time.perf_counter()
    times["reduce+setup"] = t1b - t1
    t1 = t1b
    hist = np.zeros((max_iter + 1, 4))
    st, it, _, _, _, _ = _k.ipm(ds, free, ptr, ps, qs, rs, x, s, yv, zv, float(tol),
                                int(max_iter), hist)
    t2 = time.perf_counter()
    times["ipm"] = t2 - t1
    a, ya, za = _k.finish(free, af, order, wn, scale, x, yv, zv, L)
    T, res_p, res_d, gap = _k.kkt(ds, free, k, p2, q2, r2, a, ya, za)
    worst = max(res_p, res_d, gap)
    if st == _k.IPM_OPTIMAL and worst <= 10 * tol:
        status, message = "optimal", "optimal"
    elif worst <= 1e-6 and np.isfinite(T):
        status = "inaccurate"
        message = (f"stopped at reduced accuracy ({_KERNEL[st]}; residuals {res_p:.1e}, "
                   f"{res_d:.1e}, gap {gap:.1e})")
    else:
        status = "solver_error"
        message = (f"solver error: {_KERNEL[st]} (residuals {res_p:.1e}, {res_d:.1e}, "
                   f"gap {gap:.1e})")
    times["total"] = time.perf_counter() - t0
    ok = status != "solver_error"
    return IpmResult(status=status, a=a if ok else None, y=ya if ok else None,
                     z=za if ok else None, objective=float(T) if ok else float("inf"),
                     iterations=int(it), primal_residual=float(res_p),
                     dual_residual=float(res_d), gap=float(gap), certificate=None,
                     scale=float(scale), message=message, times=times)


def _warm(prev, order, ptr, ps, qs, rs, free, wn, scale, x, s, y, z, L, floor=1e-2):
    """Start (in place, internal units) from a previous result of the same structure."""
    if prev.a.shape != x.shape or prev.y.shape != (L,):
        raise ValueError("warm_start: a result of a problem with another structure")
    x[free] = np.maximum(prev.a[free] / scale, floor)
    kk = np.repeat(np.arange(x.size - 1), np.diff(ptr))
    s[:] = np.maximum(rs - ps * x[kk] - qs * x[kk + 1], floor)
    y[:] = np.maximum(prev.y[order] * wn * np.sqrt(scale), floor)
    z[free] = np.maximum(prev.z[free] * scale**1.5, floor)


def _check_farkas(y, k, p2, q2, r2, free, k_fail) -> Farkas | None:
    """The Farkas vector if it proves infeasibility in floating point, else None.

    Requires ``y >= 0``, ``G_free^T y >= -1e-12 * (|G_free|^T y)`` componentwise and
    ``r'^T y < -1e-9 * (|r'|^T y)``.
    """
    if not np.all(y >= 0) or not np.any(y > 0):
        return None
    n1 = free.size
    g = np.bincount(k, p2 * y, minlength=n1) + np.bincount(k + 1, q2 * y, minlength=n1)
    ga = np.bincount(k, np.abs(p2) * y, minlength=n1) + np.bincount(
        k + 1, np.abs(q2) * y, minlength=n1)
    if np.any((g < -1e-12 * ga)[free]):
        return None
    bound = float(r2 @ y)
    if not bound < -1e-9 * float(np.abs(r2) @ y):
        return None
    return Farkas(y=y, bound=bound, interval=int(k_fail))


@dataclass(frozen=True)
class IpmOptions:
    """Options of the interior-point back end.

    Attributes
    ----------
    tol : float
        Relative KKT tolerance (primal, dual, gap) for "optimal" (default 1e-9).
    max_iter : int
        Interior-point iterations (default 80; 18-25 are typical).
    explain : bool
        Name the cause of an infeasibility (``explain_fixed``, ~0.5 ms at N = 200, more than
        the solve); False keeps the solver's own message (where the controllable set became
        empty).
    fallback : bool
        What the IPM cannot certify (anything but "optimal" or a proved "infeasible") is
        solved again by Clarabel; ``stats.extra["fallback"]`` says so.
    """

    tol: float = 1e-9
    max_iter: int = 80
    explain: bool = True
    fallback: bool = True

    def __post_init__(self):
        as_optional_limit("tol", self.tol)
        as_int("max_iter", self.max_iter, minimum=1)
        for name in ("explain", "fallback"):
            if not isinstance(getattr(self, name), bool):
                raise ProblemError(f"{name}: expected True or False, got "
                                   f"{getattr(self, name)!r}")


def solve_discretization(disc, options: IpmOptions = IpmOptions()):
    """Solve a :class:`~toptour.topp.discretization.Discretization` (uncertified); a
    :class:`Parameterization` with ``stats.solver == "ipm"``, the :class:`IpmResult` in
    ``extra["ipm"]`` and the row multipliers in ``extra["duals"]`` (of the scaled rows
    ``extra["rows"]``, as the Clarabel back end gives them). What the IPM cannot certify goes
    to Clarabel when ``options.fallback``."""
    t0 = time.perf_counter()
    if disc.infeasible:
        return make_result(disc, None, Status.INFEASIBLE, SolverStats(solver="ipm"), "convex",
                           disc.infeasible)
    ca = canonical_arrays(disc)
    t1 = time.perf_counter()
    try:
        res = solve_ipm(*ca.args(), tol=options.tol, max_iter=options.max_iter)
    except (ArithmeticError, ValueError) as exc:  # a numerical failure is a status
        res = _fail("solver_error", f"solver error: {type(exc).__name__}: {exc}", t1)
    t2 = time.perf_counter()
    if res.status not in ("optimal", "infeasible") and options.fallback:
        fall = get("clarabel").solve_discretization(disc, get("clarabel").make_options({}))
        extra = dict(fall.stats.extra, fallback=f"clarabel (ipm: {res.status}: {res.message})")
        return replace(fall, stats=replace(fall.stats, extra=extra))
    stats = SolverStats(solver="ipm", iterations=res.iterations, setup_time=t1 - t0,
                        solve_time=t2 - t1, total_time=t2 - t0,
                        extra={"sigma": ca.sigma,
                               "objective": res.objective / np.sqrt(ca.sigma)})
    a = None if res.a is None else res.a * ca.sigma
    message = "optimal" if res.status == "optimal" else res.message
    if res.status == "infeasible":
        message = (explain_fixed(disc) or explain_static(disc) or
                   f"infeasible: {res.message}") if options.explain else \
            f"infeasible: {res.message}"
    return make_result(disc, a, Status(res.status), stats, "convex", message,
                       extra={"backend": "ipm", "ipm": res, "duals": res.y})


#: the kernels :func:`warm_up` compiles (their callees are compiled and cached with them;
#: ``farkas``, for infeasible programs, is compiled where first needed)
_ENTRY_KERNELS = ("input_error", "prepare", "backward", "compact", "setup", "ipm", "finish", "kkt",
                  "solve_many")


def kernels_cached() -> bool:
    """Whether numba's on-disk cache holds compiled code of the current kernel source for
    every kernel Python calls (read from numba's cache index, whose entries are dropped when
    the source changes); False whenever that cannot be told."""
    try:
        return all(bool(getattr(mod, name)._cache._cache_file._load_index())
                   for mod, names in ((_k, _ENTRY_KERNELS), (_hull, _hull.ENTRY_KERNELS))
                   for name in names)
    except Exception:  # noqa: BLE001 - numba internals: any doubt means "compile"
        return False


def warm_up() -> None:
    """Compile the kernels on a two-interval problem unless numba's on-disk cache already
    holds them (:func:`kernels_cached`), so that worker processes started afterwards load
    them instead of compiling in parallel. With a warm cache it does nothing: each worker
    loads the kernels itself (~0.3 s, in parallel), and the main process does not spend that
    time first."""
    if kernels_cached():
        return
    ds = np.array([0.5, 0.5])
    k, p, q, r = np.array([0, 1]), np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.ones(2)
    fixed = np.array([0, 2])
    solve_ipm(ds, k, p, q, r, fixed, np.zeros(2))
    _hull.warm_up()  # the single program's assembly, scaling and certificate
    # the batched driver (toptour.topp.batch) on the same program
    _k.solve_many(ds, k, p[None], q[None], r[None], fixed, np.zeros((1, 2)), np.ones(1, bool),
                  1e-9, 80, _MARGIN, True, np.zeros((1, 3)), np.zeros(1, bool),
                  np.zeros(1, np.int64), np.zeros(1, np.int64))


ENTRY = register(InnerSolver(
    name="ipm", options=IpmOptions, schemes=SCHEMES, default_scheme="hull", exact=True,
    duals=True, knot_speeds=True, solve_discretization=solve_discretization,
    warm_up=warm_up if FAST else None,
    description="a banded primal-dual interior-point method for this program (Mehrotra; one "
                "tridiagonal solve per iteration; exact feasibility by controllable sets), "
                "Clarabel where it cannot certify"))
if FAST:  # the default exact solver once it is compiled code; plain Python is ~100x slower
    alias("convex", "ipm")
