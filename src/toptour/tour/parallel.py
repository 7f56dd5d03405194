"""Evaluation in a local process pool, with results identical to a serial run.

Each worker receives the problem once (pickled, in its initializer), pins its BLAS/OpenMP
thread pools to one thread, and then answers chunks of small requests (a visiting order, or
one path segment) with only what a searcher needs: ``(duration, status, message)``. Requests
and answers keep their order, every answer is a pure function of its request, and all
random numbers are drawn in the calling process, so a seeded search gives the same result
for any number of workers.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import pickle
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from ..errors import ProblemError
from .configs import NodeSet

#: the default start method: "spawn" starts clean interpreters (no inherited threads or locks)
DEFAULT_CONTEXT = "spawn"


@dataclass(frozen=True, eq=False)
class EvalSettings:
    """What every inner solve of a search shares: the problem and the inner method."""

    problem: object
    method: str = "convex"
    n_grid: int = 200
    scheme: str | None = None
    options: tuple = ()  # inner solver options as sorted (name, value) pairs

    @property
    def inner_options(self) -> dict:
        return dict(self.options)


@dataclass(frozen=True, eq=False)
class WorkerState:
    settings: EvalSettings
    nodes: NodeSet


_STATE: WorkerState | None = None
_LIMITS = None  # keeps threadpoolctl's limiter alive in a worker


def pin_threads() -> None:
    """Limit this process's BLAS/OpenMP pools to one thread (one worker, one core)."""
    global _LIMITS
    try:
        from threadpoolctl import threadpool_limits

        _LIMITS = threadpool_limits(limits=1)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        pass


def _init_worker(payload: bytes) -> None:
    global _STATE
    pin_threads()
    _STATE = pickle.loads(payload)


def _run_chunk(fn, chunk):
    return [fn(_STATE, item) for item in chunk]


def resolve_workers(workers) -> int:
    """``None``: every core available to this process; otherwise a positive integer."""
    if workers is None:
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:  # pragma: no cover - not on Linux
            return max(1, os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ProblemError(f"workers: expected None (all cores) or an integer >= 1, got "
                           f"{workers!r}")
    return workers


class Executor:
    """Runs ``fn(state, item)`` over items, in this process (1 worker) or in a pool.

    Parameters
    ----------
    state : WorkerState
    workers : int or None
        None: all cores; 1: serial, in this process.
    mp_context : str, optional
        multiprocessing start method (default "spawn").
    """

    def __init__(self, state: WorkerState, workers=None, mp_context: str | None = None):
        self.state = state
        self.workers = resolve_workers(workers)
        self.mp_context = mp_context or DEFAULT_CONTEXT
        self._pool = None

    def _ensure_pool(self):
        if self._pool is None:
            payload = pickle.dumps(self.state)
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=mp.get_context(self.mp_context),
                initializer=_init_worker, initargs=(payload,))
        return self._pool

    def map(self, fn, items, chunks_per_worker: int = 4, on_chunk=None) -> list:
        """``[fn(state, item) for item in items]``, in order; ``on_chunk(n_done)`` per chunk."""
        items = list(items)
        if not items:
            return []
        if self.workers == 1 or len(items) == 1:
            out = []
            step = max(1, math.ceil(len(items) / max(1, chunks_per_worker)))
            for i in range(0, len(items), step):
                out.extend(fn(self.state, it) for it in items[i:i + step])
                if on_chunk is not None:
                    on_chunk(len(out))
            return out
        size = max(1, math.ceil(len(items) / (self.workers * chunks_per_worker)))
        chunks = [items[i:i + size] for i in range(0, len(items), size)]
        pool = self._ensure_pool()
        out = []
        for res in pool.map(_run_chunk, [fn] * len(chunks), chunks):
            out.extend(res)
            if on_chunk is not None:
                on_chunk(len(out))
        return out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
