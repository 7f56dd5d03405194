"""Batch evaluation of given orders, streamed: in process, a local pool, or a Dask cluster.

:func:`evaluate_orders` yields ``(index, summary)`` pairs as results arrive, ``summary``
being :meth:`Parameterization.summary` plus the order, so a caller can store each one at once.
Requests are submitted a few at a time (:meth:`toptour.parallel.Executor.stream`), so a file
of a million orders costs the memory of a few.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from ..parallel import Executor, resolve_workers
from ..topp.registry import InnerSettings


def evaluate_one(state, order) -> dict:
    """Evaluate one order; a JSON-able summary (never raises for infeasibility)."""
    problem, inner, shape, shape_options = state
    if shape is None:
        result = problem.evaluate(order, method=inner.method, n_grid=inner.n_grid,
                                  scheme=inner.scheme, **inner.option_dict)
    else:
        result = problem.evaluate(order, n_grid=inner.n_grid, scheme=inner.scheme, shape=shape,
                                  shape_options=shape_options or None)
    out = result.summary()
    out["order"] = [int(i) for i in order]
    return out


def evaluate_orders(problem, orders: Iterable, inner: InnerSettings,
                    workers: int | None = None, scheduler: str | None = None,
                    shape: str | None = None,
                    shape_options: dict | None = None) -> Iterator[tuple[int, dict]]:
    """Yield ``(i, summary)`` for each ``orders[i]``, in completion order.

    Parameters
    ----------
    problem : TraversalProblem
    orders : iterable of orders (each a permutation of the point indices)
    inner : InnerSettings
    workers : int, optional
        Local processes (default: all cores); 1 evaluates in this process.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:port``): evaluate on that cluster instead.
    shape, shape_options : optional
        The path of every order (see :meth:`TraversalProblem.evaluate`).
    """
    workers = resolve_workers(workers)
    if isinstance(orders, (list, tuple)) and len(orders) <= 1:
        workers = 1
    state = (problem, inner, shape, dict(shape_options or {}))
    with Executor(state, workers, scheduler=scheduler) as ex:
        if ex.parallel and inner.entry.warm_up is not None:
            inner.entry.warm_up()  # compile (or load) once here, not in every worker
        yield from ex.stream(evaluate_one, ([int(i) for i in o] for o in orders))


__all__ = ["evaluate_one", "evaluate_orders"]
