"""One executor for every batch of work: in this process, a local process pool, or Dask.

:class:`Executor` runs ``fn(state, item)`` over items, ``state`` being sent to each worker once
(a pool initializer, or ``Client.scatter``). Two ways to run:

- :meth:`Executor.map`: ordered chunks, answers in request order (a seeded search gives the
  same result for any number of workers: every answer is a pure function of its request and
  every random number is drawn in the calling process);
- :meth:`Executor.stream`: ``(index, answer)`` as they complete, with a bounded number of
  requests in flight, so a batch of 10^6 orders never holds 10^6 futures.

Local workers are clean interpreters (the "spawn" start method) with their BLAS/OpenMP pools
pinned to one thread. They do not re-run the caller's script: a script that calls
``toptour.search`` at its top level, with no ``if __name__ == "__main__":`` guard, works as
pasted, because the workers are started without importing the caller's ``__main__`` module
(unless the state itself needs it: a robot class defined in the script; then the error says
to add the guard). They exit when their parent dies, even by ``kill -9``: a watchdog thread in
each worker checks its parent every half second (and Linux's parent-death signal is set when
the pool is started from the main thread).
"""

from __future__ import annotations

import itertools
import math
import multiprocessing as mp
import os
import pickle
import sys
import threading
import time
import types
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from ._validate import as_int
from .errors import ProblemError, SolverError

#: the default start method: "spawn" starts clean interpreters (no inherited threads or locks)
DEFAULT_CONTEXT = "spawn"
#: at most this many worker processes per core
MAX_WORKERS_PER_CORE = 4

_STATE = None
_LIMITS = None  # keeps threadpoolctl's limiter alive in a worker
_MAIN_SWAP = threading.Lock()


def cores() -> int:
    """Cores available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def resolve_workers(workers) -> int:
    """``None``: every core available to this process; otherwise an integer >= 1, at most
    :data:`MAX_WORKERS_PER_CORE` per core (each worker holds its own copy of the problem)."""
    if workers is None:
        return cores()
    w = as_int("workers", workers, minimum=1)
    top = MAX_WORKERS_PER_CORE * cores()
    if w > top:
        raise ProblemError(f"workers: {w} is more than {MAX_WORKERS_PER_CORE} per core "
                           f"({cores()} cores here, so at most {top}); each worker is a process "
                           f"with its own copy of the problem")
    return w


def pin_threads() -> None:
    """Limit this process's BLAS/OpenMP pools to one thread (one worker, one core)."""
    global _LIMITS
    try:
        from threadpoolctl import threadpool_limits

        _LIMITS = threadpool_limits(limits=1)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        pass


def _watch_parent(parent: int) -> None:
    """Exit this worker as soon as its parent is gone (polls every 0.5 s)."""
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(70)


def _die_with_parent(parent: int, pdeathsig: bool) -> None:
    """Exit when ``parent`` (the pool's creator, by PID) is gone: at once if it already is,
    else by the kernel's parent-death signal (Linux, pool made by the main thread) and by a
    watchdog thread."""
    if os.getppid() != parent:  # the parent died before this worker got here
        os._exit(70)
    if pdeathsig and sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
            if os.getppid() != parent:  # the parent died before prctl took effect
                os._exit(70)
        except (OSError, AttributeError):  # pragma: no cover - no libc / prctl
            pass
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="toptour-parent-watch").start()


def _init_worker(payload: bytes, parent: int, pdeathsig: bool) -> None:
    global _STATE
    _die_with_parent(parent, pdeathsig)
    pin_threads()
    _STATE = pickle.loads(payload)


def _run_chunk(fn, chunk):
    return [fn(_STATE, item) for item in chunk]


def _run_one(fn, item):
    return fn(_STATE, item)


def _needs_main(payload: bytes) -> bool:
    """Whether the pickled state refers to objects of the caller's ``__main__`` module."""
    return b"__main__" in payload


class _bare_main:
    """While starting "spawn" workers, hide the caller's ``__main__`` so that the workers do
    not re-import (re-run) the caller's script; restored at once."""

    def __init__(self, active: bool):
        self.active = active

    def __enter__(self):
        if self.active:
            _MAIN_SWAP.acquire()
            self.saved = sys.modules.get("__main__")
            sys.modules["__main__"] = types.ModuleType("__main__")
        return self

    def __exit__(self, *exc):
        if self.active:
            sys.modules["__main__"] = self.saved
            _MAIN_SWAP.release()


def _bootstrapping() -> bool:
    """True inside a spawn child while it re-imports its parent's ``__main__``."""
    proc = mp.current_process()
    return mp.parent_process() is not None and getattr(proc, "_inheriting", False)


