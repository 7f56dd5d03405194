"""Best-first branch and bound over complete orders, on the segment lower bounds.

Rest to rest the segment programs with free knot speeds are relaxations, so the completion
table gives, for every partial order, the exact minimum of the bound over its completions; the
heap pops complete orders in increasing bound, each evaluated with the full inner problem. Once
the next bound is at least the best T found, that T is proven optimal; a budget stops earlier
with the gap.
"""

from __future__ import annotations

import heapq
import itertools
import time

import numpy as np

from .dp import _initial


def branch_and_bound(evaluator, tables, H, groups, progress, budget, gap_tol, batch):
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
    UB, best_tour = float("inf"), None
    pending: list = []
    history = []
    expanded = 0
    popped_orders = 0
    if progress is not None:
        progress.stage("branch and bound", unit="order")

    def over_budget():
        return budget.exhausted()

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
    return {"tour": best_tour, "best": UB, "proven": proven, "gap": gap,
            "lower_bound": extra["bnb_lower_bound"], "history": history,
            "extra": extra}
