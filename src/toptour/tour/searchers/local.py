"""Local search on the true traversal time T.

Neighbourhood of an order (:func:`toptour.tour.moves.neighbours`), all evaluated with the full
inner problem: segment reversals, moves of blocks of 1-3 points, swaps and, with several
configurations per point, one point's configuration changed.

First improvement in fixed-size chunks: the neighbours are shuffled (with the search's
generator), evaluated ``chunk`` at a time (in parallel), and the best improving one of the
first chunk that has any is taken. The chunk size does not depend on the number of workers,
so a seed gives the same path of the search for any number of workers. The search stops at a
local optimum (a full pass without improvement), or at a budget.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._validate import as_int
from ..moves import neighbours
from .base import BudgetOptions, Outcome, Searcher, register

#: a neighbour must be shorter by this relative amount to count as an improvement
IMPROVE_RTOL = 1e-9


def _better(t: float, ref: float) -> bool:
    if not np.isfinite(ref):
        return bool(np.isfinite(t))
    return t < ref - IMPROVE_RTOL * ref


def local_search(evaluator, start, rng: np.random.Generator, chunk: int = 32, budget=None,
                 progress=None, stage: str = "local") -> Outcome:
    """Improve ``start`` (a tour) until no neighbour is better; see the module docstring.

    Returns
    -------
    Outcome
        ``history`` has one entry per accepted move; ``extra`` ``steps`` and
        ``local_optimum`` (whether a full pass found no improvement).
    """
    cur = tuple(int(i) for i in start)
    cur_T = float(evaluator.evaluate([cur])[0])
    history = [{"stage": stage, "step": 0, "evaluations": evaluator.n_evaluations,
                "best": cur_T}]
    steps = 0
    at_optimum = False
    if progress is not None:
        progress.stage(f"{stage} search", unit="step")

    def out_of_budget():
        return budget is not None and budget.exhausted()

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
    return Outcome(tour=cur, best=cur_T, history=history,
                   extra={"steps": steps, "local_optimum": bool(at_optimum)})


@dataclass(frozen=True)
class LocalOptions(BudgetOptions):
    """Local search: from ``start`` (an order, with ``start_configs`` per point) or from the
    surrogate seed of kind ``surrogate``; ``chunk`` neighbours evaluated together."""

    start: object = None
    start_configs: object = None
    surrogate: str = "joint"
    chunk: int = 32

    def __post_init__(self):
        super().__post_init__()
        as_int("chunk", self.chunk, minimum=1)
        from ..._validate import as_choice
        from .surrogate import COSTS

        as_choice("surrogate", self.surrogate, COSTS)


def start_tour(ctx, options) -> tuple[tuple, dict]:
    """The local search's start: the given order, or the surrogate's tour."""
    from ..problem import check_order
    from .surrogate import surrogate_tour

    if options.start is not None:
        order = check_order(options.start, ctx.problem.n_points)
        if options.start_configs is not None:
            ctx.problem.config_points(options.start_configs)  # validates
        return ctx.nodes.tour(order, options.start_configs), {"start": "given"}
    tour, info = surrogate_tour(ctx.evaluator, options.surrogate, progress=ctx.progress,
                                budget=ctx.budget)
    info["start"] = f"surrogate ({options.surrogate})"
    return tour, info


def _run(ctx, options: LocalOptions) -> Outcome:
    start, info = start_tour(ctx, options)
    out = local_search(ctx.evaluator, start, ctx.rng, chunk=options.chunk, budget=ctx.budget,
                       progress=ctx.progress)
    out.extra = {**info, **out.extra}
    return out


register(Searcher(
    name="local", run=_run, options=LocalOptions,
    description="local search on the true T (segment reversals, moves of 1-3 point blocks, "
                "swaps) from `start` or a surrogate seed"))


@dataclass(frozen=True)
class GaLocalOptions(BudgetOptions):
    """The GA's options, then local search from its best (``chunk``)."""

    pop_size: int = 40
    max_gen: int = 100
    config_rate: float = 0.5
    chunk: int = 32

    def __post_init__(self):
        super().__post_init__()
        self.ga_options()
        as_int("chunk", self.chunk, minimum=1)

    def ga_options(self):
        from .ga import GaOptions

        return GaOptions(pop_size=self.pop_size, max_gen=self.max_gen,
                         config_rate=self.config_rate)


def _run_ga_local(ctx, options: GaLocalOptions) -> Outcome:
    from .ga import run_ga

    ga = run_ga(ctx.evaluator, ctx.rng, options.ga_options(), progress=ctx.progress,
                budget=ctx.budget)
    loc = local_search(ctx.evaluator, ga.tour, ctx.rng, chunk=options.chunk, budget=ctx.budget,
                       progress=ctx.progress)
    return Outcome(tour=loc.tour, best=loc.best, history=ga.history + loc.history,
                   extra={**ga.extra, **loc.extra})


register(Searcher(name="ga+local", run=_run_ga_local, options=GaLocalOptions,
                  description="the GA, then local search from its best"))
