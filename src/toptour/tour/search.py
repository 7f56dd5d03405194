"""``toptour.search``: one entry point over every registered searcher, one result type."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..errors import ProblemError
from ..topp.grid import resolve_n_grid
from ..topp.registry import InnerSettings
from . import searchers
from .evaluator import make_evaluator
from .problem import TraversalProblem
from .progress import Progress
from .result import SearchResult
from .shaped import ShapeStage, shape_stage


def _rng(seed):
    if isinstance(seed, np.random.Generator):
        return seed, None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ProblemError(f"seed: expected a non-negative integer or a "
                           f"numpy.random.Generator, got {seed!r}")
    return np.random.default_rng(int(seed)), int(seed)


def search(problem: TraversalProblem, method: str = "ga", seed=0, n_grid: int | None = None,
           workers=None, *, intervals_per_segment: int | None = None,
           scheme: str | None = None, inner: str | None = None,
           inner_options: dict | None = None, progress=None, symmetry="auto",
           mp_context: str | None = None, cache=None, scheduler: str | None = None,
           options: dict | None = None, shape: str | None = None,
           shape_options: dict | None = None, **method_options) -> SearchResult:
    """Search the visiting order (and configurations) of least traversal time.

    Parameters
    ----------
    problem : TraversalProblem
    method : str
        A registered searcher (``toptour.tour.searchers.names()``):
        ``"ga"``: the paper's genetic algorithm (``pop_size`` x ``max_gen`` evaluations).
        ``"local"``: local search on the true T from ``start`` or from the surrogate seed.
        ``"ga+local"``: the GA, then local search from its best order.
        ``"surrogate"``: the order minimizing a pairwise surrogate (LKH), evaluated once.
        ``"exact"``: with prescribed knot speeds, the proven optimum by dynamic programming
        over segment times; rest to rest, branch and bound on segment lower bounds (proven
        when the gap closes within the budget).
        ``"exhaustive"``: every order (small n only), proven.
    seed : int or numpy.random.Generator
        Seeds every random choice; the same seed gives the same result for any ``workers``.
    n_grid : int, optional
        Grid intervals N of the inner problem in total (the older API).
    intervals_per_segment : int, optional
        Grid intervals per path segment instead of a total (not both). Neither given: 20 per
        segment (:func:`toptour.topp.grid.resolve_n_grid`; N = 200 for the paper's 11 points),
        which keeps the grid mirror-symmetric and every segment's program the same wherever
        it sits in the order.
    workers : int, optional
        Processes evaluating in parallel (default: all cores; 1: serial, in this process).
    scheme, inner, inner_options
        Inner problem: constraint scheme (default: the inner method's), method (a name of
        :func:`toptour.topp.names`; default the problem's ``default_method``: "convex", or
        "sequential" with jerk or torque-rate limits) and its options (e.g. ``{"tol": 1e-9}``).
    progress : bool, optional
        Progress bar on standard error; default: only on a terminal.
    symmetry : {"auto", False}
        Key the cache on an order or its reverse when ``T(L) = T(reversed L)`` provably
        holds (see :func:`toptour.tour.reversal_symmetry`); False never does.
    mp_context : str, optional
        multiprocessing start method of the local pool (default "spawn").
    cache : mapping, optional
        Where evaluated orders are kept (tour key -> Answer); default a fresh dict. A
        :class:`toptour.io.store.StoreCache` makes it persistent, so a rerun after an
        interruption takes every completed evaluation from the store.
    scheduler : str, optional
        A Dask scheduler address: evaluate on that cluster instead of a local pool.
    options : dict, optional
        The searcher's options (its options type, e.g.
        :class:`toptour.tour.searchers.ga.GaOptions`); they may also be given as keywords.
        Every searcher takes ``time_limit`` (s) and ``max_evaluations``.
    shape : {None, "optimize"}
        ``"optimize"``: after the search (on the paper's path), shape the best orders
        (:mod:`toptour.tour.shaped`: a pool ranked by a cheap shaping, the best ``k`` shaped
        fully) and return the fastest shaped one; ``shape_options``: ``pool`` (20), ``k``
        (3), ``cheap_iter`` (3) and :func:`toptour.optimize_shape` options (e.g.
        ``time_limit`` per order). The fixed-shape answer is in ``extra["fixed_shape"]``.

    Returns
    -------
    SearchResult
    """
    t_start = time.perf_counter()
    if not isinstance(problem, TraversalProblem):
        raise ProblemError(f"problem: expected a TraversalProblem, got "
                           f"{type(problem).__name__}")
    searcher = searchers.get(method)
    opts = searcher.make_options({**(options or {}), **method_options})
    rng, seed_out = _rng(seed)
    if shape is not None and shape != "optimize":
        raise ProblemError(f"shape: toptour.search takes shape=None or 'optimize', got "
                           f"{shape!r} (a preset shape: evaluate orders with "
                           f"TraversalProblem.evaluate(order, shape=...))")
    stage = ShapeStage.create(shape_options) if shape else None
    if shape_options and not shape:
        raise ProblemError("shape_options: given without shape='optimize'")
    n_grid = resolve_n_grid(problem.n_points - 1, n_grid, intervals_per_segment)
    if inner_options is not None and not isinstance(inner_options, dict):
        raise ProblemError(f"inner_options: expected a dict, got {type(inner_options).__name__}")
    inner = problem.default_method if inner is None else inner
    inner_settings = InnerSettings.create(inner, n_grid, scheme, **(inner_options or {}))
    evaluator, sym_reason = make_evaluator(problem, inner_settings, workers=workers,
                                           symmetry=symmetry, mp_context=mp_context,
                                           cache=cache, scheduler=scheduler)
    bar = Progress(progress, evaluator)
    budget = searchers.Budget(evaluator, opts.time_limit, opts.max_evaluations)
    ctx = searchers.SearchContext(problem=problem, evaluator=evaluator, rng=rng, progress=bar,
                                  budget=budget)
    try:
        out = searcher.run(ctx, opts)
        if out.lower_bound is None and out.tour is not None:  # the cheap bounds that apply
            from .bounds import lower_bound

            out.lower_bound, binfo = lower_bound(evaluator, max_tuple_solves=2500)
            out.extra = {**out.extra, **binfo}
            if out.lower_bound is not None and np.isfinite(out.best) and out.best > 0:
                out.gap = max(0.0, (out.best - out.lower_bound) / out.best)
        shaped = None
        if stage is not None and out.tour is not None and np.isfinite(out.best):
            shaped = shape_stage(evaluator, out.tour, stage, progress=bar)
    finally:
        bar.close()
        evaluator.executor.close()
    res = _result(problem, searcher, out, evaluator, inner_settings, sym_reason, budget,
                  seed_out, time.perf_counter() - t_start)
    return res if stage is None else _with_shape(res, shaped, evaluator,
                                                 time.perf_counter() - t_start)


def _with_shape(res: SearchResult, shaped, evaluator, wall) -> SearchResult:
    """The search's result with the shaped best in place of the fixed-shape one."""
    extra = dict(res.extra)
    extra["fixed_shape"] = {"order": res.order, "configs": res.configs,
                            "duration": res.duration, "status": res.status}
    if shaped is None:
        extra["shape"] = {"message": "no feasible order to shape"}
        return replace(res, extra=extra, wall_time=wall)
    extra["shape"] = shaped["report"]
    if shaped["result"] is None:
        return replace(res, extra=extra, wall_time=wall)
    r = shaped["result"]
    return replace(res, order=list(r.order), configs=r.configs, duration=float(r.duration),
                   result=r, status="feasible", gap=None, extra=extra, wall_time=wall,
                   n_evaluations=evaluator.n_evaluations, n_distinct=evaluator.n_distinct,
                   n_cache_hits=evaluator.n_cache_hits)


def _result(problem, searcher, out, evaluator, inner, sym_reason, budget, seed,
            wall) -> SearchResult:
    """The search's result: its best order re-solved (and certified) in this process."""
    extra = dict(out.extra)
    result = None
    order = configs = None
    duration = float("inf")
    if out.tour is not None and np.isfinite(out.best):
        order, configs = evaluator.nodes.split(out.tour)
        result = problem.evaluate(order, method=inner.method, n_grid=inner.n_grid,
                                  scheme=inner.scheme, configs=configs, **inner.option_dict)
        if result.success:
            duration = float(result.duration)
            if abs(duration - out.best) > 1e-6 * duration:
                extra["cached_duration_mismatch"] = float(out.best)
        else:  # a cached value that the solve does not confirm (a stale or damaged store)
            extra["cached_duration_mismatch"] = float(out.best)
            result = None
            order = configs = None
    if np.isfinite(duration):
        status = "optimal" if out.proven else "feasible"
    else:
        status = "infeasible" if out.proven else "not_found"
    extra.update({"symmetric": evaluator.symmetric, "symmetry": sym_reason,
                  "workers": evaluator.executor.workers, "n_grid": inner.n_grid,
                  "scheme": inner.scheme, "inner": inner.method,
                  "inner_options": inner.option_dict, "solve_time": evaluator.solve_time,
                  "improvements": [list(x) for x in evaluator.improvements],
                  "stopped_by": budget.stopped_by})
    if status == "infeasible":
        extra["message"] = "no feasible order exists (proven)"
    elif status == "not_found":
        extra["message"] = ("no feasible order was found" + (
            f" before the {budget.stopped_by} budget ran out" if budget.stopped_by else "")
            + " (not a proof of infeasibility)")
    return SearchResult(
        order=[] if order is None else [int(i) for i in order], configs=configs,
        duration=duration, result=result, status=status, gap=out.gap,
        lower_bound=out.lower_bound, history=out.history,
        n_evaluations=evaluator.n_evaluations, n_distinct=evaluator.n_distinct,
        n_cache_hits=evaluator.n_cache_hits, n_infeasible=evaluator.n_infeasible,
        infeasible_reasons=dict(evaluator.reasons), wall_time=wall, method=searcher.name,
        seed=seed, extra=extra)


__all__ = ["search"]
