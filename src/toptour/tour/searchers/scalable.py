"""A search that scales to hundreds of points: LKH start, then local search on the true T with
neighbour lists, don't-look bits and incremental move values; ``auto`` picks by size.

1. **Start**: an open-path TSP on a pairwise surrogate (LKH through elkai, as the
   ``surrogate`` searcher), or a given order. By default (``surrogate="auto"``) the tours
   on estimated leg times (``"time"``: rest-to-rest straight moves under the limits) and on
   joint distance are each solved once and the faster one starts.
2. **Local search** (Or-opt style, Bentley's don't-look bits): points are taken from a queue;
   for point ``a`` and each of its ``neighbours`` nearest points ``b`` (joint distance), the
   moves that make ``a`` and ``b`` adjacent: two segment reversals (2-opt) and the moves of a
   block of 1-``blocks`` points that starts or ends with ``a`` to either side of ``b``; with
   several configurations per point also every other configuration of ``a``. All of a
   point's moves are valued together (in parallel) by :class:`~toptour.tour.incremental.
   Incremental`: exactly from segment programs when the knot speeds are prescribed, as an
   upper bound from windows around the move otherwise. The best improving move is taken and
   the points at its ends go back to the queue; a point without an improving move leaves it.
   Rest to rest the move is taken with the profile its value was built from (feasible, so
   its T is an upper bound: an improvement is proven without a full solve), and the whole
   profile is solved again every ``refresh`` taken moves and at the end (the certified T,
   knot speeds re-optimized; it can only be lower). The search ends when the queue is empty
   (a local optimum of this neighbourhood) or at the budget.
3. **Kicks** (iterated local search, optional): while time is left, a random double-bridge
   style change of a few points near each other, local search around it, kept if better.
4. **Lower bound** (:mod:`toptour.tour.bounds`), reported with the gap.

Every loop checks the budget (``time_limit``, ``max_evaluations``) between batches of moves.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..._validate import as_choice, as_int
from ..incremental import Incremental
from .base import BudgetOptions, Outcome, Searcher, register

#: a move must improve T by this relative amount to be taken
IMPROVE_RTOL = 1e-7
#: the pairwise costs a start can be built on; ``"auto"`` tries the first two
START_COSTS = ("time", "joint", "tool")


@dataclass(frozen=True)
class ScalableOptions(BudgetOptions):
    """Options of the scalable search.

    Attributes
    ----------
    start, start_configs : optional
        A start order (and configurations per point); default the surrogate's tour.
    surrogate : {"auto", "time", "joint", "tool"}
        Pairwise cost of the LKH start; ``"auto"``: the faster (one full solve each) of the
        ``"time"`` and ``"joint"`` tours.
    neighbours : int
        Nearest points (joint distance) each point's moves connect it to.
    blocks : int
        Longest block (points) a block move takes (0: segment reversals only).
    points_per_batch : int
        Points taken from the queue together: all their moves are valued in one batch (one
        round trip to the workers) and the best improving one is taken; the others that had
        an improving move go back to the front of the queue.
    margin : int
        Rest to rest: segments added on each side of a move's changed ones in its window.
        The window's end speeds are the current profile's, so a narrow window leaves no room
        to change speed: many improving moves then look infeasible or worse. On the
        100-point planar arm (three instances) 0 stalls far above what 1 or 2 reach, at
        about 0.78 / 0.62 times their cost per move; 1 did best on two of the three.
    window_solver : {"reach", "inner"}
        Rest to rest: how windows are timed: batched reachability analysis (a feasible
        profile, fast) or the inner solver (each window's optimum).
    refresh : int
        Rest to rest: an improving move is taken with the profile its value was built from
        (feasible: the current one outside the move's windows, the windows' inside); after
        this many such moves, and at the end, the whole profile is solved again (certified
        T, re-optimized knot speeds).
    kicks : bool
        Iterated local search with random local kicks while time is left (needs
        ``time_limit`` or ``max_evaluations``; without a budget the search stops at the local
        optimum).
    kick_margin : int
        Rest to rest: a kick whose windows (``margin``) are infeasible with the current knot
        speeds is valued with this many segments on each side instead (room to change speed),
        before falling back on a full solve of the kicked tour.
    bound : bool
        Compute the lower bound (:func:`toptour.tour.bounds.lower_bound`).
    """

    start: object = None
    start_configs: object = None
    surrogate: str = "auto"
    neighbours: int = 5
    blocks: int = 3
    points_per_batch: int = 2
    margin: int = 1
    window_solver: str = "reach"
    refresh: int = 20
    kicks: bool = True
    kick_margin: int = 2
    bound: bool = True

    def __post_init__(self):
        super().__post_init__()
        as_choice("surrogate", self.surrogate, ("auto",) + START_COSTS)
        as_choice("window_solver", self.window_solver, ("reach", "inner"))
        as_int("neighbours", self.neighbours, minimum=1)
        as_int("blocks", self.blocks, minimum=0)
        as_int("points_per_batch", self.points_per_batch, minimum=1)
        as_int("margin", self.margin, minimum=0)
        as_int("refresh", self.refresh, minimum=1)
        as_int("kick_margin", self.kick_margin, minimum=0)
        for name in ("kicks", "bound"):
            if not isinstance(getattr(self, name), bool):
                raise_bool(name, getattr(self, name))


def raise_bool(name, value):
    from ...errors import ProblemError

    raise ProblemError(f"{name}: expected True or False, got {value!r}")


def neighbour_lists(nodes, k: int) -> np.ndarray:
    """``(n_points, k')`` nearest other points of each point (least joint distance over their
    configurations), k' = min(k, n - 1)."""
    n = nodes.n_points
    D = np.linalg.norm(nodes.q[:, None, :] - nodes.q[None, :, :], axis=2)
    Dp = np.full((n, n), np.inf)
    np.minimum.at(Dp, (nodes.point[:, None], nodes.point[None, :]), D)
    np.fill_diagonal(Dp, np.inf)
    k = min(k, n - 1)
    return np.argsort(Dp, axis=1, kind="stable")[:, :k]


def point_moves(tour: tuple, i: int, j: int, blocks: int) -> list[tuple]:
    """Tours in which the nodes at positions ``i`` and ``j`` become adjacent."""
    t = tour
    n = len(t)
    out = []
    # segment reversals: a = t[i] followed or preceded by b = t[j]
    lo, hi = (i + 1, j) if j > i else (j, i - 1)
    if lo < hi:
        out.append(t[:lo] + t[lo:hi + 1][::-1] + t[hi + 1:])
    lo, hi = (i, j - 1) if j > i else (j + 1, i)
    if lo < hi:
        out.append(t[:lo] + t[lo:hi + 1][::-1] + t[hi + 1:])
    # block moves: a block that starts or ends with a, put next to b with a beside b
    for size in range(1, blocks + 1):
        for b0 in (i, i - size + 1):
            b1 = b0 + size
            if b0 < 0 or b1 > n or b0 <= j < b1:
                continue
            block = t[b0:b1]
            rest = t[:b0] + t[b1:]
            pj = j if j < b0 else j - size
            a_first = block if block[0] == t[i] else block[::-1]
            out.append(rest[:pj + 1] + a_first + rest[pj + 1:])  # a right after b
            out.append(rest[:pj] + a_first[::-1] + rest[pj:])  # a right before b
    return out


def config_moves(tour: tuple, i: int, nodes) -> list[tuple]:
    """Tours with the point at position ``i`` in each of its other configurations."""
    if not nodes.multi:
        return []
    node = tour[i]
    p = nodes.point[node]
    return [tour[:i] + (int(alt),) + tour[i + 1:]
            for alt in range(nodes.offset[p], nodes.offset[p + 1]) if alt != node]


def _better(t: float, ref: float) -> bool:
    if not np.isfinite(ref):
        return bool(np.isfinite(t))
    return t < ref * (1 - IMPROVE_RTOL)


class _Rate:
    """Moves valued per second, for the progress bar."""

    def __init__(self):
        self.t0 = time.perf_counter()

    def __call__(self, moves: int) -> float:
        return moves / max(time.perf_counter() - self.t0, 1e-9)


def local_descent(inc: Incremental, cur: tuple, cur_T: float, nbrs, options, budget,
                  progress=None, queue=None, bound=None, rate=None, history=None,
                  stage="local") -> tuple[tuple, float, bool]:
    """Don't-look-bit local search from ``cur``; returns (tour, T, at a local optimum)."""
    nodes = inc.nodes
    n = len(cur)
    pos = {p: k for k, p in enumerate(nodes.point[list(cur)].tolist())}
    queue = deque(nodes.point[list(cur)].tolist() if queue is None else queue)
    queued = set(queue)
    rate = rate or _Rate()
    finished = True
    adopted = 0
    while queue:
        if budget.exhausted():
            finished = False
            break
        taken_pts = [queue.popleft() for _ in range(min(options.points_per_batch, len(queue)))]
        queued.difference_update(taken_pts)
        cands, owner = [], []
        for pa in taken_pts:
            i = pos[pa]
            mine = []
            for pb in nbrs[pa]:
                mine += point_moves(cur, i, pos[int(pb)], options.blocks)
            mine += config_moves(cur, i, nodes)
            cands += mine
            owner += [pa] * len(mine)
        first = {}
        for c, pa in zip(cands, owner, strict=True):
            if c != cur and c not in first:
                first[c] = pa
        cands, owner = list(first), list(first.values())
        if not cands:
            continue
        vals = inc.values(cands)
        order = np.argsort(vals, kind="stable")
        # points whose moves improve but are not taken now go back to the queue's front
        improving = {owner[k] for k in np.flatnonzero(vals < cur_T * (1 - IMPROVE_RTOL))}
        taken = False
        for k in order[:3]:  # the best few by value, confirmed in turn
            if not _better(float(vals[k]), cur_T):
                break
            new = cands[int(k)]
            pa = owner[int(k)]
            if inc.mode == "window":  # adopt the windows' profile; re-solve now and then
                T = inc.adopt(new)
                adopted += 1
            else:
                T = float(vals[k])
            if _better(T, cur_T):
                ch = [p for p in range(n) if new[p] != cur[p]]
                cur, cur_T, taken = new, T, True
                if inc.mode != "window":
                    inc.set_current(cur, cur_T)
                pos = {p: k2 for k2, p in enumerate(nodes.point[list(cur)].tolist())}
                ends = {ch[0], ch[-1], max(ch[0] - 1, 0), min(ch[-1] + 1, n - 1)}
                for p in sorted(ends):
                    pp = int(nodes.point[cur[p]])
                    if pp not in queued:
                        queue.appendleft(pp)
                        queued.add(pp)
                for pp in sorted(improving - queued - {pa}, reverse=True):
                    queue.appendleft(pp)
                    queued.add(pp)
                if pa not in queued:
                    queue.append(pa)
                    queued.add(pa)
                if adopted >= options.refresh:  # re-optimize the whole profile
                    cur_T = _refresh(inc, cur, cur_T)
                    adopted = 0
                if history is not None:
                    history.append({"stage": stage, "evaluations":
                                    inc.evaluator.n_evaluations, "moves": inc.n_moves,
                                    "best": cur_T, "time": budget.elapsed()})
                break
            inc.set_current(cur, cur_T)  # the confirmation did not hold: back to cur
        if progress is not None:
            fields = {"moves/s": f"{rate(inc.n_moves):.0f}", "queue": len(queue)}
            if bound is not None:
                fields["bound"] = bound
            progress.update(1 if taken else 0, best=cur_T, **fields)
    if inc.current is not None and inc.current.lazy:  # end on a certified, optimal profile
        cur_T = _refresh(inc, cur, cur_T)
    return cur, cur_T, finished


def _refresh(inc, cur, cur_T) -> float:
    """Solve the current tour in full (its certified T, knot speeds re-optimized)."""
    T = inc.set_current(cur)
    return T if np.isfinite(T) else cur_T


def kick(tour: tuple, rng: np.random.Generator, span: int = 8) -> tuple:
    """A random double bridge within ``span`` consecutive positions: blocks A B C D of that
    stretch become A C B D."""
    n = len(tour)
    span = min(span, n)
    if span < 4:
        return tour
    s0 = int(rng.integers(0, n - span + 1))
    a, b, c = (s0 + int(x) for x in sorted(rng.choice(np.arange(1, span), size=3,
                                                       replace=False)))
    return tour[:a] + tour[b:c] + tour[a:b] + tour[c:]


def scalable_start(ctx, options) -> tuple[tuple, dict]:
    """The start: the given order, the surrogate's tour, or with ``surrogate="auto"`` the
    faster of the ``"time"`` and ``"joint"`` tours (each solved once; the first on a tie,
    e.g. when neither is feasible)."""
    from dataclasses import replace

    from .local import start_tour

    if options.start is not None or options.surrogate != "auto":
        return start_tour(ctx, options)
    best = None
    tried = {}
    for kind in START_COSTS[:2]:
        tour, info = start_tour(ctx, replace(options, surrogate=kind))
        T = float(ctx.evaluator.evaluate([tour])[0])
        tried[kind] = T
        if best is None or T < best[2]:
            best = (tour, info, T)
    tour, info, _ = best
    return tour, {**info, "start_candidates": tried}


def run_scalable(ctx, options: ScalableOptions) -> Outcome:
    ev, budget, progress = ctx.evaluator, ctx.budget, ctx.progress
    t0 = time.perf_counter()
    start, info = scalable_start(ctx, options)
    t_start = time.perf_counter() - t0
    inc = Incremental(ev, margin=options.margin, window_solver=options.window_solver)
    cur_T = inc.set_current(start)
    cur = tuple(start)
    history = [{"stage": "start", "evaluations": ev.n_evaluations, "best": cur_T,
                "time": budget.elapsed()}]
    bound_value, bound_info = None, {}
    if options.bound:
        from ..bounds import lower_bound

        bound_value, bound_info = lower_bound(ev, budget=budget)
    nbrs = neighbour_lists(ctx.nodes, options.neighbours)
    if progress is not None:
        progress.stage("scalable search", unit="move")
    rate = _Rate()
    cur, cur_T, at_opt = local_descent(inc, cur, cur_T, nbrs, options, budget, progress,
                                       bound=bound_value, rate=rate, history=history)
    t_descent = budget.elapsed()
    n_kicks = kept = 0
    best, best_T = cur, cur_T
    bests = [(start, inc.true_value(history[0]["best"]) if inc.mode == "segments"
              else history[0]["best"]), (best, best_T)]
    can_kick = options.kicks and (budget.time_limit is not None
                                  or budget.max_evaluations is not None)
    n = len(cur)
    def closed():
        return bound_value is not None and best_T <= bound_value * (1 + 1e-7)

    while can_kick and at_opt and n >= 8 and not budget.exhausted() and not closed():
        n_kicks += 1
        k = kick(best, ctx.rng)
        ch = [p for p in range(n) if k[p] != best[p]]
        if inc.mode == "window":  # value the kick as a move of best, adopt its profile
            v = float(inc.values([k])[0])
            if not np.isfinite(v) and options.kick_margin > inc.margin:
                # wider windows leave room to change speed: often feasible where the
                # narrow ones are not, and much cheaper than the full solve
                v = float(inc.values([k], margin=options.kick_margin)[0])
            T = inc.adopt(k) if np.isfinite(v) else inc.set_current(k)
        else:
            T = float(inc.values([k])[0]) if inc.mode == "segments" else inc.set_current(k)
            inc.set_current(k, T)
        pts = ctx.nodes.point[list(k[max(ch[0] - 1, 0):ch[-1] + 2])].tolist()
        k2, T2, at_opt = local_descent(inc, k, T, nbrs, options, budget, progress,
                                       queue=pts, bound=bound_value, rate=rate,
                                       stage="kick")
        if _better(T2, best_T):
            best, best_T = k2, T2
            bests.append((best, best_T))
            kept += 1
            history.append({"stage": "kick", "evaluations": ev.n_evaluations,
                            "moves": inc.n_moves, "best": best_T, "time": budget.elapsed()})
        at_opt = True
        inc.set_current(best, best_T if inc.mode != "window" else None)
    unconfirmed = 0
    if inc.mode == "segments":
        # the segment sum is T to the solver's tolerance; confirm it with the full solve,
        # which can still fail its certificate (then the best confirmed earlier tour counts)
        best, best_T = None, float("inf")
        for tour, value in reversed(bests):
            if not np.isfinite(inc.true_value(value)):
                continue
            T = float(ev.evaluate([tour])[0])
            if np.isfinite(T):
                best, best_T = tour, T
                break
            unconfirmed += 1
        if best is None:
            best = bests[-1][0]
    if not np.isfinite(best_T):
        best_T = float(ev.evaluate([best])[0])
    gap = None
    if bound_value is not None and np.isfinite(best_T) and best_T > 0:
        gap = max(0.0, (best_T - bound_value) / best_T)
    extra = {**info, **inc.stats(), **bound_info, "start_time": t_start,
             "descent_time": t_descent,
             "local_optimum": bool(at_opt) if n_kicks == 0 else None, "kicks": n_kicks,
             "kicks_kept": kept, "neighbours": int(nbrs.shape[1]),
             "moves_per_s": rate(inc.n_moves), "unconfirmed_bests": unconfirmed}
    proven = bool(np.isfinite(best_T) and closed())
    return Outcome(tour=best, best=best_T, proven=proven, gap=0.0 if proven else gap,
                   lower_bound=bound_value, history=history, extra=extra)


register(Searcher(
    name="scalable", run=run_scalable, options=ScalableOptions,
    description="LKH start, then local search on the true T with neighbour lists, don't-look "
                "bits and incremental (segment / window) move values; lower bound and gap"))


@dataclass(frozen=True)
class AutoOptions(BudgetOptions):
    """``auto``: ``exact`` up to ``exact_max`` points (when it applies and its tables fit),
    else ``scalable`` (with ``neighbours``)."""

    exact_max: int = 12
    neighbours: int = 5

    def __post_init__(self):
        super().__post_init__()
        as_int("exact_max", self.exact_max, minimum=0)
        as_int("neighbours", self.neighbours, minimum=1)


def _run_auto(ctx, options: AutoOptions) -> Outcome:
    from ...errors import ProblemError
    from ..exact import check_exact
    from .exact import ExactOptions
    from .exact import _run as run_exact

    n = ctx.problem.n_points
    budget = {"time_limit": options.time_limit, "max_evaluations": options.max_evaluations}
    if n <= options.exact_max:
        try:
            check_exact(ctx.problem, ctx.evaluator.inner, ExactOptions().max_dp_bytes,
                        ctx.nodes.n_nodes)
        except ProblemError as exc:
            why = str(exc)
        else:
            out = run_exact(ctx, ExactOptions(**budget))
            out.extra["auto"] = f"exact ({n} points <= exact_max = {options.exact_max})"
            return out
    else:
        why = f"{n} points > exact_max = {options.exact_max}"
    out = run_scalable(ctx, ScalableOptions(neighbours=options.neighbours, **budget))
    out.extra["auto"] = f"scalable ({why})"
    return out


register(Searcher(name="auto", run=_run_auto, options=AutoOptions, proves=True,
                  description="exact for small problems (proven), else scalable"))
