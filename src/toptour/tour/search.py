"""``toptour.search``: one entry point over every tour searcher, one result type."""

from __future__ import annotations

import itertools
import time

import numpy as np

from .._validate import as_choice
from ..errors import ProblemError
from ..problem import TraversalProblem
from .cache import make_evaluator
from .exact import exact_search
from .ga import run_ga
from .local import local_search
from .progress import Progress
from .result import SearchResult
from .surrogate import COSTS, surrogate_tour

METHODS = ("ga", "local", "ga+local", "surrogate", "exact", "exhaustive")
#: exhaustive search refuses more orders than this (n! / 2 with reversal symmetry)
MAX_EXHAUSTIVE = 2_000_000


def _count_orders(nodes, symmetric: bool) -> int:
    n = nodes.n_points
    total = int(np.prod([float(k) for k in nodes.counts])) * int(np.prod(range(1, n + 1)))
    return total // 2 if symmetric and n > 1 else total


def _exhaustive(evaluator, progress, chunk: int = 256) -> dict:
    nodes = evaluator.nodes
    n = nodes.n_points
    total = _count_orders(nodes, evaluator.symmetric)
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
    best, best_tour = np.inf, None
    history = []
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
    return {"tour": best_tour, "best": best, "proven": True, "gap": 0.0, "history": history,
            "extra": {"orders": total}}


