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

import dataclasses
import heapq
import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ProblemError, ToptourError
from ..path import PiecewiseCubicPath, make_grid
from ..timing import TimingProblem
from ..topp.convex import solve_convex
from .cache import segment_symmetry

#: schemes whose every row reads one interval's own segment (so the program separates)
SEPARABLE_SCHEMES = ("hull", "endpoints", "midpoint", "collocation")
FIRST, MID, LAST = 0, 1, 2
#: a free knot speed in a segment class
FREE = -1.0
_KIND_NAMES = {FIRST: "first", MID: "interior", LAST: "last"}


def segment_coefficients(kind: int, P: np.ndarray) -> np.ndarray:
    """Cubic coefficients in ``sigma`` of segments given by their defining points.

    Parameters
    ----------
    kind : {FIRST, MID, LAST}
    P : array (B, 3, n) for FIRST / LAST, (B, 4, n) for MID
        Joint points (rad): (x, y, z) for the first segment (x -> y, tangent at y from x, z),
        (w, x, y, z) for an interior one (x -> y), (x, y, z) for the last one (y -> z).

    Returns
    -------
    array (B, 4, n)
        ``q(sigma) = sum_j c[:, j] sigma^j``, ``sigma`` in [0, 1].
    """
    P = np.asarray(P, dtype=float)
    if kind == FIRST:
        P0, P1 = P[:, 0], P[:, 1]
        m0, m1 = P[:, 1] - P[:, 0], 0.5 * (P[:, 2] - P[:, 0])
    elif kind == MID:
        P0, P1 = P[:, 1], P[:, 2]
        m0, m1 = 0.5 * (P[:, 2] - P[:, 0]), 0.5 * (P[:, 3] - P[:, 1])
    else:
        P0, P1 = P[:, 1], P[:, 2]
        m0, m1 = 0.5 * (P[:, 2] - P[:, 0]), P[:, 2] - P[:, 1]
    return np.stack([P0, m0, -3 * P0 - 2 * m0 + 3 * P1 - m1, 2 * P0 + m0 - 2 * P1 + m1],
                    axis=1)


def segment_problem(problem, coeffs: np.ndarray, v0: float, v1: float) -> TimingProblem:
    """The inner problem of one segment: ``coeffs`` (4, n), tool speeds (m/s) at its ends.

    A free end (``FREE``) gets a placeholder 0 here; :func:`segment_discretization` drops it.
    """
    c = np.asarray(coeffs, dtype=float)
    pts = np.stack([c[0], c.sum(axis=0)])
    path = PiecewiseCubicPath(knots=np.array([0.0, 1.0]), points=pts, coeffs=c[None])
    return TimingProblem(path=path, robot=problem.robot, limits=problem.limits,
                         boundary_speed=(max(v0, 0.0), max(v1, 0.0)))


def segment_discretization(timing: TimingProblem, count: int, scheme: str, v0: float,
                           v1: float):
    """Discretization of a segment problem with the free ends (``FREE``) not prescribed."""
    disc = timing.discretize(count, scheme)
    keep = [i for i, v in enumerate((v0, v1)) if v != FREE]
    if len(keep) < 2:
        disc = dataclasses.replace(disc, fixed_index=disc.fixed_index[keep],
                                   fixed_value=disc.fixed_value[keep])
    return disc


def solve_segment(state, item) -> tuple[float, str, str]:
    """Worker task: (duration, status, message) of one segment ``(kind, nodes, count, v0, v1)``."""
    kind, tup, count, v0, v1 = item
    st = state.settings
    P = state.nodes.q[list(tup)][None]
    c = segment_coefficients(kind, P)[0]
    try:
        timing = segment_problem(st.problem, c, v0, v1)
        disc = segment_discretization(timing, count, st.scheme or "hull", v0, v1)
        r = solve_convex(disc, **st.inner_options)
    except ToptourError as exc:
        return float("inf"), "invalid", f"segment: {type(exc).__name__}: {exc}"
    return float(r.duration), r.status, r.message


