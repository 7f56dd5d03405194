"""Exhaustive search: every order (and configuration choice), for small problems; proven."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ...errors import ProblemError
from .base import BudgetOptions, Outcome, Searcher, register

#: exhaustive search refuses more orders than this (n! / 2 with reversal symmetry)
MAX_EXHAUSTIVE = 2_000_000


def count_orders(nodes, symmetric: bool) -> int:
    """Orders (with configuration choices) exhaustive search visits."""
    n = nodes.n_points
    total = int(np.prod([float(k) for k in nodes.counts])) * int(np.prod(range(1, n + 1)))
    return total // 2 if symmetric and n > 1 else total


@dataclass(frozen=True)
class ExhaustiveOptions(BudgetOptions):
    """Only the budget; a search stopped by it is not proven."""


def exhaustive(ctx, options=None, chunk: int = 256) -> Outcome:
    evaluator, progress = ctx.evaluator, ctx.progress
    nodes = evaluator.nodes
    n = nodes.n_points
    total = count_orders(nodes, evaluator.symmetric)
    if total > MAX_EXHAUSTIVE:
        raise ProblemError(f"method='exhaustive': {total} orders is too many (more than "
                           f"{MAX_EXHAUSTIVE}); use method='exact' or 'ga'")
    if progress is not None:
        progress.stage("exhaustive", total=total, unit="order")

    def tours():
        for conf in nodes.all_configs():
            for perm in itertools.permutations(range(n)):
                t = nodes.tour(perm, conf)
                if evaluator.symmetric and n > 1 and t[-1] < t[0]:
                    continue
                yield t

    it = tours()
    if ctx.budget.time_limit is not None:  # small batches, so the time limit is checked often
        chunk = min(chunk, 8 * max(1, evaluator.executor.workers))
    best, best_tour = np.inf, None
    history = []
    complete = True
    while True:
        batch = list(itertools.islice(it, chunk))
        if not batch:
            break
        T = evaluator.evaluate(batch)
        i = int(np.argmin(T))
        if T[i] < best:
            best, best_tour = float(T[i]), batch[i]
        history.append({"stage": "exhaustive", "evaluations": evaluator.n_evaluations,
                        "best": best})
        if progress is not None:
            progress.update(len(batch), best=best)
        if ctx.budget.exhausted():
            complete = False
            break
    return Outcome(tour=best_tour, best=best, proven=complete, gap=0.0 if complete else None,
                   lower_bound=best if complete else None, history=history,
                   extra={"orders": total})


register(Searcher(name="exhaustive", run=exhaustive, options=ExhaustiveOptions, proves=True,
                  description="every order (small n only)"))