def search(problem: TraversalProblem, method: str = "ga", seed=0, n_grid: int = 200,
           workers=None, *, scheme: str | None = None, inner: str = "convex",
           inner_options: dict | None = None, progress=None, symmetry="auto",
           mp_context: str | None = None, pop_size: int = 40, max_gen: int = 100,
           config_rate: float = 0.5, start=None, start_configs=None,
           surrogate: str = "joint", chunk: int = 32, max_evaluations: int | None = None,
           time_limit: float | None = None, gap_tol: float = 1e-6, batch: int = 16,
           max_dp_bytes: float = 1.5e9, cache=None) -> SearchResult:
    """Search the visiting order (and configurations) of least traversal time.

    Parameters
    ----------
    problem : TraversalProblem
    method : str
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
    n_grid : int
        Grid intervals N of the inner problem.
    workers : int, optional
        Processes evaluating in parallel (default: all cores; 1: serial, in this process).
    scheme, inner, inner_options
        Inner problem: constraint scheme (default "hull"), method ("convex" or "toppra") and
        options passed to it (e.g. ``{"tol": 1e-9}``).
    progress : bool, optional
        Progress bar on standard error; default: only on a terminal.
    symmetry : {"auto", False}
        Key the cache on an order or its reverse when ``T(L) = T(reversed L)`` provably
        holds (see :func:`toptour.tour.reversal_symmetry`); False never does.
    mp_context : str, optional
        multiprocessing start method of the pool (default "spawn").
    pop_size, max_gen, config_rate
        GA settings (Table 2: 40 and 100).
    start, start_configs
        Start order (and configurations per point) of the local search.
    surrogate : {"joint", "tool", "segment"}
        Pairwise cost of the surrogate seed.
    chunk : int
        Neighbours evaluated together in the local search.
    max_evaluations, time_limit
        Budget of order evaluations and wall time (s) for "local" and "exact".
    gap_tol : float
        Relative gap at which the branch and bound counts as closed.
    batch : int
        Orders evaluated together in the branch and bound.
    max_dp_bytes : float
        Memory allowed for the dynamic program's table (bytes).
    cache : mapping, optional
        Where evaluated orders are kept (tour key -> (T, status, message)); default a fresh
        dict. A :class:`toptour.store.StoreCache` makes it persistent, so a rerun after an
        interruption takes every completed evaluation from the store.

    Returns
    -------
    SearchResult
    """
    t_start = time.perf_counter()
    if not isinstance(problem, TraversalProblem):
        raise ProblemError(f"problem: expected a TraversalProblem, got "
                           f"{type(problem).__name__}")
    as_choice("method", method, METHODS)
    as_choice("surrogate", surrogate, COSTS)
    if isinstance(seed, np.random.Generator):
        rng, seed_out = seed, None
    else:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ProblemError(f"seed: expected a non-negative integer or a "
                               f"numpy.random.Generator, got {seed!r}")
        rng, seed_out = np.random.default_rng(int(seed)), int(seed)
    for name, v in (("chunk", chunk), ("batch", batch)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ProblemError(f"{name}: expected an integer >= 1, got {v!r}")
    evaluator, sym_reason = make_evaluator(problem, n_grid=n_grid, scheme=scheme, method=inner,
                                           options=inner_options, workers=workers,
                                           symmetry=symmetry, mp_context=mp_context,
                                           cache=cache)
    nodes = evaluator.nodes
    bar = Progress(progress, evaluator)
    try:
        out = _run(method, evaluator, rng, bar, nodes, problem, pop_size=pop_size,
                   max_gen=max_gen, config_rate=config_rate, start=start,
                   start_configs=start_configs, surrogate=surrogate, chunk=chunk,
                   max_evaluations=max_evaluations, time_limit=time_limit, gap_tol=gap_tol,
                   batch=batch, max_dp_bytes=max_dp_bytes)
    finally:
        bar.close()
        evaluator.executor.close()
    tour = out["tour"]
    best = out["best"]
    result = None
    if tour is not None and np.isfinite(best):
        order, configs = nodes.split(tour)
        result = problem.evaluate(order, method=inner, n_grid=n_grid, scheme=scheme,
                                  configs=configs, **evaluator.settings.inner_options)
        duration = float(result.duration)
    else:
        order = configs = None
        duration = float("inf")
    proven = bool(out.get("proven", False))
    if np.isfinite(duration):
        status = "optimal" if proven else "feasible"
    else:
        status = "infeasible"
        order = configs = None
    gap = out.get("gap")
    extra = dict(out.get("extra", {}))
    extra.update({"symmetric": evaluator.symmetric, "symmetry": sym_reason,
                  "workers": evaluator.executor.workers, "n_grid": n_grid,
                  "scheme": scheme or ("interpolation" if inner == "toppra" else "hull"),
                  "inner": inner, "solve_time": evaluator.solve_time,
                  "improvements": [list(x) for x in evaluator.improvements]})
    if status == "infeasible":
        extra["message"] = ("no feasible order exists (proven)" if proven else
                            "no feasible order was found")
    return SearchResult(
        order=[] if order is None else [int(i) for i in order], configs=configs,
        duration=duration, result=result, status=status, gap=gap, history=out["history"],
        n_evaluations=evaluator.n_evaluations, n_distinct=evaluator.n_distinct,
        n_cache_hits=evaluator.n_cache_hits, n_infeasible=evaluator.n_infeasible,
        infeasible_reasons=dict(evaluator.reasons), wall_time=time.perf_counter() - t_start,
        method=method, seed=seed_out, extra=extra)


def _start_tour(problem, nodes, start, start_configs):
    from ..problem import check_order

    order = check_order(start, problem.n_points)
    if start_configs is not None:
        problem.config_points(start_configs)  # validates
    return nodes.tour(order, start_configs)


def _run(method, evaluator, rng, bar, nodes, problem, *, pop_size, max_gen, config_rate,
         start, start_configs, surrogate, chunk, max_evaluations, time_limit, gap_tol, batch,
         max_dp_bytes) -> dict:
    if method == "exhaustive" or (method == "exact" and problem.n_points <= 3):
        return _exhaustive(evaluator, bar)
    if method == "exact":
        return exact_search(evaluator, progress=bar, max_evaluations=max_evaluations,
                            time_limit=time_limit, gap_tol=gap_tol, batch=batch,
                            max_dp_bytes=max_dp_bytes)
    if method in ("ga", "ga+local"):
        out = run_ga(evaluator, rng, pop_size=pop_size, max_gen=max_gen,
                     config_rate=config_rate, progress=bar)
        if method == "ga":
            return out
        loc = local_search(evaluator, out["tour"], rng, chunk=chunk,
                           max_evaluations=max_evaluations, time_limit=time_limit,
                           progress=bar)
        return {"tour": loc["tour"], "best": loc["best"],
                "history": out["history"] + loc["history"],
                "extra": {**out["extra"], **loc["extra"]}}
    if start is not None:
        seed_tour, info = _start_tour(problem, nodes, start, start_configs), {"start": "given"}
    else:
        seed_tour, info = surrogate_tour(evaluator, surrogate, progress=bar)
        info["start"] = f"surrogate ({surrogate})"
    if method == "surrogate":
        T = float(evaluator.evaluate([seed_tour])[0])
        return {"tour": seed_tour, "best": T, "extra": info,
                "history": [{"stage": "surrogate", "evaluations": evaluator.n_evaluations,
                             "best": T}]}
    loc = local_search(evaluator, seed_tour, rng, chunk=chunk, max_evaluations=max_evaluations,
                       time_limit=time_limit, progress=bar)
    return {"tour": loc["tour"], "best": loc["best"], "history": loc["history"],
            "extra": {**info, **loc["extra"]}}
