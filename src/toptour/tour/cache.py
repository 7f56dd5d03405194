"""Evaluated orders, cached; and when an order and its reverse take the same time.

Time reversal. Let ``q(s)`` be the path of order L and ``q_r(s) = q(1 - s)`` the path of the
reversed order (true for the Hermite path and the not-a-knot spline on uniform knots). A
motion ``s(t)`` along ``q`` run backwards, ``sigma(t) = 1 - s(T - t)``, moves along ``q_r`` with
joint velocity ``-qd`` and the *same* joint acceleration at mirrored times. Hence it respects
the same limits if

- the dynamics are even in the joint velocity, ``ID(q, -qd, qdd) = ID(q, qd, qdd)`` (true for
  any dynamics quadratic in qd; checked numerically), so torques are identical and torque
  limits need not be symmetric; joint acceleration limits need not be symmetric either;
- joint velocity limits are symmetric (they are, by construction) and the tool speed limit
  is a bound on a norm;
- the boundary speeds are equal and the knot speeds equal their own reverse;
- the discretization is mirror-symmetric: the grid (``make_grid`` with N not divisible by the
  number of segments is not) and the scheme (``"hull"``, ``"endpoints"`` and ``"midpoint"`` are;
  ``"interpolation"`` and ``"collocation"`` take the right-hand segment or the left end);
- the inner method returns the optimum of the discretized problem (``"convex"``; toppra's
  greedy pass is not optimal, so not exactly symmetric).

Then ``T(L) = T(reversed L)`` up to the solver's tolerance, and the cache keys an order and
its reverse together (:func:`reversal_symmetry` checks all of the above).
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import ProblemError, ToptourError
from ..path import make_grid, make_path
from .configs import NodeSet
from .parallel import EvalSettings, Executor, WorkerState

#: schemes whose rows map onto themselves under s -> 1 - s
MIRROR_SCHEMES = ("hull", "endpoints", "midpoint")
#: inner methods that return the optimum of the discretized problem
OPTIMAL_METHODS = ("convex",)


def _default_scheme(method: str, scheme: str | None) -> str:
    if scheme is not None:
        return scheme
    return "interpolation" if method == "toppra" else "hull"


def dynamics_even(problem, n_states: int = 16) -> bool:
    """Whether ``ID(q, -qd, qdd) == ID(q, qd, qdd)`` at random states near the points.

    Relative tolerance 1e-9; the probe states come from a fixed seed, so the answer is
    deterministic.
    """
    rng = np.random.default_rng(7)
    nodes = NodeSet.of(problem)
    lo, hi = nodes.q.min(axis=0), nodes.q.max(axis=0)
    q = lo + (hi - lo + 1.0) * rng.random((n_states, lo.size))
    qd = rng.normal(size=q.shape) * 3.0
    qdd = rng.normal(size=q.shape) * 3.0
    t1 = problem.robot.inverse_dynamics(q, qd, qdd)
    t2 = problem.robot.inverse_dynamics(q, -qd, qdd)
    return bool(np.allclose(t1, t2, rtol=1e-9, atol=1e-9 * (1.0 + np.abs(t1).max())))


def segment_symmetry(problem, scheme: str | None = None, method: str = "convex") -> bool:
    """Whether one path segment and its mirror image (speeds swapped) take the same time.

    The per-segment version of :func:`reversal_symmetry`: a segment's grid is uniform, so
    only the scheme, the inner method and the dynamics matter.
    """
    scheme = _default_scheme(method, scheme)
    return method in OPTIMAL_METHODS and scheme in MIRROR_SCHEMES and dynamics_even(problem)


def reversal_symmetry(problem, n_grid: int = 200, scheme: str | None = None,
                      method: str = "convex") -> tuple[bool, str]:
    """Whether ``T(L) == T(reversed L)`` holds for every order of ``problem``, and why (not).

    Returns
    -------
    (bool, str)
        The verdict and the reason (the first condition that fails, or a summary).
    """
    scheme = _default_scheme(method, scheme)
    if method not in OPTIMAL_METHODS:
        return False, (f"inner method {method!r} does not return the exact optimum of the "
                       f"discretized problem")
    if scheme not in MIRROR_SCHEMES:
        return False, f"scheme {scheme!r} is not mirror-symmetric (one-sided at knots)"
    b0, b1 = problem.boundary_speed
    if b0 != b1:
        return False, f"boundary speeds differ ({b0} and {b1} m/s)"
    n_c = problem.n_points
    if problem.knot_speed is not None:
        ks = np.broadcast_to(np.asarray(problem.knot_speed, dtype=float), (n_c - 2,))
        if not np.array_equal(ks, ks[::-1]):
            return False, "knot speeds are not a palindrome"
    grid = make_grid(np.linspace(0.0, 1.0, n_c), n_grid)
    counts = np.diff(grid.knot_index)
    if not np.array_equal(counts, counts[::-1]) or not np.allclose(
            grid.s + grid.s[::-1], 1.0, rtol=0, atol=1e-12):
        return False, (f"the grid of {n_grid} intervals over {n_c - 1} segments is not "
                       f"mirror-symmetric (intervals per segment {counts.tolist()})")
    rng = np.random.default_rng(20240611)  # a fixed probe: the verdict is deterministic
    nodes = NodeSet.of(problem)
    pts = nodes.q[list(nodes.random_tour(rng))]
    s = np.linspace(0.0, 1.0, 13)
    try:
        fwd = make_path(pts, kind=problem.path)(s)
        bwd = make_path(pts[::-1], kind=problem.path)(1.0 - s)
    except ProblemError as exc:
        return False, f"could not probe the path's reversal: {exc}"
    scale = 1.0 + np.abs(pts).max()
    if not np.allclose(fwd, bwd, rtol=0, atol=1e-9 * scale):
        return False, f"the {problem.path!r} path of a reversed order is not q(1 - s)"
    if not dynamics_even(problem):
        return False, "the robot's inverse dynamics are not even in the joint velocity"
    return True, (f"time-reversal symmetric: dynamics even in qd, equal boundary speeds, "
                  f"palindromic knot speeds, mirror-symmetric grid and scheme {scheme!r}")


def solve_tour(state: WorkerState, tour) -> tuple[float, str, str]:
    """Worker task: (duration, status, message) of one node sequence."""
    st = state.settings
    order, configs = state.nodes.split(tour)
    try:
        r = st.problem.evaluate(order, method=st.method, n_grid=st.n_grid, scheme=st.scheme,
                                configs=configs, **st.inner_options)
    except ToptourError as exc:  # e.g. two consecutive configurations coincide
        return float("inf"), "invalid", f"{type(exc).__name__}: {exc}"
    return float(r.duration), r.status, r.message


class Evaluator:
    """Evaluates tours (node sequences) with a cache, counting requests and failures.

    Parameters
    ----------
    problem : TraversalProblem
    executor : Executor
    symmetric : bool
        Key an order and its reverse together (see :func:`reversal_symmetry`).
    """

    def __init__(self, problem, executor: Executor, symmetric: bool, cache=None):
        self.problem = problem
        self.executor = executor
        self.nodes = executor.state.nodes
        self.settings = executor.state.settings
        self.symmetric = bool(symmetric)
        #: tour key -> (duration, status, message); any mapping (e.g. a persistent
        #: :class:`toptour.store.StoreCache`, so an interrupted search resumes)
        self.cache = {} if cache is None else cache
        self.n_evaluations = 0
        self.n_distinct = 0
        self.n_infeasible = 0
        self.reasons: dict[str, int] = {}
        self.best = float("inf")
        self.best_tour: tuple | None = None
        #: each improvement of the best: (evaluations so far, distinct solves so far, T)
        self.improvements: list[tuple[int, int, float]] = []
        self.solve_time = 0.0

    @property
    def n_points(self) -> int:
        return self.nodes.n_points

    @property
    def n_cache_hits(self) -> int:
        return self.n_evaluations - self.n_distinct

    def key(self, tour) -> tuple:
        t = tuple(int(i) for i in tour)
        if self.symmetric:
            r = t[::-1]
            return r if r < t else t
        return t

    def evaluate(self, tours) -> np.ndarray:
        """Durations (s, inf when infeasible) of ``tours``, shape (len(tours),)."""
        tours = [tuple(int(i) for i in t) for t in tours]
        keys = [self.key(t) for t in tours]
        new = list(dict.fromkeys(k for k in keys if k not in self.cache))
        if new:
            t0 = time.perf_counter()
            answers = self.executor.map(solve_tour, new)
            self.solve_time += time.perf_counter() - t0
            for k, ans in zip(new, answers, strict=True):
                self.cache[k] = ans
                if not np.isfinite(ans[0]):
                    self.n_infeasible += 1
                    self.reasons[ans[2]] = self.reasons.get(ans[2], 0) + 1
        base = self.n_evaluations
        self.n_distinct += len(new)
        self.n_evaluations += len(tours)
        out = np.array([self.cache[k][0] for k in keys], dtype=float)
        for i, (t, d) in enumerate(zip(tours, out, strict=True)):
            if d < self.best:
                self.best, self.best_tour = float(d), t
                self.improvements.append((base + i + 1, self.n_distinct, float(d)))
        return out

    def lookup(self, tour) -> tuple[float, str, str] | None:
        return self.cache.get(self.key(tour))


def inner_options(method: str, options: dict | None) -> dict:
    """The inner solver's options for a search (a copy). T is a pure function of the order
    whether or not the convex solver is reused (see ``solve_convex(reuse=...)``)."""
    return dict(options or {})


def make_evaluator(problem, n_grid: int = 200, scheme: str | None = None,
                   method: str = "convex", options: dict | None = None, workers=None,
                   symmetry="auto", mp_context: str | None = None,
                   cache=None) -> tuple[Evaluator, str]:
    """An :class:`Evaluator` with its executor, and the reversal-symmetry verdict's reason."""
    settings = EvalSettings(problem=problem, method=method, n_grid=n_grid, scheme=scheme,
                            options=tuple(sorted(inner_options(method, options).items())))
    state = WorkerState(settings=settings, nodes=NodeSet.of(problem))
    if symmetry == "auto":
        sym, why = reversal_symmetry(problem, n_grid=n_grid, scheme=scheme, method=method)
    elif symmetry is False:
        sym, why = False, "reversal symmetry not used (symmetry=False)"
    else:
        raise ProblemError(f"symmetry: expected 'auto' or False, got {symmetry!r}")
    return Evaluator(problem, Executor(state, workers, mp_context), sym, cache=cache), why