def segment_items(problem, tour, n_grid: int, free_knots: bool) -> list[tuple]:
    """The segment programs ``(kind, nodes, count, v0, v1)`` of one tour (node sequence)."""
    t = [int(v) for v in tour]
    n = len(t)
    if n < 3:
        raise ProblemError(f"order: segment decomposition needs at least 3 points, got {n}")
    items = []
    for j, (kind, count, v0, v1) in enumerate(segment_classes(problem, n_grid, free_knots)):
        tup = t[0:3] if kind == FIRST else t[n - 3:] if kind == LAST else t[j - 1:j + 3]
        items.append((kind, tuple(tup), count, v0, v1))
    return items


def segment_times(problem, order, configs=None, n_grid: int = 200, scheme: str | None = None,
                  free_knots: bool = False, options: dict | None = None) -> np.ndarray:
    """Time (s) of each segment program of one order, shape (n_c - 1,); inf if infeasible.

    With prescribed knot speeds their sum is the order's T (the discretized program
    separates); with ``free_knots`` (or rest to rest) it is a lower bound on T.
    """
    from ..problem import check_order
    from .cache import inner_options
    from .configs import NodeSet
    from .parallel import EvalSettings, WorkerState

    nodes = NodeSet.of(problem)
    tour = nodes.tour(check_order(order, problem.n_points), configs)
    opts = inner_options("convex", options)
    state = WorkerState(EvalSettings(problem=problem, n_grid=n_grid, scheme=scheme,
                                     options=tuple(sorted(opts.items()))), nodes)
    free = free_knots or problem.knot_speed is None
    items = segment_items(problem, tour, n_grid, free)
    return np.array([solve_segment(state, it)[0] for it in items])


@dataclass
class SegmentTables:
    """Segment times of every tuple of nodes, by segment position.

    Attributes
    ----------
    first, last : arrays (M, M, M)
        Time (s) of the first segment given (x, y, z) and of the last given (x, y, z); inf
        when infeasible or when two nodes share a point.
    mid : list of arrays (M, M, M, M)
        ``mid[j - 1][w, x, y, z]``: time of interior segment ``j`` (1 <= j <= n - 3).
    lower_bound : bool
        True when knot speeds are free (each entry is a lower bound on the segment's share).
    """

    first: np.ndarray
    mid: list
    last: np.ndarray
    lower_bound: bool
    n_solves: int = 0
    n_infeasible: int = 0
    reasons: dict = field(default_factory=dict)
    solve_time: float = 0.0

    def order_time(self, tour) -> float:
        """Sum of the segment times along a tour (node sequence), s."""
        t = list(tour)
        n = len(t)
        total = self.first[t[0], t[1], t[2]] + self.last[t[-3], t[-2], t[-1]]
        for j in range(1, n - 2):
            total += self.mid[j - 1][t[j - 1], t[j], t[j + 1], t[j + 2]]
        return float(total)


def segment_classes(problem, n_grid: int, free_knots: bool) -> list[tuple]:
    """Per segment j: (kind, interval count, speed at its start, speed at its end)."""
    n = problem.n_points
    counts = np.diff(make_grid(np.linspace(0.0, 1.0, n), n_grid).knot_index)
    knots = [float(problem.boundary_speed[0])]
    if problem.knot_speed is None or free_knots:
        knots += [FREE] * (n - 2)
    else:
        knots += np.broadcast_to(np.asarray(problem.knot_speed, float), (n - 2,)).tolist()
    knots.append(float(problem.boundary_speed[1]))
    out = []
    for j in range(n - 1):
        kind = FIRST if j == 0 else LAST if j == n - 2 else MID
        out.append((kind, int(counts[j]), knots[j], knots[j + 1]))
    return out


def _mirror(cls: tuple) -> tuple:
    kind, count, v0, v1 = cls
    return ({FIRST: LAST, MID: MID, LAST: FIRST}[kind], count, v1, v0)


def _tuples(groups: np.ndarray, k: int) -> np.ndarray:
    """Every k-tuple of nodes with pairwise different groups, shape (B, k)."""
    M = groups.size
    idx = np.indices((M,) * k).reshape(k, -1).T
    g = groups[idx]
    ok = np.ones(idx.shape[0], bool)
    for a in range(k):
        for b in range(a + 1, k):
            ok &= g[:, a] != g[:, b]
    return idx[ok]


