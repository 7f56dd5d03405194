"""Segment times of every tuple of nodes, solved once (batched, in the process pool)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..symmetry import segment_symmetry
from .segments import MID, _mirror, _tuples, segment_classes, solve_segments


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


#: segment programs solved between two checks of the budget, per worker (~0.2 ms each)
BUDGET_CHUNK = 1000
#: segment programs a worker task times together (:func:`~.segments.solve_segments`)
SEGMENT_BATCH = 256


def map_segments(executor, items, chunks_per_worker: int = 4, on_done=None) -> list:
    """:func:`~.segments.solve_segment` of every item, in order, through the executor in
    batches of :data:`SEGMENT_BATCH` (:func:`~.segments.solve_segments`); ``on_done(n)``
    with the items done so far, after each chunk."""
    return executor.map_chunks(solve_segments, items, size=SEGMENT_BATCH,
                               chunks_per_worker=chunks_per_worker, on_done=on_done)


def build_tables(evaluator, free_knots: bool, progress=None, budget=None):
    """Solve every segment program the orders of the evaluator's problem can need.

    With segment mirror symmetry (:func:`~toptour.tour.cache.segment_symmetry`), a segment
    and its mirror image with swapped speeds are solved once. With a ``budget``
    (:class:`~toptour.tour.searchers.base.Budget`) the solves run in chunks of
    :data:`BUDGET_CHUNK` and the budget's time is checked between them: None when it runs
    out before the tables are complete.
    """
    problem = evaluator.problem
    inner = evaluator.inner
    nodes = evaluator.nodes
    M = nodes.n_nodes
    groups = nodes.point
    classes = segment_classes(problem, inner.n_grid, free_knots)
    sym = segment_symmetry(problem, inner)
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
    if budget is None or budget.time_limit is None:
        answers = map_segments(evaluator.executor, items, chunks_per_worker=16, on_done=tick)
    else:
        answers = []
        step = BUDGET_CHUNK * max(1, evaluator.executor.workers)
        for c0 in range(0, len(items), step):
            if budget.time_up():
                return None
            part = map_segments(evaluator.executor, items[c0:c0 + step], chunks_per_worker=1)
            answers.extend(part)
            tick(len(answers))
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


