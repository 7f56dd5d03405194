"""Order and shape together: rank orders by the cheap fixed-shape T, then shape the best.

The best order for the paper's path need not be the best after shape optimisation. Measured on
the paper example (``docs/shape_research.md``): rest to rest the fixed-shape best stays best;
with the 2 m/s knot speeds the fixed-shape rank-3 order shapes 8.0% faster than the fixed-shape
best, and a cheap shaping (3 trust-region steps, ~0.2 s) predicts the fully shaped T with rank
correlation 0.96-0.97, where the fixed-shape T alone gives 0.27 / 0.88. Hence the stage after
any searcher:

1. a pool of ``pool`` orders: the best the search evaluated (by fixed-shape T), topped up with
   the best order's neighbours (segment reversals, block moves, swaps) when the search
   evaluated fewer (an exact search evaluates one order);
2. each shaped cheaply (``cheap_iter`` steps), in the executor's workers;
3. the best ``k`` of those shaped fully; the fastest is the answer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_int
from ..errors import ProblemError, ToptourError
from ..topp.result import USABLE, Status
from .evaluator import Answer
from .moves import neighbours


@dataclass(frozen=True)
class ShapeStage:
    """Settings of the shape stage of :func:`toptour.search` (``shape="optimize"``).

    Attributes
    ----------
    pool : int
        Orders ranked by the cheap shaping (default 20).
    k : int
        Orders shaped fully (default 3, measured: the rank-3 fixed-shape order wins with the
        paper's knot speeds).
    cheap_iter : int
        Trust-region steps of the cheap shaping (default 3).
    options : tuple
        Further :func:`toptour.optimize_shape` options of the full shaping, as sorted
        (name, value) pairs (e.g. ``(("time_limit", 2.0),)``).
    """

    pool: int = 20
    k: int = 3
    cheap_iter: int = 3
    options: tuple = ()

    @classmethod
    def create(cls, options: dict | None) -> ShapeStage:
        opts = dict(options or {})
        pool = as_int("shape_options.pool", opts.pop("pool", 20), minimum=1)
        k = as_int("shape_options.k", opts.pop("k", 3), minimum=1)
        cheap = as_int("shape_options.cheap_iter", opts.pop("cheap_iter", 3), minimum=0)
        for name in ("configs", "shape"):
            if name in opts:
                raise ProblemError(f"shape_options.{name}: set by the search, not an option")
        return cls(pool=pool, k=min(k, pool), cheap_iter=cheap,
                   options=tuple(sorted(opts.items())))


def _shape(state, item):
    """Worker task: the shaped result of one tour with the given optimize_shape options."""
    tour, opts = item
    order, configs = state.nodes.split(tour)
    inner = state.inner
    try:
        return state.problem.evaluate(order, n_grid=inner.n_grid, scheme=inner.scheme,
                                      configs=configs, shape="optimize",
                                      shape_options=dict(opts))
    except ToptourError as exc:
        return Answer(float("inf"), Status.INVALID, f"{type(exc).__name__}: {exc}")


def _shape_answer(state, item) -> Answer:
    res = _shape(state, item)
    return res if isinstance(res, Answer) else Answer.of(res)


def candidate_pool(evaluator, best_tour, size: int) -> list[tuple]:
    """The ``size`` fastest evaluated tours (fixed shape), topped up with the best's
    neighbours (evaluated here) when the search evaluated fewer."""
    def ranked():
        items = [(float(v[0]), k) for k, v in evaluator.cache.items()
                 if np.isfinite(float(v[0]))]
        return [tuple(k) for _, k in sorted(items)]

    tours = ranked()
    if len(tours) < size and best_tour is not None:
        evaluator.evaluate(neighbours(best_tour, evaluator.nodes))
        tours = ranked()
    return tours[:size]


def shape_stage(evaluator, best_tour, stage: ShapeStage, progress=None) -> dict:
    """Run the stage; returns the best shaped result and a report of the ranking."""
    pool = candidate_pool(evaluator, best_tour, stage.pool)
    if not pool:
        return {"result": None, "report": {"pool": 0, "message": "no feasible order to shape"}}
    fixed = {t: float(evaluator.lookup(t)[0]) for t in pool}
    cheap_opts = tuple(sorted({**dict(stage.options), "max_iter": stage.cheap_iter,
                               "time_limit": None}.items()))
    if progress is not None:
        progress.stage("shape: cheap", total=len(pool), unit="order")
    cheap = evaluator.executor.map(_shape_answer, [(t, cheap_opts) for t in pool],
                                   chunks_per_worker=1,
                                   on_chunk=None if progress is None else progress.set_done)
    cheap_T = {t: float(a[0]) for t, a in zip(pool, cheap, strict=True)}
    top = sorted(pool, key=lambda t: (cheap_T[t], fixed[t]))[:stage.k]
    if progress is not None:
        progress.stage("shape: full", total=len(top), unit="order")
    full = evaluator.executor.map(_shape, [(t, stage.options) for t in top],
                                  chunks_per_worker=1)
    results = {t: r for t, r in zip(top, full, strict=True)
               if not isinstance(r, Answer) and r.status in USABLE}
    by_fixed = sorted(pool, key=lambda t: fixed[t])
    report = {"pool": len(pool), "k": len(top), "cheap_iter": stage.cheap_iter,
              "orders": [{"tour": list(t), "fixed_T": fixed[t], "cheap_T": cheap_T[t],
                          "fixed_rank": by_fixed.index(t) + 1,
                          "shaped_T": (results[t].duration if t in results else None)}
                         for t in sorted(pool, key=lambda t: cheap_T[t])]}
    if not results:
        report["message"] = "no order of the pool has a certified shaped path"
        return {"result": None, "report": report}
    best = min(results, key=lambda t: results[t].duration)
    report["best_fixed_rank"] = by_fixed.index(best) + 1
    report["best_fixed_T"] = fixed[best]
    return {"result": results[best], "tour": best, "report": report}


__all__ = ["ShapeStage", "candidate_pool", "shape_stage"]