def build_tables(evaluator, free_knots: bool, progress=None) -> SegmentTables:
    """Solve every segment program the orders of the evaluator's problem can need.

    With segment mirror symmetry (:func:`~toptour.tour.cache.segment_symmetry`), a segment
    and its mirror image with swapped speeds are solved once.
    """
    problem = evaluator.problem
    st = evaluator.settings
    nodes = evaluator.nodes
    M = nodes.n_nodes
    groups = nodes.point
    classes = segment_classes(problem, st.n_grid, free_knots)
    sym = segment_symmetry(problem, st.scheme, st.method)
    rep = {c: (min(c, _mirror(c)) if sym else c) for c in classes}
    todo = sorted(set(rep.values()))
    items, spans = [], {}
    for c in todo:
        kind, count, v0, v1 = c
        tup = _tuples(groups, 4 if kind == MID else 3)
        if sym and _mirror(c) == c:  # a self-mirror interior class: half the tuples
            tup = tup[tup[:, 0] < tup[:, -1]]
        spans[c] = (len(items), tup)
        items.extend((kind, tuple(int(i) for i in t), count, v0, v1) for t in tup)
    if progress is not None:
        progress.stage("segment solves", total=len(items), unit="seg")
    done = [0]

    def tick(n_done):
        if progress is not None:
            progress.update(n_done - done[0])
        done[0] = n_done

    t0 = time.perf_counter()
    answers = evaluator.executor.map(solve_segment, items, chunks_per_worker=16, on_chunk=tick)
    solve_time = time.perf_counter() - t0
    reasons: dict[str, int] = {}
    n_inf = 0
    tables = {}
    for c in todo:
        start, tup = spans[c]
        ans = answers[start:start + len(tup)]
        d = np.array([a[0] for a in ans], dtype=float)
        for a in ans:
            if not np.isfinite(a[0]):
                n_inf += 1
                reasons[a[2]] = reasons.get(a[2], 0) + 1
        k = tup.shape[1]
        arr = np.full((M,) * k, np.inf)
        arr[tuple(tup.T)] = d
        if sym and _mirror(c) == c:
            arr = np.minimum(arr, arr.transpose(tuple(range(k))[::-1]))
        tables[c] = arr

    def table(c):
        r = rep[c]
        if r == c:
            return tables[r]
        k = tables[r].ndim
        return tables[r].transpose(tuple(range(k))[::-1])

    first = table(classes[0])
    last = table(classes[-1])
    mid = [table(c) for c in classes[1:-1]]
    return SegmentTables(first=first, mid=mid, last=last, lower_bound=free_knots,
                         n_solves=len(items), n_infeasible=n_inf, reasons=reasons,
                         solve_time=solve_time)


def dp_memory(n_points: int, n_nodes: int) -> int:
    """Bytes of the completion table (2^n, M, M, M) in float64."""
    return (1 << n_points) * n_nodes**3 * 8


def completion_table(tables: SegmentTables, groups: np.ndarray) -> np.ndarray:
    """``H[S, x, y, z]``: least sum of the remaining segments from a partial order.

    The partial order has visited the points in bitmask ``S`` and ends with nodes
    ``x, y, z``; its segments up to the one ending at ``y`` are counted, so ``H`` adds the
    segment from ``y`` to ``z`` and everything after it. Shape (2^n, M, M, M); entries for
    states that cannot occur are meaningless.
    """
    M = groups.size
    n = int(groups.max()) + 1
    gbit = (1 << groups).astype(np.int64)
    full = (1 << n) - 1
    H = np.full((1 << n, M, M, M), np.inf)
    H[full] = tables.last
    masks = np.arange(1 << n, dtype=np.int64)
    pop = np.array([bin(m).count("1") for m in range(1 << n)])
    for k in range(n - 1, 2, -1):  # sets of k points; the next point goes to position k
        seg = tables.mid[k - 3]  # interior segment j = k - 2
        S_all = masks[pop == k]
        acc = np.full((S_all.size, M, M, M), np.inf)
        for w in range(M):
            sel = (S_all & gbit[w]) == 0
            if not sel.any():
                continue
            T = S_all[sel] | gbit[w]
            cand = seg[None, :, :, :, w] + H[T, :, :, w][:, None, :, :]
            acc[sel] = np.minimum(acc[sel], cand)
        H[S_all] = acc
    return H


