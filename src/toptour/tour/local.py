"""Local search on the true traversal time T.

Neighbourhood of an order L (n points), all evaluated with the full inner problem:

- segment reversals: ``L[i..j]`` reversed, ``i < j`` (2-opt for an open path);
- block moves: a block of 1, 2 or 3 consecutive points moved to another place (or-opt);
- swaps: ``L[i]`` and ``L[j]`` exchanged, ``j > i + 1``;
- with several configurations per point: one point's configuration changed.

First improvement in fixed-size chunks: the neighbours are shuffled (with the search's
generator), evaluated ``chunk`` at a time (in parallel), and the best improving one of the
first chunk that has any is taken. The chunk size does not depend on the number of workers,
so a seed gives the same path of the search for any number of workers. The search stops at a
local optimum (a full pass without improvement), or at a budget.
"""

from __future__ import annotations

import time

import numpy as np

#: a neighbour must be shorter by this relative amount to count as an improvement
IMPROVE_RTOL = 1e-9


def _better(t: float, ref: float) -> bool:
    if not np.isfinite(ref):
        return bool(np.isfinite(t))
    return t < ref - IMPROVE_RTOL * ref


def neighbours(tour, nodes=None) -> list[tuple[int, ...]]:
    """Every distinct neighbour of ``tour`` (see the module docstring), without ``tour``."""
    t = tuple(int(i) for i in tour)
    n = len(t)
    out = {}
    for i in range(n - 1):
        for j in range(i + 1, n):
            out.setdefault(t[:i] + t[i:j + 1][::-1] + t[j + 1:], None)
    for b in (1, 2, 3):
        for i in range(n - b + 1):
            block, rest = t[i:i + b], t[:i] + t[i + b:]
            for p in range(len(rest) + 1):
                if p != i:
                    out.setdefault(rest[:p] + block + rest[p:], None)
    for i in range(n - 2):
        for j in range(i + 2, n):
            s = list(t)
            s[i], s[j] = s[j], s[i]
            out.setdefault(tuple(s), None)
    if nodes is not None and nodes.multi:
        for i, node in enumerate(t):
            p = nodes.point[node]
            for alt in range(nodes.offset[p], nodes.offset[p + 1]):
                if alt != node:
                    out.setdefault(t[:i] + (int(alt),) + t[i + 1:], None)
    out.pop(t, None)
    return list(out)


def local_search(evaluator, start, rng: np.random.Generator, chunk: int = 32,
                 max_evaluations: int | None = None, time_limit: float | None = None,
                 progress=None, stage: str = "local") -> dict:
    """Improve ``start`` (a tour) until no neighbour is better; see the module docstring.

    Returns
    -------
    dict
        ``tour``, ``best``, ``history`` (one entry per accepted move) and ``extra``
        (``steps``, ``local_optimum``: whether a full pass found no improvement).
    """
    t0 = time.perf_counter()
    cur = tuple(int(i) for i in start)
    cur_T = float(evaluator.evaluate([cur])[0])
    history = [{"stage": stage, "step": 0, "evaluations": evaluator.n_evaluations,
                "best": cur_T}]
    steps = 0
    at_optimum = False
    if progress is not None:
        progress.stage(f"{stage} search", unit="step")
    start_evals = evaluator.n_evaluations

    def out_of_budget():
        if max_evaluations is not None and \
                evaluator.n_evaluations - start_evals >= max_evaluations:
            return True
        return time_limit is not None and time.perf_counter() - t0 >= time_limit

    while not out_of_budget():
        moves = neighbours(cur, evaluator.nodes)
        perm = rng.permutation(len(moves))
        improved, finished = False, True
        for c in range(0, len(moves), chunk):
            batch = [moves[i] for i in perm[c:c + chunk]]
            T = evaluator.evaluate(batch)
            j = int(np.argmin(T))
            if _better(float(T[j]), cur_T):
                cur, cur_T = batch[j], float(T[j])
                improved = True
                break
            if c + chunk < len(moves) and out_of_budget():
                finished = False
                break
        if not improved:
            at_optimum = finished
            break
        steps += 1
        history.append({"stage": stage, "step": steps, "evaluations": evaluator.n_evaluations,
                        "best": cur_T})
        if progress is not None:
            progress.update(1, best=cur_T)
    return {"tour": cur, "best": cur_T, "history": history,
            "extra": {"steps": steps, "local_optimum": bool(at_optimum)}}
