"""Evaluated orders, cached, counted; the worker task that evaluates one order.

A searcher asks an :class:`Evaluator` for the traversal times of tours (node sequences); the
evaluator answers from its cache (keyed by an order or its reverse when that provably takes the
same time, :mod:`toptour.tour.symmetry`) or through the :class:`~toptour.parallel.Executor`, and
records every distinct solve, failure and improvement. Only a certified inner result counts as
feasible: anything else is +inf for the search, with its reason.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import ProblemError, ToptourError
from ..parallel import Executor
from ..topp.registry import InnerSettings
from ..topp.result import USABLE, Status
from .nodes import NodeSet
from .symmetry import reversal_symmetry


class Answer(NamedTuple):
    """What a worker returns for one tour: T (s; inf unless trusted), status, message."""

    duration: float
    status: Status
    message: str

    @classmethod
    def of(cls, result) -> Answer:
        """The answer of an inner result: its T only when the result is trusted."""
        trusted = result.status in USABLE
        return cls(float(result.duration) if trusted else float("inf"), Status(result.status),
                   result.message)


@dataclass(frozen=True, eq=False)
class WorkerState:
    """What every worker holds: the problem, the inner settings and the nodes."""

    problem: object
    inner: InnerSettings
    nodes: NodeSet

    def evaluate(self, tour):
        """The inner result of one node sequence."""
        order, configs = self.nodes.split(tour)
        inner = self.inner
        return self.problem.evaluate(order, method=inner.method, n_grid=inner.n_grid,
                                     scheme=inner.scheme, configs=configs,
                                     **inner.option_dict)


def solve_tour(state: WorkerState, tour) -> Answer:
    """Worker task: the :class:`Answer` for one node sequence."""
    try:
        return Answer.of(state.evaluate(tour))
    except ToptourError as exc:  # e.g. two consecutive configurations coincide
        return Answer(float("inf"), Status.INVALID, f"{type(exc).__name__}: {exc}")


def settled_answers(res) -> list[Answer | None]:
    """The :class:`Answer` of each program a :func:`toptour.topp.batch.solve_batch` result
    settled (optimal, or infeasible with its message), None for the others."""
    out: list = [None] * res.settled.size
    for j in np.flatnonzero(res.settled).tolist():
        msg = res.infeasible.get(j)
        out[j] = (Answer(float(res.duration[j]), Status.OPTIMAL, "optimal") if msg is None
                  else Answer(float("inf"), Status.INFEASIBLE, msg))
    return out


def solve_tours(state: WorkerState, tours) -> list[Answer]:
    """Worker task: the :class:`Answer` of each tour of a chunk, as :func:`solve_tour` gives it.

    Tours whose paths share their knots (the paper's uniform knots: all of them) are timed
    together by :func:`toptour.topp.batch.solve_batch`; what it does not settle, and every
    tour where the batch does not apply (another scheme or solver, path-only or third-order
    limits, a path of higher degree), goes through :func:`solve_tour`.
    """
    from ..topp import batch
    from ..topp.grid import make_grid, resolve_n_grid

    prob, inner = state.problem, state.inner
    out: list = [None] * len(tours)
    if (batch.unsupported(prob.limits, inner.scheme, inner.entry) is None
            and hasattr(prob, "timing")):
        groups: dict = {}
        for i, tour in enumerate(tours):
            try:
                timing = prob.timing(*state.nodes.split(tour))
            except ToptourError:
                continue  # solve_tour reports it
            if timing.path.coeffs.shape[1] == 4:
                groups.setdefault(timing.path.knots.tobytes(), []).append((i, timing))
        n_grid = resolve_n_grid(prob.n_points - 1, inner.n_grid)
        opts = inner.entry.make_options(inner.option_dict)
        for members in groups.values():
            first = members[0][1]
            grid = make_grid(first.path.knots, n_grid)
            paths = batch.CubicBatch(np.stack([t.path.coeffs for _, t in members]),
                                     first.path.knots)
            res = batch.solve_batch(prob.robot, prob.limits, paths, grid,
                                    first.prescribed_speeds(grid), opts)
            for (i, _), ans in zip(members, settled_answers(res), strict=True):
                out[i] = ans
    return [a if a is not None else solve_tour(state, t) for a, t in zip(out, tours,
                                                                         strict=True)]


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
        self.inner = executor.state.inner
        self.symmetric = bool(symmetric)
        #: tour key -> Answer (duration, status, message); any mapping (e.g. a persistent
        #: :class:`toptour.store.StoreCache`, so an interrupted search resumes)
        self.cache = {} if cache is None else cache
        self.n_evaluations = 0
        self.n_distinct = 0
        self.n_infeasible = 0
        #: tours valued incrementally (:mod:`toptour.tour.incremental`), not by a full solve
        self.n_incremental = 0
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
            answers = self.executor.map_chunks(solve_tours, new)
            self.solve_time += time.perf_counter() - t0
            for k, ans in zip(new, answers, strict=True):
                ans = Answer(*ans)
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

    def record(self, tour, answer: Answer) -> None:
        """Count and cache one evaluation solved elsewhere (e.g. with its profile, by
        :mod:`toptour.tour.incremental`), as :meth:`evaluate` would."""
        t = tuple(int(i) for i in tour)
        k = self.key(t)
        if k not in self.cache:
            self.cache[k] = answer
            self.n_distinct += 1
            if not np.isfinite(answer[0]):
                self.n_infeasible += 1
                self.reasons[answer[2]] = self.reasons.get(answer[2], 0) + 1
        self.n_evaluations += 1
        d = float(self.cache[k][0])
        if d < self.best:
            self.best, self.best_tour = d, t
            self.improvements.append((self.n_evaluations, self.n_distinct, d))

    def lookup(self, tour) -> tuple[float, str, str] | None:
        return self.cache.get(self.key(tour))


def make_evaluator(problem, inner: InnerSettings | None = None, *, n_grid: int = 200,
                   scheme: str | None = None, method: str = "convex",
                   options: dict | None = None, workers=None, symmetry="auto",
                   mp_context: str | None = None, cache=None,
                   scheduler: str | None = None) -> tuple[Evaluator, str]:
    """An :class:`Evaluator` with its executor, and the reversal-symmetry verdict's reason.

    ``inner`` (validated settings) or ``method``, ``n_grid``, ``scheme``, ``options``.
    """
    if inner is None:
        inner = InnerSettings.create(method, n_grid, scheme, **(options or {}))
    state = WorkerState(problem=problem, inner=inner, nodes=NodeSet.of(problem))
    if symmetry == "auto":
        sym, why = reversal_symmetry(problem, inner=inner)
    elif symmetry is False:
        sym, why = False, "reversal symmetry not used (symmetry=False)"
    else:
        raise ProblemError(f"symmetry: expected 'auto' or False, got {symmetry!r}")
    executor = Executor(state, workers, scheduler=scheduler, mp_context=mp_context)
    if executor.parallel and inner.entry.warm_up is not None:
        inner.entry.warm_up()  # compiled code: compiled (or loaded) here, once, not per worker
    return Evaluator(problem, executor, sym, cache=cache), why
