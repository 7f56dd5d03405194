"""What every searcher shares: its registry entry, its options, its budget and its outcome.

A searcher is a function ``run(context, options) -> Outcome`` registered under a name with a
frozen options dataclass (scipy's ``method=`` / ``options=`` convention): the options are
validated per method before anything runs, so a misspelt or misplaced option is a clear error
naming it, and every searcher honours the common budget (``time_limit``, ``max_evaluations``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..._validate import as_int, as_optional_limit, make_options
from ...errors import ProblemError


@dataclass(frozen=True)
class BudgetOptions:
    """Options every searcher takes.

    Attributes
    ----------
    time_limit : float, optional
        Wall time (s) after which the searcher stops with the best found (checked between
        batches of evaluations, so it is honoured within about one batch).
    max_evaluations : int, optional
        Order evaluations (requests, cache hits and incremental move values included) after
        which it stops.
    """

    time_limit: float | None = None
    max_evaluations: int | None = None

    def __post_init__(self):
        as_optional_limit("time_limit", self.time_limit)
        if self.max_evaluations is not None:
            as_int("max_evaluations", self.max_evaluations, minimum=1)


#: the options every searcher takes
BUDGET_OPTIONS = ("time_limit", "max_evaluations")


class Budget:
    """The running budget of one search: wall time from its start, evaluations since."""

    def __init__(self, evaluator, time_limit: float | None = None,
                 max_evaluations: int | None = None):
        self.evaluator = evaluator
        self.time_limit = time_limit
        self.max_evaluations = max_evaluations
        self.t0 = time.perf_counter()
        self.start_evals = self._count()
        self.stopped_by: str | None = None

    def _count(self) -> int:
        return self.evaluator.n_evaluations + getattr(self.evaluator, "n_incremental", 0)

    def remaining(self) -> float:
        """Seconds left (inf without a time limit)."""
        if self.time_limit is None:
            return float("inf")
        return max(0.0, self.time_limit - self.elapsed())

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def time_up(self) -> bool:
        """True once the time limit is reached (work that is not order evaluations, such as
        segment tables, checks this)."""
        if self.time_limit is not None and self.elapsed() >= self.time_limit:
            self.stopped_by = "time_limit"
            return True
        return False

    def exhausted(self) -> bool:
        """True once the time or the evaluations are used up (and remembers which)."""
        if self.max_evaluations is not None and \
                self._count() - self.start_evals >= self.max_evaluations:
            self.stopped_by = "max_evaluations"
            return True
        if self.time_limit is not None and self.elapsed() >= self.time_limit:
            self.stopped_by = "time_limit"
            return True
        return False


@dataclass
class SearchContext:
    """What a searcher works with."""

    problem: object
    evaluator: object
    rng: np.random.Generator
    progress: object
    budget: Budget

    @property
    def nodes(self):
        return self.evaluator.nodes


@dataclass
class Outcome:
    """What a searcher returns.

    Attributes
    ----------
    tour : tuple of int or None
        The best node sequence found.
    best : float
        Its T (s), inf if none is feasible.
    proven : bool
        True when ``best`` is proven optimal (or proven infeasible when inf).
    gap : float or None
        Relative gap to a lower bound, when the searcher has one.
    lower_bound : float or None
        A lower bound on the optimal T (s), when the searcher has one.
    history : list of dict
    extra : dict
    """

    tour: tuple | None
    best: float
    proven: bool = False
    gap: float | None = None
    lower_bound: float | None = None
    history: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Searcher:
    """One registered searcher.

    Attributes
    ----------
    name : str
    run : callable
        ``(SearchContext, options) -> Outcome``.
    options : type
        A frozen dataclass deriving from :class:`BudgetOptions`.
    proves : bool
        Can prove optimality (for the discretized problem).
    description : str
    """

    name: str
    run: Callable
    options: type
    proves: bool = False
    description: str = ""

    def make_options(self, options: dict):
        return make_options(self.options, options, f"method {self.name!r}")


_SEARCHERS: dict[str, Searcher] = {}


def register(entry: Searcher) -> Searcher:
    if entry.name in _SEARCHERS:
        raise ValueError(f"searcher {entry.name!r} registered twice")
    _SEARCHERS[entry.name] = entry
    return entry


def get(method: str) -> Searcher:
    if not isinstance(method, str) or method not in _SEARCHERS:
        raise ProblemError(f"method: unknown value {method!r}; choose one of "
                           f"{sorted(_SEARCHERS)}")
    return _SEARCHERS[method]


def names() -> tuple[str, ...]:
    return tuple(_SEARCHERS)


__all__ = ["BUDGET_OPTIONS", "Budget", "BudgetOptions", "Outcome", "SearchContext", "Searcher",
           "get", "names", "register"]
