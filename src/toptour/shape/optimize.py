"""Path shape optimisation above the inner time-optimal program.

For one visiting order: a path family with variables x (:mod:`toptour.shape.families`) ->
path -> the inner convex program -> T(x) and its duals -> dT/dx by the envelope theorem
(:mod:`toptour.shape.gradient`) -> a step. Two step rules: the default trust region
(:func:`trust_region`: the inner program with its data linearized in the step, so the convex
solver itself picks the limits that become active) and a monotone L-BFGS on the dual
gradient (:func:`descend`). T is nonsmooth where the active set of the inner program
changes, so a step is accepted only when a true inner solve says the new path is feasible
(and the path stays within the joint position limits, proven by
:func:`~toptour.shape.families.position_violation`) and T decreased; every accepted iterate
is a valid trajectory and the result is never worse than the start.

If the start is infeasible (typical with prescribed knot speeds), a phase 1 first minimises
``sum_i max(gamma_i, target)`` over the shape, where ``gamma_i`` is the smallest factor by
which every limit on piece i must be scaled for a motion to exist (an LP for a fixed path,
with its own dual gradient), until every piece fits within ``target`` of its limits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .._util import lazy_module, plain
from .._validate import as_choice, as_permutation
from ..errors import ProblemError
from ..topp.result import Parameterization
from . import _inner
from .families import (
    DEFAULT_FAMILY,
    KNOT_PRESETS,
    Family,
    Theta,
    as_spec,
    build_path,
    fd_tangents,
    position_violation,
    preset_knots,
)
from .gradient import theta_gradient, vjp

sp = lazy_module("scipy.sparse")

METHODS = ("trust-region", "lbfgs")


@dataclass(eq=False)
class Trial:
    """One evaluation of the shape objective at variables ``x``."""

    x: np.ndarray
    theta: Theta
    sol: _inner.Solution | None
    value: float  # T (s) or the phase-1 value; inf when not usable
    reason: str = ""

    @property
    def ok(self) -> bool:
        return np.isfinite(self.value)


@dataclass
class Counters:
    solves: int = 0
    phase1_solves: int = 0
    gradients: int = 0
    discretizations: int = 0
    rejected_position: int = 0
    steps: int = 0


class ShapeObjective:
    """T(x) and dT/dx of one order's family on a grid with fixed intervals per piece.

    Parameters
    ----------
    problem : TraversalProblem
    points : array (n_c, n)
        Joint points in visiting order (rad).
    family : Family
    counts : int array (n_c - 1,)
        Grid intervals per piece (held fixed, so the discretized T depends on the geometry
        only and moves smoothly with the knots).
    scheme : str
    """

    def __init__(self, problem, points, family: Family, counts, scheme: str = "hull",
                 central: bool = False, margin: float = 0.0):
        self.problem = problem
        self.limits = _inner.tightened_limits(problem.limits, margin)
        self.points = points
        self.family = family
        self.counts = np.asarray(counts, dtype=int)
        self.scheme = scheme
        self.central = central
        self.lower = problem.robot.position_lower
        self.upper = problem.robot.position_upper
        self.count = Counters()

    def discretize(self, theta: Theta):
        path = self.family.path_of(theta)
        grid = _inner.grid_with_counts(theta.knots, self.counts)
        self.count.discretizations += 1
        return _inner.discretize(_inner.timing_problem(self.problem, path, self.limits), grid,
                                 self.scheme)

    def certify(self, trial: Trial):
        """The package's solve of ``trial``'s path on its grid under the problem's own limits
        (the optimisation may run with tightened ones)."""
        disc = trial.sol.disc if trial.sol is not None else self.discretize(trial.theta)
        if self.limits is not self.problem.limits:
            disc = _inner.discretize(_inner.timing_problem(self.problem, disc.timing.path),
                                     disc.grid, self.scheme)
        return _inner.certified(disc)

    def position_excess(self, theta: Theta) -> float:
        return position_violation(self.family.path_of(theta), self.lower, self.upper)

    def _prepare(self, x):
        x = np.asarray(x, dtype=float)
        theta = self.family.theta(x)
        if not np.all(np.isfinite(theta.flat())) or np.any(np.diff(theta.knots) <= 0):
            return x, theta, "degenerate parameters"
        if self.position_excess(theta) > 0:
            self.count.rejected_position += 1
            return x, theta, "joint position limit exceeded"
        return x, theta, ""

    def time(self, x) -> Trial:
        x, theta, why = self._prepare(x)
        if why:
            return Trial(x, theta, None, np.inf, why)
        sol = _inner.solve_time(self.discretize(theta))
        self.count.solves += 1
        return Trial(x, theta, sol, sol.value if sol.ok else np.inf,
                     "" if sol.ok else f"inner status {sol.status}")

    def phase1(self, x, target: float) -> Trial:
        x, theta, why = self._prepare(x)
        if why:
            return Trial(x, theta, None, np.inf, why)
        sol = _inner.solve_phase1(self.discretize(theta), target)
        self.count.phase1_solves += 1
        return Trial(x, theta, sol, sol.value if sol.ok else np.inf,
                     "" if sol.ok else f"phase-1 status {sol.status}")

    def gradient(self, trial: Trial) -> np.ndarray:
        """dT/dx (or d phase-1 value / dx) at an accepted trial, from its duals."""
        g_theta, _ = theta_gradient(self.family, trial.theta, trial.sol, self.discretize,
                                    central=self.central)
        self.count.gradients += 1
        return vjp(self.family, trial.x, g_theta)

    def linearize(self, trial: Trial):
        """The inner program's data as first-order functions of a step, and the step map.

        Where the family's free blocks are whole blocks of theta_s (free tangents), the step
        is taken in theta_s itself, in natural units per component (the smaller adjacent
        spacing for a knot, the tangent's size, the chord for a bubble), which keeps every
        column local (sparse); otherwise in x, through d theta_s / dx.

        Returns
        -------
        lin : Linearization
        step : callable xi -> Trial-ready variables x
        """
        g_theta, _, (lin, index, unit) = theta_gradient(
            self.family, trial.theta, trial.sol, self.discretize, central=self.central,
            linearize=True)
        self.count.gradients += 1
        fam = self.family
        if fam.theta_steps:
            flat0 = trial.theta.flat()
            knot = index < fam.n_c - 2  # knot steps stay below half the adjacent spacing
            cap = np.where(knot, 0.45, np.inf)

            def step(xi):
                flat = flat0.copy()
                flat[index] += unit * np.clip(xi, -cap, cap)
                return fam.x_of(fam.unflatten(flat))

            return lin, step, cap
        J = fam.jacobian(trial.x)[index] / unit[:, None]  # d xi_theta / dx
        Js = sp.csc_matrix(J)
        lin_x = _inner.Linearization(rows=(lin.rows @ Js).tocsc(), w=(lin.w @ Js).tocsc(),
                                     ds=(lin.ds @ Js).tocsc())
        x0 = trial.x
        return lin_x, (lambda xi: x0 + xi), np.full(x0.size, np.inf)


class _Budget:
    """A wall-clock deadline that keeps back the mean duration of the last iterations, so
    that the call (with its final certification) ends within ``time_limit``."""

    def __init__(self, time_limit, t0):
        self.deadline = None if time_limit is None else t0 + float(time_limit)
        self.reserve = 0.0
        self._last = time.perf_counter()

    def tick(self):
        """Mark the end of an iteration (updates the reserve)."""
        now = time.perf_counter()
        self.reserve = 0.5 * (self.reserve + (now - self._last)) if self.reserve else now - \
            self._last
        self._last = now

    def out(self) -> bool:
        return self.deadline is not None and time.perf_counter() + self.reserve > self.deadline


def _stop_reason(done, cur, its: int, max_iter: int, budget) -> str | None:
    """Why an optimiser loop stops before its next step ("done", "max_iter", "time_limit"),
    or None."""
    if done is not None and done(cur):
        return "done"
    if its >= max_iter:
        return "max_iter"
    if budget.out():
        return "time_limit"
    return None


def _two_loop(g, S, Y):
    q = g.copy()
    alpha = []
    for s, y in zip(reversed(S), reversed(Y), strict=True):
        a = (s @ q) / (y @ s)
        alpha.append(a)
        q -= a * y
    if S:
        q *= (S[-1] @ Y[-1]) / (Y[-1] @ Y[-1])
    for (s, y), a in zip(zip(S, Y, strict=True), reversed(alpha), strict=True):
        b = (y @ q) / (y @ s)
        q += (a - b) * s
    return q


def descend(fun, grad, start: Trial, *, max_iter: int, budget: _Budget, max_step: float,
            memory: int = 8, ftol: float = 1e-6, stall: int = 4, done=None, history=None):
    """Monotone limited-memory BFGS with backtracking on a nonsmooth, partly undefined
    objective: ``fun(x) -> Trial`` (``inf`` where the inner solve fails or a path limit is
    broken), ``grad(trial) -> array``. A trial is accepted only if finite and
    ``f <= f0 + 1e-4 t g'd``; an infeasible trial shrinks the step by 4, a finite one by
    quadratic interpolation; a failed line search drops the memory and retries along -g once.

    Stops after ``max_iter`` accepted steps, at the budget, when ``done(trial)`` holds, or
    when ``stall`` consecutive steps each improve by less than ``ftol`` (relative).

    Returns
    -------
    best : Trial
    iterations : int
    stop : str
        Why it stopped: "max_iter", "time_limit", "done", "converged" (relative change below
        ``ftol``), "no descent" (the line search failed along -g).
    """
    cur = start
    g = grad(cur)
    S, Y = [], []
    small = 0
    its = 0
    while True:
        reason = _stop_reason(done, cur, its, max_iter, budget)
        if reason:
            return cur, its, reason
        d = -_two_loop(g, S, Y)
        gd = float(g @ d)
        if not gd < 0:
            S, Y = [], []
            d, gd = -g, -float(g @ g)
        if gd == 0:
            return cur, its, "converged"
        dmax = float(np.max(np.abs(d)))
        t = min(1.0, max_step / dmax) if S else max_step / dmax
        new = None
        for _ in range(14):
            if budget.out():
                break
            trial = fun(cur.x + t * d)
            if trial.ok and trial.value <= cur.value + 1e-4 * t * gd:
                new = trial
                break
            if trial.ok:
                den = 2.0 * (trial.value - cur.value - gd * t)
                t_q = -gd * t * t / den if den > 0 else 0.5 * t
                t = float(np.clip(t_q, 0.1 * t, 0.5 * t))
            else:
                t *= 0.25
        if new is None:
            if budget.out():
                return cur, its, "time_limit"
            if S:
                S, Y = [], []
                continue
            return cur, its, "no descent"
        g_new = grad(new)
        s, y = new.x - cur.x, g_new - g
        if s @ y > 1e-12 * np.linalg.norm(s) * np.linalg.norm(y):
            S.append(s)
            Y.append(y)
            if len(S) > memory:
                S.pop(0)
                Y.pop(0)
        rel = (cur.value - new.value) / max(abs(cur.value), 1e-300)
        cur, g = new, g_new
        its += 1
        budget.tick()
        if history is not None:
            history.append(cur.value)
        small = small + 1 if rel < ftol else 0
        if small >= stall:
            return cur, its, "converged"


def trust_region(fun, obj: ShapeObjective, start: Trial, *, max_iter: int, budget: _Budget,
                 radius: float = 0.1, max_radius: float = 1.0, min_radius: float = 1e-4,
                 prox: float = 0.0, ftol: float = 1e-6, stall: int = 4, done=None,
                 history=None):
    """Sequential convex programming with a trust region (box ``|dx_j| <= radius``).

    Each step solves the inner program with its data linearized in the step (the rows'
    coefficients and bounds, the prescribed speeds and the grid, to first order at the
    current solution: the same data derivatives as the dual gradient), so the convex solver
    itself chooses which limits become active; the step is then checked by a true inner solve
    ``fun(x) -> Trial`` and accepted only if it is feasible and lowers the value. The radius
    grows after a step that did what the model predicted (ratio > 0.75 at the boundary) and
    shrinks otherwise; a rejected step reuses the linearization.

    Returns
    -------
    best : Trial
    iterations : int
    stop : str
        "max_iter", "time_limit", "done", "converged" (``stall`` steps in a row below
        ``ftol``) or "radius" (the trust region shrank below ``min_radius``).
    """
    cur = start
    its = 0
    small = 0
    lin = None
    kappa = 0.1  # margin = kappa radius^2: grows after infeasible trials
    while True:
        reason = _stop_reason(done, cur, its, max_iter, budget)
        if reason:
            return cur, its, reason
        if lin is None:
            lin, step, cap = obj.linearize(cur)
        margin = kappa * radius**2
        xi, pred, status = _inner.solve_step(cur.sol, lin, np.minimum(radius, cap), prox,
                                             margin=margin)
        obj.count.steps += 1
        if xi is None:
            if margin > 0:
                kappa *= 0.25
            radius *= 0.5
            if radius < min_radius:
                return cur, its, "radius"
            continue
        trial = fun(step(xi))
        predicted = cur.value - pred
        actual = cur.value - trial.value if trial.ok else -np.inf
        if trial.ok and actual > 0:
            ratio = actual / predicted if predicted > 0 else 0.0
            at_edge = np.max(np.abs(xi)) > 0.9 * radius
            if ratio > 0.75 and at_edge:
                radius = min(2.0 * radius, max_radius)
            elif ratio < 0.25:
                radius *= 0.5
            rel = actual / max(abs(cur.value), 1e-300)
            kappa = max(0.5 * kappa, 1e-3)
            cur = trial
            lin = None
            its += 1
            budget.tick()
            if history is not None:
                history.append(cur.value)
            small = small + 1 if rel < ftol else 0
            if small >= stall:
                return cur, its, "converged"
        else:
            if not trial.ok:
                kappa *= 4.0
            radius *= 0.5
            if radius < min_radius:
                return cur, its, "radius"


@dataclass
class ShapeReport:
    """What :func:`optimize_shape` did (in ``result.extra["shape"]``)."""

    family: str
    start_value: float
    value: float
    iterations: int
    phase1_iterations: int = 0
    refinements: int = 0
    gamma_start: float | None = None
    gamma: float | None = None
    counters: Counters = field(default_factory=Counters)
    wall_time: float = 0.0
    history: list = field(default_factory=list)
    x: np.ndarray | None = None
    grid_counts: list = field(default_factory=list)
    message: str = ""

    def as_dict(self) -> dict:
        """Plain python (JSON-ready: floats, ints, lists; inf where infeasible)."""
        return plain({"family": self.family, "start_T": self.start_value, "T": self.value,
                "iterations": self.iterations, "phase1_iterations": self.phase1_iterations,
                "refinements": self.refinements,
                "gamma_start": self.gamma_start, "gamma": self.gamma,
                "solves": self.counters.solves, "phase1_solves": self.counters.phase1_solves,
                "gradients": self.counters.gradients,
                "discretizations": self.counters.discretizations,
                "rejected_position": self.counters.rejected_position,
                "wall_time": self.wall_time, "history": list(self.history),
                "grid_counts": self.grid_counts, "message": self.message})


def _family_name(family) -> str:
    return family if isinstance(family, str) else repr(family)


def preset_path(points, shape: str):
    """The paper's Hermite path (eq. 5-7) on preset knots: "uniform" is the paper's path."""
    if shape == "paper":
        shape = "uniform"
    as_choice("shape", shape, KNOT_PRESETS + ("paper",))
    s = preset_knots(points, shape)
    return build_path(points, s, fd_tangents(points, s))


def objective(problem, order, family=DEFAULT_FAMILY, *, n_grid: int = 200,
              scheme: str = "hull", configs=None, init: str | None = None) -> ShapeObjective:
    """The shape objective of one order (T(x) and dT/dx), as :func:`optimize_shape` uses it.

    ``objective(...).time(x)`` solves the inner program at variables ``x`` (start:
    ``.family.x0``); ``.gradient(trial)`` is dT/dx from its duals.
    """
    idx = as_permutation("order", order, problem.n_points)
    points = problem.config_points(configs)[idx]
    fam = Family(points, as_spec(family, init))
    return ShapeObjective(problem, points, fam, _inner.default_counts(fam.knots0, n_grid),
                          scheme)


def optimize_shape(problem, order, *, family=DEFAULT_FAMILY, shape: str | None = None,
                   n_grid: int = 200, scheme: str = "hull", max_iter: int = 200,
                   time_limit: float | None = None, configs=None, init: str | None = None,
                   phase1: bool = True, target: float = 0.99, max_step: float = 0.25,
                   memory: int = 8, ftol: float = 1e-6, stall: int = 4,
                   central: bool = False, method: str = "trust-region",
                   radius: float = 0.1, dense_tol: float = 0.003,
                   max_refine: int = 2, margin: float = 1e-3) -> Parameterization:
    """Minimum traversal time of one order over the shape of the path through its points.

    Parameters
    ----------
    problem : TraversalProblem
    order : sequence of int
        A permutation of ``0 .. n_c - 1``.
    family : str or FamilySpec
        The shape freedom (:data:`toptour.shape.families.FAMILIES`): "quintic" (default:
        knots, every tangent vector and a degree-5 bubble per piece, i.e. a C1 quintic with
        free one-sided second derivatives), "cubic" (knots and tangents: the full G1
        piecewise cubic), "quintic-c2" (C2 quintic Hermite), "septic", ... or a
        :class:`~toptour.shape.families.FamilySpec`.
    shape : {"uniform", "chord", "centripetal", "paper"}, optional
        A preset shape instead of optimisation: the paper's Hermite path on these knots.
    n_grid : int
        Grid intervals N; intervals per piece are those of ``toptour.make_grid`` on the
        starting knots and stay fixed while the knots move.
    scheme : str
        Inner discretization scheme (default "hull").
    max_iter : int
        Accepted steps (phase 1 and phase 2 each).
    method : {"trust-region", "lbfgs"}
        Sequential convex programming with a trust region (default), or a monotone L-BFGS
        on the dual gradient.
    time_limit : float, optional
        Wall-clock budget (s) for the whole call.
    configs : sequence of int, optional
        Configuration per point (see :class:`~toptour.TraversalProblem`).
    init : {"uniform", "chord", "centripetal"}, optional
        Knots of the starting path (fd tangents); default the family's ("uniform": the
        paper's path).
    phase1 : bool
        When the start is infeasible, search for a feasible shape first.
    target : float
        Phase 1 stops once every piece is feasible with its limits scaled by ``target``.
    max_step : float
        Largest change of any (scaled) variable in one step.
    margin : float
        The optimisation runs with every limit tightened by this fraction and the result
        is certified with the true limits, so the shape keeps a little slack where the
        prescribed speeds leave ``a`` no freedom (without it an optimised path can sit so
        exactly on a limit at a knot that a finer re-discretization finds it infeasible).
    dense_tol, max_refine : float, int
        The result is checked on a dense resampling (``result.limit_ratios``); pieces whose
        limit use exceeds ``1 + dense_tol`` get twice the intervals and the optimisation
        continues from the same shape, up to ``max_refine`` times.

    Returns
    -------
    Parameterization
        The package's own convex solve on the best path found; the path is
        ``result.discretization.timing.path`` (a ``PiecewiseCubicPath``, or a
        ``PolynomialPath`` with the same interface; also ``result.path``),
        ``result.extra["shape"]`` the report (:class:`ShapeReport` as a dict),
        ``result.order`` the order. Infeasible:
        ``status == "infeasible"`` with phase 1's best limit scale in the message.
    """
    t0 = time.perf_counter()
    idx = as_permutation("order", order, problem.n_points)
    points = problem.config_points(configs)[idx]
    as_choice("scheme", scheme, ("hull", "endpoints", "interpolation", "collocation",
                                 "midpoint"))
    if isinstance(n_grid, bool) or not isinstance(n_grid, (int, np.integer)):
        raise ProblemError(f"n_grid: expected an integer, got {n_grid!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise ProblemError(f"max_iter: expected an integer >= 0, got {max_iter!r}")
    if time_limit is not None and not (float(time_limit) > 0):
        raise ProblemError(f"time_limit: must be > 0 seconds, got {time_limit!r}")
    if not 0 < float(target) <= 1:
        raise ProblemError(f"target: must lie in (0, 1], got {target!r}")
    if not 0 <= float(margin) < 1:
        raise ProblemError(f"margin: must lie in [0, 1), got {margin!r}")
    if not float(dense_tol) >= 0:
        raise ProblemError(f"dense_tol: must be >= 0, got {dense_tol!r}")
    if isinstance(max_refine, bool) or not isinstance(max_refine, (int, np.integer)) \
            or max_refine < 0:
        raise ProblemError(f"max_refine: expected an integer >= 0, got {max_refine!r}")
    extra_order = [int(i) for i in idx]
    if shape is not None:
        path = preset_path(points, shape)
        counts = _inner.default_counts(path.knots, n_grid)
        disc = _inner.discretize(_inner.timing_problem(problem, path),
                                 _inner.grid_with_counts(path.knots, counts), scheme)
        res = _inner.certified(disc)
        return replace(res, order=extra_order, configs=_configs(configs),
                       extra={**res.extra, "shape": {"family": None, "preset": shape}})

    spec = as_spec(family, init)
    fam = Family(points, spec)
    counts = _inner.default_counts(fam.knots0, n_grid)
    if np.any(counts < 2):
        raise ProblemError(f"n_grid: {n_grid} intervals leave a piece with fewer than 2 "
                           f"intervals; use n_grid >= {2 * fam.n_c}")
    obj = ShapeObjective(problem, points, fam, counts, scheme, central=central,
                         margin=margin)
    budget = _Budget(time_limit, t0)
    as_choice("method", method, METHODS)

    def run(fun, start, ftol, done=None, history=None):
        if method == "lbfgs":
            return descend(fun, obj.gradient, start, max_iter=max_iter, budget=budget,
                           max_step=max_step, memory=memory, ftol=ftol, stall=stall,
                           done=done, history=history)
        return trust_region(fun, obj, start, max_iter=max_iter, budget=budget, radius=radius,
                            max_radius=4 * max_step, ftol=ftol, stall=stall, done=done,
                            history=history)

    report = ShapeReport(family=_family_name(family), start_value=np.inf, value=np.inf,
                         iterations=0, counters=obj.count,
                         grid_counts=[int(c) for c in counts])
    x = fam.x0.copy()
    shrunk = 0
    while obj.position_excess(fam.theta(x)) > 0 and shrunk < 40:  # into the joint box
        x = fam.shrink(x, 0.8)
        shrunk += 1
    start = cur = obj.time(x)
    start_res = obj.certify(start)
    report.start_value = start_res.duration
    res = None
    stop1 = None
    for stage in range(max_refine + 1):
        if stage:
            cur = obj.time(x)
        if not cur.ok and cur.sol is not None and phase1:
            p1 = obj.phase1(x, target)
            if p1.ok:
                if report.gamma_start is None:
                    report.gamma_start = float(p1.sol.gamma.max())
                best1, its1, stop1 = run(lambda z: obj.phase1(z, target), p1, ftol=1e-9,
                                         done=lambda tr: float(tr.sol.gamma.max()) <= target)
                report.phase1_iterations += its1
                report.gamma = float(best1.sol.gamma.max())
                x = best1.x
                if report.gamma <= 1.0:
                    cur = obj.time(x)
        if not cur.ok:
            break
        report.history.append(cur.value)
        cur, its, stop = run(obj.time, cur, ftol=ftol, history=report.history)
        report.iterations += its
        x = cur.x
        res = obj.certify(cur)
        if not res.success:
            break
        worst = _inner.dense_piece_ratios(res)
        bad = worst > 1.0 + dense_tol
        if not bad.any() or budget.out() or stage == max_refine:
            break
        # the scheme's bound between grid points holds up to O(ds^3): a strongly shaped
        # piece needs more intervals; refine it and continue from the same shape
        counts = obj.counts.copy()
        counts[bad] *= 2
        obj.counts = counts
        report.refinements += 1
    if res is not None and res.success:
        report.message = {"converged": "converged (local optimum of the family)",
                          "radius": "converged (trust region collapsed)",
                          "no descent": "converged (no descent direction)",
                          "max_iter": "stopped at max_iter",
                          "time_limit": "stopped at time_limit"}.get(stop, stop)
        if start_res.success and res.duration > start_res.duration:  # never worse
            res = start_res
            cur = start
            report.message += "; the start was better after certification: returned it"
    else:
        if res is None:
            res = obj.certify(Trial(x, fam.theta(x), None, np.inf))
        why = cur.reason or "infeasible"
        if report.gamma is not None:
            why += (f"; phase 1 ({stop1}) reached a limit scale of {report.gamma:.6g} "
                    f"(needs <= 1)")
        report.message = f"no feasible shape found: {why}"
    report.value = res.duration
    report.x = cur.x
    report.grid_counts = [int(c) for c in np.diff(res.discretization.grid.knot_index)]
    report.wall_time = time.perf_counter() - t0
    message = res.message if res.success else f"{res.message}; shape: {report.message}"
    return replace(res, order=extra_order, configs=_configs(configs), message=message,
                   extra={**res.extra, "shape": report.as_dict()})


def _configs(configs):
    return None if configs is None else [int(k) for k in configs]