def _initial(tables: SegmentTables, H: np.ndarray, groups: np.ndarray):
    """Every valid first three nodes with the bound of their best completion."""
    tri = _tuples(groups, 3)
    gbit = (1 << groups).astype(np.int64)
    S = gbit[tri[:, 0]] | gbit[tri[:, 1]] | gbit[tri[:, 2]]
    g = tables.first[tri[:, 0], tri[:, 1], tri[:, 2]]
    f = g + H[S, tri[:, 0], tri[:, 1], tri[:, 2]]
    return tri, S, g, f


def best_order(tables: SegmentTables, H: np.ndarray, groups: np.ndarray):
    """The tour minimizing the segment sum, and that sum (inf, None if none is finite)."""
    tri, S, _, f = _initial(tables, H, groups)
    if tri.size == 0 or not np.isfinite(f).any():
        return float("inf"), None
    i = int(np.argmin(f))
    tour = [int(v) for v in tri[i]]
    mask = int(S[i])
    n = int(groups.max()) + 1
    gbit = (1 << groups).astype(np.int64)
    M = groups.size
    for k in range(3, n):
        x, y, z = tour[-3:]
        nxt = mask | gbit
        cand = tables.mid[k - 3][x, y, z, :] + H[nxt, y, z, np.arange(M)]
        cand[(mask & gbit) != 0] = np.inf
        w = int(np.argmin(cand))
        tour.append(w)
        mask |= int(gbit[w])
    return float(f[i]), tuple(tour)


def _check_exact(problem, settings, max_dp_bytes: float, n_nodes: int):
    if problem.path != "hermite":
        raise ProblemError(f"method='exact': needs the Hermite path (path='hermite'), whose "
                           f"segments depend on 4 consecutive points; got path={problem.path!r}")
    if settings.method != "convex":
        raise ProblemError(f"method='exact': needs the convex inner method (the optimum of "
                           f"the discretized problem), got inner={settings.method!r}")
    scheme = settings.scheme or "hull"
    if scheme not in SEPARABLE_SCHEMES:
        raise ProblemError(f"method='exact': scheme {scheme!r} couples neighbouring segments "
                           f"at knots; use one of {list(SEPARABLE_SCHEMES)}")
    need = dp_memory(problem.n_points, n_nodes)
    if need > max_dp_bytes:
        raise ProblemError(
            f"method='exact': the dynamic program over (visited set, last three) needs "
            f"{need / 2**20:.0f} MiB for {problem.n_points} points and {n_nodes} nodes, above "
            f"max_dp_bytes={max_dp_bytes:.3g}; use method='ga' or 'local'")


