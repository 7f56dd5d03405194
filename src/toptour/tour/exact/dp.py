"""Dynamic programming over (visited set, last three nodes) on the segment tables."""

from __future__ import annotations

import numpy as np

from .segments import _tuples
from .tables import SegmentTables


def dp_memory(n_points: int, n_nodes: int) -> int:
    """Bytes of the completion table (2^n, M, M, M) in float64."""
    return (1 << n_points) * n_nodes**3 * 8


def completion_table(tables: SegmentTables, groups: np.ndarray, budget=None):
    """``H[S, x, y, z]``: least sum of the remaining segments from a partial order.

    The partial order has visited the points in bitmask ``S`` and ends with nodes
    ``x, y, z``; its segments up to the one ending at ``y`` are counted, so ``H`` adds the
    segment from ``y`` to ``z`` and everything after it. Shape (2^n, M, M, M); entries for
    states that cannot occur are meaningless. With a ``budget``, None once its time is up.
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
            if budget is not None and budget.time_up():
                return None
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