class Executor:
    """Runs ``fn(state, item)`` over items, in this process, a local pool, or a Dask cluster.

    Parameters
    ----------
    state : picklable object
        What every call receives (the problem and its settings), sent to each worker once.
    workers : int or None
        Local processes; None: every core; 1: serial, in this process.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:port``): run on that cluster instead.
    mp_context : str, optional
        Start method of the local pool (default "spawn").
    """

    def __init__(self, state, workers=None, scheduler: str | None = None,
                 mp_context: str | None = None):
        self.state = state
        self.scheduler = scheduler
        self.workers = 1 if scheduler is not None else resolve_workers(workers)
        self.mp_context = mp_context or DEFAULT_CONTEXT
        self._pool = None
        self._hide_main = False
        self._client = None
        self._remote = None

    # -- back ends ------------------------------------------------------------------------
    @property
    def parallel(self) -> bool:
        return self.scheduler is not None or self.workers > 1

    def _ensure_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            if _bootstrapping():
                raise ProblemError(
                    "workers: toptour was asked to start worker processes while this script "
                    "is being re-imported by one; put the script's work under "
                    "'if __name__ == \"__main__\":' (or pass workers=1)")
            payload = pickle.dumps(self.state)
            self._hide_main = self.mp_context != "fork" and not _needs_main(payload)
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=mp.get_context(self.mp_context),
                initializer=_init_worker,
                initargs=(payload, os.getpid(),
                          threading.current_thread() is threading.main_thread()))
        return self._pool

    def _submit(self, fn, *args):
        """Submit to the local pool; workers it starts do not import the caller's script."""
        pool = self._ensure_pool()
        with _bare_main(self._hide_main):
            return pool.submit(fn, *args)

    def _ensure_client(self):
        if self._client is None:
            try:
                from distributed import Client
            except ImportError:
                raise SolverError("scheduler: Dask is not installed: pip install "
                                  "'toptour[dask]'") from None
            try:
                self._client = Client(self.scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError, TypeError) as exc:
                raise ProblemError(f"scheduler: cannot connect to {self.scheduler!r}: "
                                   f"{exc}") from None
            self._remote = self._client.scatter(self.state, broadcast=True)
        return self._client

    # -- running --------------------------------------------------------------------------
    def map(self, fn, items, chunks_per_worker: int = 4, on_chunk=None) -> list:
        """``[fn(state, item) for item in items]``, in order; ``on_chunk(n_done)`` per chunk."""
        items = list(items)
        if not items:
            return []
        if not self.parallel or len(items) == 1:
            out = []
            step = max(1, math.ceil(len(items) / max(1, chunks_per_worker)))
            for i in range(0, len(items), step):
                out.extend(fn(self.state, it) for it in items[i:i + step])
                if on_chunk is not None:
                    on_chunk(len(out))
            return out
        workers = max(self.workers, 1) if self.scheduler is None else 8
        size = max(1, math.ceil(len(items) / (workers * chunks_per_worker)))
        chunks = [items[i:i + size] for i in range(0, len(items), size)]
        out = []
        if self.scheduler is not None:
            client = self._ensure_client()
            futures = [client.submit(_dask_chunk, fn, self._remote, c, pure=False)
                       for c in chunks]
            for fut in futures:
                out.extend(fut.result())
                if on_chunk is not None:
                    on_chunk(len(out))
            return out
        futures = [self._submit(_run_chunk, fn, c) for c in chunks]
        try:
            for fut in futures:
                out.extend(fut.result())
                if on_chunk is not None:
                    on_chunk(len(out))
        finally:
            for fut in futures:
                fut.cancel()
        return out

    def map_chunks(self, fn, items, size: int | None = None, chunks_per_worker: int = 1,
                   on_done=None) -> list:
        """``fn(state, chunk)`` over consecutive chunks of ``items``, each call returning one
        result per item of its chunk; the results flattened, in order. For tasks that work on
        many items at once (:mod:`toptour.topp.batch`). Chunks of ``size`` items, or by
        default ``chunks_per_worker`` per worker; ``on_done(n)`` with the items done so far."""
        items = list(items)
        if not items:
            return []
        if size is None:
            size = math.ceil(len(items) / (max(self.workers, 1) * max(1, chunks_per_worker)))
        size = max(1, int(size))
        chunks = [items[i:i + size] for i in range(0, len(items), size)]
        ends = list(itertools.accumulate(len(c) for c in chunks))
        tick = None if on_done is None else (lambda n: on_done(ends[n - 1]))
        parts = self.map(fn, chunks, chunks_per_worker=chunks_per_worker, on_chunk=tick)
        return [r for part in parts for r in part]

    def stream(self, fn, items, max_pending: int | None = None):
        """Yield ``(index, fn(state, item))`` as each completes; at most ``max_pending``
        requests in flight (default 4 per worker), so ``items`` may be a long iterator."""
        it = enumerate(items)
        if not self.parallel:
            for i, item in it:
                yield i, fn(self.state, item)
            return
        limit = max_pending or 4 * max(self.workers, 2)
        if self.scheduler is not None:
            yield from self._stream_dask(fn, it, limit)
            return
        pending = {}
        try:
            for i, item in it:
                pending[self._submit(_run_one, fn, item)] = i
                if len(pending) >= limit:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        yield pending.pop(fut), fut.result()
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield pending.pop(fut), fut.result()
        finally:
            for fut in pending:
                fut.cancel()

    def _stream_dask(self, fn, it, limit):
        from distributed import as_completed

        client = self._ensure_client()
        index = {}
        ac = as_completed([], with_results=True)
        for _ in range(limit):
            nxt = next(it, None)
            if nxt is None:
                break
            fut = client.submit(_dask_one, fn, self._remote, nxt[1], pure=False)
            index[fut.key] = nxt[0]
            ac.add(fut)
        for fut, value in ac:
            yield index.pop(fut.key), value
            nxt = next(it, None)
            if nxt is not None:
                new = client.submit(_dask_one, fn, self._remote, nxt[1], pure=False)
                index[new.key] = nxt[0]
                ac.add(new)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _dask_chunk(fn, state, chunk):
    return [fn(state, item) for item in chunk]


def _dask_one(fn, state, item):
    return fn(state, item)


__all__ = ["DEFAULT_CONTEXT", "Executor", "MAX_WORKERS_PER_CORE", "cores", "pin_threads",
           "resolve_workers"]
