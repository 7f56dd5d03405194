"""Batch evaluation of orders: in process, in a local process pool, or on a Dask cluster.

Every back end yields ``(index, summary)`` pairs as results arrive, ``summary`` being
:meth:`Parameterization.summary` plus the order, so a caller can store each one at once.
Workers get the problem once (pool initializer, or ``Client.scatter``) and run with BLAS
threads pinned to one per worker (as the search's pool, :mod:`toptour.tour.parallel`).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

from .errors import ProblemError, SolverError
from .tour.parallel import DEFAULT_CONTEXT, pin_threads, resolve_workers

_worker_state: dict = {}


def evaluate_one(problem, order, inner: dict) -> dict:
    """Evaluate one order; returns a JSON-able summary (never raises for infeasibility)."""
    result = problem.evaluate(order, method=inner.get("method", "convex"),
                              n_grid=inner.get("n_grid", 200), scheme=inner.get("scheme"))
    out = result.summary()
    out["order"] = [int(i) for i in order]
    return out


def _init_worker(problem, inner):
    pin_threads()
    _worker_state["problem"] = problem
    _worker_state["inner"] = inner


def _work(order):
    return evaluate_one(_worker_state["problem"], order, _worker_state["inner"])


def local_pool(workers: int, initializer=None, initargs=()) -> ProcessPoolExecutor:
    """A process pool of clean ("spawn") interpreters."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context(DEFAULT_CONTEXT),
                               initializer=initializer, initargs=initargs)


def evaluate_orders(problem, orders: Sequence, inner: dict, workers: int | None = None,
                    scheduler: str | None = None) -> Iterator[tuple[int, dict]]:
    """Yield ``(i, summary)`` for each ``orders[i]``, in completion order.

    Parameters
    ----------
    problem : TraversalProblem
    orders : sequence of orders (each a permutation of the point indices)
    inner : dict
        ``method``, ``n_grid``, ``scheme`` for :meth:`TraversalProblem.evaluate`.
    workers : int, optional
        Local processes (default: all cores); 1 evaluates in this process.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:port``): evaluate on that cluster instead.
    """
    if scheduler is not None:
        yield from _dask(problem, orders, inner, scheduler)
        return
    workers = resolve_workers(workers)
    if workers == 1 or len(orders) <= 1:
        for i, order in enumerate(orders):
            yield i, evaluate_one(problem, order, inner)
        return
    # each worker gets the problem once, through its initializer
    pool = local_pool(min(workers, len(orders)), _init_worker, (problem, inner))
    try:
        futures = {pool.submit(_work, order): i for i, order in enumerate(orders)}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:  # an interrupted batch drops what has not started
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(problem, orders, inner, scheduler):
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise SolverError("--scheduler needs Dask: pip install 'toptour[dask]'") from None
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise ProblemError(f"scheduler: cannot connect to {scheduler}: {exc}") from None
    try:
        remote = client.scatter(problem, broadcast=True)
        futures = [client.submit(evaluate_one, remote, list(map(int, order)), inner, pure=False)
                   for order in orders]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut, value in dask_completed(futures, with_results=True):
            yield index[fut.key], value
    finally:
        client.close()
