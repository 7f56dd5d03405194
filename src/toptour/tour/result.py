"""The result of a tour search, the same type for every searcher."""

from __future__ import annotations

from dataclasses import dataclass, field

from .._util import plain

#: what ``SearchResult.status`` can be
SEARCH_STATUSES = ("optimal", "feasible", "infeasible", "not_found")


@dataclass(frozen=True, eq=False)
class SearchResult:
    """Best visiting order found by :func:`toptour.search`, and how it was found.

    Attributes
    ----------
    order : list of int
        The visiting order, 0-based point indices.
    configs : list of int or None
        For a problem with ``configurations``: the chosen configuration (row of
        ``configurations[i]``) of each point ``i``, indexed by point; None otherwise.
    duration : float
        Traversal time T (s) of ``order``; ``inf`` if no feasible order was found.
    result : Parameterization or None
        The inner solution of the best order (re-solved in the calling process).
    status : {"optimal", "feasible", "infeasible", "not_found"}
        ``"optimal"``: proven optimal for the discretized problem (grid, scheme), within the
        inner solver's tolerance; ``"feasible"``: the best order found, not proven;
        ``"infeasible"``: proven that no order is feasible; ``"not_found"``: no feasible order
        was found (a heuristic, or a budget that ran out: not a proof).
    gap : float or None
        Relative optimality gap ``(T - lower bound) / T`` when the searcher has a lower bound
        (0 when proven), None otherwise.
    lower_bound : float or None
        A lower bound on the optimal T (s) for these points, when the searcher has one.
    history : list of dict
        Progress of the search, each with ``"generation"`` or ``"stage"``, ``"evaluations"``
        (requests so far) and ``"best"`` (best T so far, s).
    n_evaluations : int
        Order evaluations requested, including cache hits.
    n_distinct : int
        Inner solves of whole orders actually run.
    n_cache_hits : int
        Requests answered by the cache (``n_evaluations - n_distinct``).
    n_infeasible : int
        Distinct orders evaluated without a solution (infeasible, or a solver failure).
    infeasible_reasons : dict
        Message of the inner result -> number of distinct orders with that message.
    wall_time : float
        Wall-clock time of the search (s).
    method : str
    seed : int or None
        The integer seed, None if a Generator was passed.
    extra : dict
        Searcher-specific details (lower bounds, segment solves, symmetry, improvements).
    """

    order: list
    duration: float
    result: object
    status: str
    gap: float | None
    history: list
    n_evaluations: int
    n_distinct: int
    n_cache_hits: int
    n_infeasible: int
    infeasible_reasons: dict
    wall_time: float
    method: str
    seed: int | None
    configs: list | None = None
    lower_bound: float | None = None
    extra: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """True when a feasible order was found."""
        return self.status in ("optimal", "feasible")

    def to_dict(self) -> dict:
        """Plain JSON-able python (inf as None, the inner result as its summary)."""
        return plain({
            "order": list(self.order),
            "configs": None if self.configs is None else list(self.configs),
            "duration": float(self.duration),
            "status": self.status,
            "gap": self.gap,
            "lower_bound": self.lower_bound,
            "result": None if self.result is None else self.result.summary(),
            "history": self.history,
            "n_evaluations": self.n_evaluations,
            "n_distinct": self.n_distinct,
            "n_cache_hits": self.n_cache_hits,
            "n_infeasible": self.n_infeasible,
            "infeasible_reasons": dict(self.infeasible_reasons),
            "wall_time": self.wall_time,
            "method": self.method,
            "seed": self.seed,
            "extra": self.extra,
        })

    def __repr__(self) -> str:
        conf = "" if self.configs is None else f", configs={self.configs}"
        gap = "" if self.gap is None else f", gap={self.gap:.3g}"
        return (f"SearchResult(method={self.method!r}, status={self.status!r}, "
                f"duration={self.duration:.6g}, order={self.order}{conf}{gap}, "
                f"evaluations={self.n_evaluations} ({self.n_distinct} distinct), "
                f"wall_time={self.wall_time:.3g} s)")
