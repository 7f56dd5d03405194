"""Exact search over visiting orders by decomposition into path segments.

The decomposition. On the Hermite path (uniform knots) segment ``j`` joins the points at
positions ``j`` and ``j + 1`` with tangents from the points at ``j - 1`` and ``j + 2``
(one-sided at the ends), so it is fixed by four consecutive points of the order (three for
the first and the last segment). Reparametrized to ``sigma`` in [0, 1],
``q_j(sigma) = q(s_j + sigma h)``, its cubic depends on the points only, not on ``h``:
``q_j(0) = P_j``, ``q_j'(0) = (P_{j+1} - P_{j-1}) / 2`` (or ``P_1 - P_0`` at the start).

With every interior knot speed prescribed (the paper's 2 m/s), ``a`` is fixed at every knot,
and every constraint row of the schemes "hull", "endpoints", "midpoint" and "collocation"
lives on one interval and reads that interval's own segment, while T sums over intervals:
the discretized program separates into one small program per segment (the interval count
the full grid gives that segment, the two knot speeds as boundary speeds; tool speed does
not change under reparametrization). So T(L) is exactly a sum of 4-tuple segment times.
They are computed once (batched, in the process pool), and the best order follows from a
dynamic program over (visited set, last three points): a proof of optimality for the
discretized problem, within the inner solver's tolerance.

Rest to rest (knot speeds free), the same segment programs with *free* knot speeds are
relaxations of the segment's share of the full program, so their sum is a lower bound on
T(L). The dynamic program then gives, for every partial order, the exact minimum of the
bound over its completions, and a best-first (A*) enumeration pops complete orders in
increasing bound; each is evaluated with the full inner problem. Once the next bound is at
least the best T found, that T is proven optimal; a budget stops earlier with the gap.

With several configurations per point the points become (point, configuration) nodes and
the visited set is over points (a generalized TSP).
"""

from __future__ import annotations

import time

import numpy as np

from ...errors import ProblemError
from .bnb import branch_and_bound
from .dp import best_order, completion_table, dp_memory
from .segments import (
    FIRST,
    FREE,
    LAST,
    MID,
    SEPARABLE_SCHEMES,
    segment_classes,
    segment_coefficients,
    segment_items,
    segment_problem,
    segment_times,
    solve_segment,
)
from .tables import SegmentTables, build_tables


def check_exact(problem, inner, max_dp_bytes: float, n_nodes: int):
    """Refuse, with the reason, a problem the segment decomposition does not apply to."""
    if problem.path != "hermite":
        raise ProblemError(f"method='exact': needs the Hermite path (path='hermite'), whose "
                           f"segments depend on 4 consecutive points; got path={problem.path!r}")
    if not inner.entry.exact:
        raise ProblemError(f"method='exact': needs an inner method that returns the optimum "
                           f"of the discretized problem (e.g. 'convex'), got "
                           f"inner={inner.method!r}")
    scheme = inner.scheme
    if scheme not in SEPARABLE_SCHEMES:
        raise ProblemError(f"method='exact': scheme {scheme!r} couples neighbouring segments "
                           f"at knots; use one of {list(SEPARABLE_SCHEMES)}")
    need = dp_memory(problem.n_points, n_nodes)
    if need > max_dp_bytes:
        raise ProblemError(
            f"method='exact': the dynamic program over (visited set, last three) needs "
            f"{need / 2**20:.0f} MiB for {problem.n_points} points and {n_nodes} nodes, above "
            f"max_dp_bytes={max_dp_bytes:.3g}; use method='ga' or 'local'")


def exact_search(evaluator, budget, progress=None, gap_tol: float = 1e-6, batch: int = 16,
                 max_dp_bytes: float = 1.5e9) -> dict:
    """Proven-optimal order (prescribed knot speeds) or branch and bound (free knot speeds).

    Parameters
    ----------
    evaluator : toptour.tour.cache.Evaluator
    budget : toptour.tour.searchers.Budget
        Full-order evaluations and wall time (s) for the branch and bound.
    gap_tol : float
        The branch and bound stops, proven, when the least bound of the unevaluated orders
        is at least ``(1 - gap_tol)`` times the best T (the inner solver's tolerance is
        about 1e-8 relative).
    batch : int
        Complete orders evaluated together (in parallel) in the branch and bound.

    Returns
    -------
    dict
        ``tour``, ``best``, ``proven`` (bool), ``gap``, ``history``, ``extra``.
    """
    problem = evaluator.problem
    nodes = evaluator.nodes
    check_exact(problem, evaluator.inner, max_dp_bytes, nodes.n_nodes)
    free = problem.knot_speed is None
    t0 = time.perf_counter()
    tables = build_tables(evaluator, free_knots=free, progress=progress, budget=budget)
    t1 = time.perf_counter()
    if tables is None:  # the time limit ran out while the segment tables were solved
        return {"tour": None, "best": float("inf"), "proven": False, "gap": None,
                "history": [], "extra": {"segment_time": t1 - t0,
                                         "stopped": "time limit while solving segments"}}
    groups = nodes.point
    H = completion_table(tables, groups, budget=budget)
    if H is None:
        return {"tour": None, "best": float("inf"), "proven": False, "gap": None,
                "history": [], "extra": {"segment_time": t1 - t0,
                                         "stopped": "time limit in the dynamic program"}}
    bound, tour = best_order(tables, H, groups)
    t2 = time.perf_counter()
    extra = {"segment_solves": tables.n_solves, "segment_infeasible": tables.n_infeasible,
             "segment_reasons": tables.reasons, "segment_time": t1 - t0, "dp_time": t2 - t1,
             "knot_speeds": "free" if free else "prescribed"}
    history = [{"stage": "segments", "evaluations": evaluator.n_evaluations,
                "segment_solves": tables.n_solves, "best": float("inf"),
                "lower_bound": bound}]
    if not free:
        extra["dp_duration"] = bound
        if tour is None:
            extra["proof"] = "every order contains a segment that is infeasible"
            return {"tour": None, "best": float("inf"), "proven": True, "gap": 0.0,
                    "history": history, "extra": extra}
        T = float(evaluator.evaluate([tour])[0])
        history.append({"stage": "dp", "evaluations": evaluator.n_evaluations, "best": T,
                        "lower_bound": bound})
        extra["dp_vs_full_rel"] = abs(T - bound) / T if np.isfinite(T) else None
        return {"tour": tour, "best": T, "proven": True, "gap": 0.0, "lower_bound": bound,
                "history": history,
                "extra": extra}
    extra["root_lower_bound"] = bound
    extra["lower_bound_order"] = None if tour is None else list(tour)
    res = branch_and_bound(evaluator, tables, H, groups, progress, budget, gap_tol, batch)
    history += res.pop("history")
    extra.update(res.pop("extra"))
    return {**res, "history": history, "extra": extra}




__all__ = ["FIRST", "FREE", "LAST", "MID", "SEPARABLE_SCHEMES", "SegmentTables", "best_order",
           "build_tables", "check_exact", "completion_table", "dp_memory", "exact_search",
           "segment_classes", "segment_coefficients", "segment_items", "segment_problem",
           "segment_times", "solve_segment"]