def exact_search(evaluator, progress=None, max_evaluations: int | None = None,
                 time_limit: float | None = None, gap_tol: float = 1e-6, batch: int = 16,
                 max_dp_bytes: float = 1.5e9) -> dict:
    """Proven-optimal order (prescribed knot speeds) or branch and bound (free knot speeds).

    Parameters
    ----------
    evaluator : toptour.tour.cache.Evaluator
    max_evaluations, time_limit : optional
        Budget of full-order evaluations and wall time (s) for the branch and bound.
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
    _check_exact(problem, evaluator.settings, max_dp_bytes, nodes.n_nodes)
    free = problem.knot_speed is None
    t0 = time.perf_counter()
    tables = build_tables(evaluator, free_knots=free, progress=progress)
    t1 = time.perf_counter()
    groups = nodes.point
    H = completion_table(tables, groups)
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
        return {"tour": tour, "best": T, "proven": True, "gap": 0.0, "history": history,
                "extra": extra}
    extra["root_lower_bound"] = bound
    extra["lower_bound_order"] = None if tour is None else list(tour)
    res = _branch_and_bound(evaluator, tables, H, groups, progress, max_evaluations,
                            time_limit, gap_tol, batch)
    history += res.pop("history")
    extra.update(res.pop("extra"))
    return {**res, "history": history, "extra": extra}


def _branch_and_bound(evaluator, tables, H, groups, progress, max_evaluations, time_limit,
                      gap_tol, batch):
    t0 = time.perf_counter()
    M = groups.size
    n = int(groups.max()) + 1
    gbit = (1 << groups).astype(np.int64)
    counter = itertools.count()
    heap = []
    tri, S, g, f = _initial(tables, H, groups)
    for i in np.flatnonzero(np.isfinite(f)):
        heap.append((float(f[i]), next(counter), float(g[i]), tuple(int(v) for v in tri[i]),
                     int(S[i])))
    heapq.heapify(heap)
    start_evals = evaluator.n_evaluations
    UB, best_tour = float("inf"), None
    pending: list = []
    history = []
    expanded = 0
    popped_orders = 0
    if progress is not None:
        progress.stage("branch and bound", unit="order")

    def over_budget():
        if max_evaluations is not None and \
                evaluator.n_evaluations - start_evals >= max_evaluations:
            return True
        return time_limit is not None and time.perf_counter() - t0 >= time_limit

    def flush():
        nonlocal UB, best_tour
        tours = [t for _, t in pending]
        T = evaluator.evaluate(tours)
        for t, d in zip(tours, T, strict=True):
            if d < UB:
                UB, best_tour = float(d), t
        lb = heap[0][0] if heap else float("inf")
        lb = min(lb, UB)
        history.append({"stage": "bnb", "evaluations": evaluator.n_evaluations, "best": UB,
                        "lower_bound": float(lb)})
        if progress is not None:
            gap = (UB - lb) / UB if np.isfinite(UB) else float("inf")
            progress.update(len(tours), best=UB, lb=float(lb), gap=float(gap))
        pending.clear()

    proven = False
    while True:
        top = heap[0][0] if heap else float("inf")
        stop_now = top >= UB * (1 - gap_tol) or over_budget()
        if pending and (len(pending) >= batch or stop_now or not heap):
            flush()
            continue
        if not heap or top >= UB * (1 - gap_tol):
            proven = True
            break
        if over_budget():
            break
        f, _, gval, tour, mask = heapq.heappop(heap)
        k = len(tour)
        if k == n:
            popped_orders += 1
            if evaluator.symmetric and tour[::-1] < tour:
                continue  # its reverse has the same bound and the same T
            pending.append((f, tour))
            continue
        expanded += 1
        x, y, z = tour[-3:]
        nxt = mask | gbit
        g2 = gval + tables.mid[k - 3][x, y, z, :]
        f2 = g2 + H[nxt, y, z, np.arange(M)]
        f2[(mask & gbit) != 0] = np.inf
        last = k + 1 == n
        for w in np.flatnonzero(np.isfinite(f2)):
            gw = float(f2[w]) if last else float(g2[w])
            heapq.heappush(heap, (float(f2[w]), next(counter), gw, tour + (int(w),),
                                  int(nxt[w])))
    lb = heap[0][0] if heap else float("inf")
    if proven:
        gap = 0.0 if not np.isfinite(UB) else max(0.0, (UB - min(lb, UB)) / UB)
    else:
        gap = (UB - lb) / UB if np.isfinite(UB) else None
    extra = {"bnb_expanded": expanded, "bnb_orders_popped": popped_orders,
             "bnb_lower_bound": float(min(lb, UB)) if np.isfinite(min(lb, UB)) else None,
             "bnb_time": time.perf_counter() - t0}
    return {"tour": best_tour, "best": UB, "proven": proven, "gap": gap, "history": history,
            "extra": extra}


__all__ = ["SegmentTables", "build_tables", "completion_table", "best_order", "exact_search",
           "segment_coefficients", "segment_problem", "segment_classes", "segment_items",
           "segment_times", "FIRST", "MID", "LAST", "FREE", "SEPARABLE_SCHEMES"]
