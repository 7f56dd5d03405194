"""Incremental evaluation of moves: only the path segments next to a move are solved again.

On the Hermite path (uniform knots) segment ``j`` of a tour is fixed by the nodes at positions
``j - 1 .. j + 2`` (:mod:`toptour.tour.exact.segments`). A move (segment reversal, block
move, swap) changes only the segments whose four nodes it touches; every other segment of the
new tour is a segment of the current one (the same four nodes, or their mirror image inside a
reversed block).

Two modes, chosen by :func:`incremental_mode`:

``"segments"`` (every interior knot speed prescribed)
    ``a = sdot^2`` is fixed at every knot and the discretized program separates: ``T(L)`` is
    *exactly* the sum of its segment programs (each with the interval count the grid gives
    it). A move's ``T`` is the current ``T`` minus the removed segments plus the new ones,
    each solved once and cached (per segment class and nodes), so the value is exact (to the
    inner solver's tolerance) and costs a few small solves.
``"window"`` (knot speeds free, e.g. rest to rest)
    The knots couple the segments. The changed segments, widened by ``margin`` segments on
    each side, form *windows*; each window is solved as one program whose end values of ``a``
    are those of the current optimal profile at the same knots (the tour's own boundary
    speeds where a window reaches the start or the end). The current profile outside the
    windows and a feasible profile of each window together form a feasible profile of the
    new tour, so the value returned, (kept segment times) + (window times), is an *upper
    bound* on the new ``T``: an improving value proves an improvement. Windows are timed by
    batched reachability analysis (``window_solver="reach"``, :mod:`toptour.tour.reach`: a
    feasible greedy profile, many windows per compiled sweep; a window's rows are its
    segments' rows side by side, each segment's computed once per worker and cached,
    :func:`segment_rows`) or by the inner solver
    (``"inner"``: each window's optimum, certified). The best move is then confirmed (and the
    profile renewed) by one full solve (:meth:`Incremental.accept`).

Both need the Hermite path, an exact inner method (``entry.exact``) and a scheme whose rows
each live on one interval of one segment (``SEPARABLE_SCHEMES``); otherwise the mode is
``"full"`` and every move is a full solve. Mirror images are used only when the problem has
segment mirror symmetry (:func:`~toptour.tour.symmetry.segment_symmetry`).
"""

from __future__ import annotations

import dataclasses
import time
import weakref
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from ..constraints.base import PATH_ONLY
from ..errors import ToptourError
from ..model.path import PiecewiseCubicPath
from ..topp import batch
from ..topp.grid import make_grid
from ..topp.registry import solve_discretization
from ..topp.result import Status
from ..topp.timing import TimingProblem
from .evaluator import Answer, WorkerState
from .exact.segments import (
    _UNIT,
    FIRST,
    LAST,
    MID,
    SEPARABLE_SCHEMES,
    _mirror,
    segment_batch,
    segment_classes,
    segment_coefficients,
    segment_discretization,
    segment_problem,
)
from .exact.tables import map_segments
from .reach import halfplanes, reach_cells, reach_times
from .reach import warm_up as reach_warm_up
from .symmetry import segment_symmetry

#: the modes of :class:`Incremental`
MODES = ("segments", "window", "full")
#: segments mode: the value (s) an infeasible segment adds to a tour's penalized sum, so that
#: a search can move from an infeasible order towards fewer infeasible segments
PENALTY = 1e4
#: segments mode with screening: moves whose screened value (new segments by greedy
#: reachability, an upper bound) is within this relative amount of the current T are valued
#: exactly
SCREEN_RTOL = 1e-3


def incremental_mode(problem, inner) -> tuple[str, str]:
    """(mode, reason): how moves of ``problem`` can be evaluated incrementally."""
    if problem.n_points < 5:
        return "full", "fewer than 5 points: every move changes most segments"
    if problem.path != "hermite":
        return "full", f"path {problem.path!r}: a segment depends on the whole order"
    if not inner.entry.exact:
        return "full", f"inner method {inner.method!r} is not exact"
    if inner.scheme not in SEPARABLE_SCHEMES:
        return "full", f"scheme {inner.scheme!r} couples segments at knots"
    if problem.knot_speed is not None:
        return "segments", "knot speeds prescribed: T is a sum of segment times (exact)"
    return "window", ("knot speeds free: windows with the current knot speeds at their ends "
                      "(an upper bound, confirmed by a full solve)")


# -- worker tasks -----------------------------------------------------------------------------
def solve_profile(state: WorkerState, tour):
    """Worker task: (Answer, a at every knot (n,), segment times (n - 1,)) of one tour.

    ``a`` is ``sdot^2`` (1/s^2) in the full path's parameter; both arrays are None unless the
    result is trusted.
    """
    try:
        r = state.evaluate(tour)
    except ToptourError as exc:
        return Answer(float("inf"), Status.INVALID, f"{type(exc).__name__}: {exc}"), None, None
    ans = Answer.of(r)
    if not np.isfinite(ans.duration):
        return ans, None, None
    kidx = r.discretization.grid.knot_index
    return ans, np.asarray(r.a)[kidx].copy(), np.diff(np.asarray(r.t)[kidx])


def window_path(q: np.ndarray, kinds, tuples) -> PiecewiseCubicPath:
    """The path of consecutive segments (``kinds``, node ``tuples`` of each, points ``q``) on
    knots ``0, 1/m, .., 1`` (m segments)."""
    m = len(kinds)
    coeffs = np.empty((m, 4, q.shape[1]))
    for k, (kind, tup) in enumerate(zip(kinds, tuples, strict=True)):
        coeffs[k] = segment_coefficients(kind, q[list(tup)][None])[0]
    coeffs *= (float(m) ** np.arange(4))[None, :, None]  # sigma = m (s - knot)
    first = tuples[0][0] if kinds[0] == FIRST else tuples[0][1]
    pts = [first] + [t[1] if kd == FIRST else t[2] for kd, t in zip(kinds, tuples, strict=True)]
    return PiecewiseCubicPath(knots=np.linspace(0.0, 1.0, m + 1), points=q[pts], coeffs=coeffs)


def window_discretization(state: WorkerState, item):
    """The discretization of a window ``(kinds, tuples, count, a0, a1, h)``.

    ``a0`` / ``a1``: ``sdot^2`` (1/s^2, full path's parameter) prescribed at the window's first
    and last knot, or None where the window reaches the tour's start / end (then the problem's
    boundary speed applies); ``h``: the full path's knot spacing.
    """
    kinds, tuples, count, a0, a1, h = item
    problem, inner = state.problem, state.inner
    m = len(kinds)
    path = window_path(state.nodes.q, kinds, tuples)
    b0, b1 = problem.boundary_speed
    timing = TimingProblem(path=path, robot=problem.robot, limits=problem.limits,
                           boundary_speed=(b0 if a0 is None else 0.0, b1 if a1 is None else 0.0))
    disc = timing.discretize(count * m, inner.scheme)
    scale = (m * h) ** 2  # a_window = a_full / (m h)^2
    val = disc.fixed_value.copy()
    if a0 is not None:
        val[0] = a0 / scale
    if a1 is not None:
        val[-1] = a1 / scale
    return dataclasses.replace(disc, fixed_value=val)


def solve_window(state: WorkerState, item) -> float:
    """Worker task: least T (s) of one window (the inner solver, certified); inf if not
    certified."""
    try:
        disc = window_discretization(state, item)
        r = solve_discretization(disc, state.inner.entry, state.inner.option_dict)
    except ToptourError:
        return float("inf")
    return Answer.of(r).duration


#: window mode, per worker: the half-planes of at most this many segments are kept (about
#: 6 kB each at 20 intervals and 12 rows per interval: some 240 MB per worker when full)
ROW_CACHE_SIZE = 40_000
_ROW_CACHES: dict = {}


@dataclass
class _RowCache:
    rows: dict = dataclasses.field(default_factory=dict)


def _row_cache(state) -> _RowCache:
    """This process's segment-row cache for ``state`` (a new one for a new state)."""
    entry = _ROW_CACHES.get(id(state))
    if entry is None or entry[0]() is not state:
        _ROW_CACHES.clear()  # one problem per process at a time
        entry = (weakref.ref(state), _RowCache())
        _ROW_CACHES[id(state)] = entry
    return entry[1]


def _rows_entries(al, be, ga, count: int) -> list:
    """The cached form of consecutive segments' half-planes (``count`` intervals each, ``ga``
    in 1/s^2): per segment ``(al, be, ga, scale)`` with the padding rows made
    ``0 x + 0 y <= 0`` (whatever the scale), or None if a row ``0 x + 0 y <= g < 0`` says it is
    empty. ``scale`` is a typical ``a_sigma`` (1/s^2): the median over the segment's
    intervals of the largest constant ``a`` (``x = y``) they allow."""
    zero = (al == 0) & (be == 0)
    K = al.shape[0] // count
    empty = (zero & (ga < 0)).reshape(K, -1).any(axis=1)
    ga = np.where(zero, 0.0, ga)
    den = al + be
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = np.where(den > 1e-12, ga / den, np.inf).min(axis=1).reshape(K, count)
    cap = np.sort(np.where(np.isfinite(cap) & (cap > 0), cap, np.inf), axis=1)
    n_ok = np.isfinite(cap).sum(axis=1)
    lo = cap[np.arange(K), np.maximum((n_ok - 1) // 2, 0)]
    hi = cap[np.arange(K), np.maximum(n_ok // 2, 0)]
    scale = np.where(n_ok > 0, 0.5 * (lo + np.where(n_ok > 0, hi, 0.0)), 1.0)
    out = []
    for i in range(K):
        sl = slice(i * count, (i + 1) * count)
        out.append(None if empty[i] else (al[sl], be[sl], ga[sl], float(scale[i])))
    return out


def _segment_one(state: WorkerState, kind: int, tup: tuple, count: int):
    b0, b1 = state.problem.boundary_speed
    coeffs = segment_coefficients(kind, state.nodes.q[list(tup)][None])[0]
    try:
        timing = segment_problem(state.problem, coeffs, b0 if kind == FIRST else 0.0,
                                 b1 if kind == LAST else 0.0)
        disc = timing.discretize(count, state.inner.scheme)
    except ToptourError:
        return None
    if disc.infeasible:
        return None
    al, be, ga = halfplanes(disc)
    entry = _rows_entries(al, be, ga * disc.scale, count)[0]
    if entry is None:
        return None
    return (*entry, float(disc.fixed_value[0]), float(disc.fixed_value[-1]))


def _segment_batch(state: WorkerState, keys: list, count: int):
    """The rows of several segments (``count`` intervals each, rest or free at their ends),
    discretized together by :mod:`toptour.topp.batch` (arrays (B, ...), the same functions as
    one at a time; a piece that leaves the joint position limits is infeasible, None, as one
    at a time), or None with third-order limits (then one by one)."""
    prob = state.problem
    if prob.limits.of_order(3):
        return None
    K = len(keys)
    n = state.nodes.q.shape[1]
    coeffs = np.empty((K, 4, n))
    kinds = np.array([k[0] for k in keys])
    for kind in np.unique(kinds).tolist():
        sel = np.flatnonzero(kinds == kind)
        idx = np.array([keys[i][1] for i in sel])
        coeffs[sel] = segment_coefficients(kind, state.nodes.q[idx])
    scheme = state.inner.scheme
    grid = make_grid(_UNIT, count)
    paths = segment_batch(coeffs)
    sa, _, _ = batch.batch_scheme(prob.robot, prob.limits, paths, grid, scheme)
    # the pieces side by side as one discretization in units where each piece's a is
    # a / scale_b (halfplanes normalises every row, so only these units matter)
    sig = np.asarray(sa.scale, dtype=float)
    off = (np.arange(K) * count)[:, None]
    R = sa.P.shape[-1]
    flat = SimpleNamespace(
        n_intervals=K * count, scale=1.0,
        interval=(off + sa.interval[None]).ravel(),
        P=(sa.P * sig[:, None, None]).reshape(-1, R), Q=(sa.Q * sig[:, None, None]).reshape(
            -1, R), lo=sa.lo.reshape(-1, R), hi=sa.hi.reshape(-1, R),
        bound_interval=(off + sa.bound_interval[None]).ravel(),
        bound_P=(sa.bound_P * sig[:, None]).ravel(), bound_Q=(sa.bound_Q * sig[:, None]).ravel(),
        bound_hi=sa.bound_hi.ravel())
    unlinked = (np.arange(1, K * count) % count) == 0
    al, be, ga = halfplanes(flat, unlinked)
    ga = ga * np.repeat(sig, count)[:, None]  # back to 1/s^2 in sigma
    out = [None if e is None else (*e, 0.0, 0.0) for e in _rows_entries(al, be, ga, count)]
    if prob.limits.of_order(PATH_ONLY):  # a piece that leaves the joint limits: infeasible
        out = [None if prob.limits.path_violation(paths.path(b)) else e
               for b, e in enumerate(out)]
    return out


def segment_rows(state: WorkerState, keys: list) -> list:
    """The reachability half-planes of segments on their own parameter ``sigma`` (cached).

    Segment ``(kind, tup, count)`` on ``count`` uniform intervals of ``sigma`` in [0, 1]
    (:func:`~toptour.tour.exact.segments.segment_problem`; the problem's boundary speed at a
    first segment's start and a last one's end). Every row of a separable scheme reads one
    interval of one segment, so a window's rows are its segments' rows side by side, with
    ``a_sigma = a_full / h^2`` (h the full path's knot spacing) at every one of them. The
    segments not cached are discretized together where the limits allow it
    (:func:`_segment_batch`), else one by one.

    Returns
    -------
    list of tuple or None
        Per key ``(al, be, ga, scale, a_start, a_end)``: half-planes ``al x + be y <= ga``
        in ``(x, y) = (a_sigma(sigma_k), a_sigma(sigma_{k+1}))`` (arrays (count, C), ``al``,
        ``be`` of unit norm, ``ga`` in 1/s^2), a typical ``a_sigma`` (1/s^2) and ``a_sigma``
        (1/s^2) prescribed at the ends by the boundary speeds (meaningful at a first
        segment's start and a last one's end); None when its data alone prove it infeasible.
    """
    rc = _row_cache(state)
    cache = rc.rows
    todo = [k for k in dict.fromkeys(keys) if k not in cache]
    if todo:
        b0, b1 = state.problem.boundary_speed
        batchable = [k for k in todo
                     if (k[0] == MID or (k[0] == FIRST and b0 == 0) or (k[0] == LAST
                                                                         and b1 == 0))]
        by_count: dict = {}
        for k in batchable:
            by_count.setdefault(k[2], []).append(k)
        done = {}
        for count, ks in by_count.items():
            if len(ks) < 2:
                continue
            rows = _segment_batch(state, ks, count)
            if rows is not None:
                done.update(zip(ks, rows, strict=True))
        for k in todo:
            if k not in done:
                done[k] = _segment_one(state, *k)
        out = [done[k] if k in done else cache[k] for k in keys]
        while cache and len(cache) + len(done) > ROW_CACHE_SIZE:
            cache.pop(next(iter(cache)))  # the oldest first
        cache.update(done)
        return out
    return [cache[k] for k in keys]


def reach_windows(state: WorkerState, items) -> list:
    """Worker task: greedy reachability of a chunk of windows (:mod:`toptour.tour.reach`):
    per window ``(T, a at its knots, segment times)``, T (s) an upper bound on the window's
    optimum and ``a`` in the full path's parameter (1/s^2); ``(inf, None, None)`` where none
    is found.

    A window's rows are those of its segments (:func:`segment_rows`, cached per worker), all
    windows of the chunk go through one compiled sweep (:func:`~toptour.tour.reach.
    reach_cells`)."""
    out: list = [(float("inf"), None, None)] * len(items)
    group, parts, scales, fixed = [], [], [], []
    keys = [(kd, tup, it[2]) for it in items for kd, tup in zip(it[0], it[1], strict=True)]
    rows = iter(segment_rows(state, keys))
    for i, (kinds, _tuples, count, a0, a1, h) in enumerate(items):
        segs = [next(rows) for _ in kinds]
        if any(sg is None for sg in segs):
            continue
        sc = sorted(sg[3] for sg in segs)[len(segs) // 2]  # the window's unit of a_sigma
        start = segs[0][4] if a0 is None else a0 / h ** 2
        end = segs[-1][5] if a1 is None else a1 / h ** 2
        group.append((i, len(segs), count, h))
        parts.append(segs)
        scales.append(sc)
        fixed.append((start / sc, end / sc))
    if not group:
        return out
    C = max(2, max(sg[0].shape[1] for segs in parts for sg in segs))
    blocks_a, blocks_b, blocks_g = [], [], []
    for segs in parts:
        for al, be, ga, *_ in segs:
            c = al.shape[1]
            if c < C:  # pad with 0 x + 0 y <= 0
                pad = ((0, 0), (0, C - c))
                al, be, ga = np.pad(al, pad), np.pad(be, pad), np.pad(ga, pad)
            blocks_a.append(al)
            blocks_b.append(be)
            blocks_g.append(ga)
    sizes = np.array([m * count for _, m, count, _ in group])
    off = np.concatenate([[0], np.cumsum(sizes)])
    M, B = int(off[-1]), len(group)
    ga = np.concatenate(blocks_g) / np.repeat(scales, sizes)[:, None]
    ds = np.concatenate([np.full(n, 1.0 / count) for (_, _, count, _), n
                         in zip(group, sizes, strict=True)])
    fix_lo, fix_hi = np.zeros(M + B), np.full(M + B, np.inf)
    first, last = off[:-1] + np.arange(B), off[1:] + np.arange(B)
    fv = np.array(fixed)
    fix_lo[first], fix_hi[first] = fv[:, 0], fv[:, 0]
    fix_lo[last], fix_hi[last] = fv[:, 1], fv[:, 1]
    times, a, dt = reach_cells(np.concatenate(blocks_a), np.concatenate(blocks_b), ga, ds,
                               off, fix_lo, fix_hi, np.array(scales))
    for b, (i, m, count, h) in enumerate(group):
        if not np.isfinite(times[b]):
            continue
        p0 = off[b] + b
        knot_a = a[p0:p0 + m * count + 1:count] * h ** 2
        seg = dt[off[b]:off[b + 1]].reshape(m, count).sum(axis=1)
        out[i] = (float(times[b]), knot_a, seg)
    return out


def reach_segments(state: WorkerState, items) -> list[float]:
    """Worker task: greedy reachability times (s; upper bounds) of segment programs
    ``(kind, nodes, count, v0, v1)`` (prescribed end speeds), inf where none is found."""
    out = [float("inf")] * len(items)
    groups: dict = {}
    for i, (kind, tup, count, v0, v1) in enumerate(items):
        try:
            c = segment_coefficients(kind, state.nodes.q[list(tup)][None])[0]
            timing = segment_problem(state.problem, c, v0, v1)
            disc = segment_discretization(timing, count, state.inner.scheme, v0, v1)
        except ToptourError:
            continue
        groups.setdefault(disc.n_intervals, []).append((i, disc))
    for group in groups.values():
        for (i, _), t in zip(group, reach_times([d for _, d in group]), strict=True):
            out[i] = float(t)
    return out


# -- the incremental evaluator ------------------------------------------------------------------
def segment_keys(tour) -> list[tuple]:
    """``(kind, nodes)`` of each segment of a tour (n - 1 of them; n >= 4)."""
    t = tuple(int(v) for v in tour)
    n = len(t)
    keys = [(FIRST, t[0:3])]
    keys += [(MID, t[j - 1:j + 3]) for j in range(1, n - 2)]
    keys.append((LAST, t[n - 3:]))
    return keys


@dataclass
class Current:
    """The tour moves are measured from: T (s), and in window mode its knot ``a`` (by node)
    and segment times (s)."""

    tour: tuple
    duration: float
    keys: dict  # segment key -> position in the tour (mirror images too, where allowed)
    seg_time: np.ndarray | None = None
    a_node: dict | None = None
    #: window mode: the profile was adopted from windows (feasible, not re-optimized)
    lazy: bool = False


class Incremental:
    """Values of moved tours from the segments next to the move.

    Parameters
    ----------
    evaluator : toptour.tour.evaluator.Evaluator
        Its executor solves the segment and window programs; its cache and counters record
        the full solves of :meth:`accept`.
    margin : int
        Window mode: segments added on each side of the changed ones.
    max_window : int
        Window mode: a move whose windows hold more segments than this is solved in full.
    """

    def __init__(self, evaluator, margin: int = 1, max_window: int = 24,
                 window_solver: str = "reach", screen: bool = False):
        self.evaluator = evaluator
        self.problem = evaluator.problem
        self.inner = evaluator.inner
        self.nodes = evaluator.nodes
        self.mode, self.reason = incremental_mode(self.problem, self.inner)
        self.margin = int(margin)
        self.window_solver = window_solver
        self.max_window = int(max_window)
        n = self.problem.n_points
        self.n = n
        self.h = 1.0 / (n - 1)
        self.mirror = segment_symmetry(self.problem, self.inner)
        if self.mode != "full":
            self.classes = segment_classes(self.problem, self.inner.n_grid,
                                           free_knots=self.mode == "window")
            counts = {c[1] for c in self.classes}
            self.uniform = len(counts) == 1 and len({c for c in self.classes[1:-1]}) <= 1
            self.count = min(counts)
            if self.mode == "window" and not self.uniform:
                self.mode, self.reason = "full", (
                    "the grid gives the segments different interval counts (use "
                    "intervals_per_segment)")
        if self.mode == "window" and window_solver == "reach" and evaluator.executor.parallel:
            reach_warm_up()  # compiled here, once; the workers load it from numba's cache
        self.segment_cache: dict = {}
        #: segments mode: greedy reachability times of segments (upper bounds), for screening
        self.reach_cache: dict = {}
        self.screen = screen
        self.n_reach_segments = 0
        self._profiles: dict = {}
        self._plans: dict = {}
        self.n_adopted = 0
        self.current: Current | None = None
        self.n_moves = 0  # move values computed
        self.n_segment_solves = 0
        self.n_window_solves = 0
        self.n_full = 0
        self.solve_time = 0.0

    # -- segments mode -------------------------------------------------------------------
    def _seg_key(self, j: int, key: tuple) -> tuple:
        """Cache key of segment ``key`` at position ``j``: (class, nodes), mirror-canonical."""
        cls = self.classes[j]
        kind, tup = key
        if self.mirror:
            mc, mt = _mirror(cls), tup[::-1]
            if (mc, mt) < (cls, tup):
                return mc, mt
        return cls, tup

    def _solve_segments(self, wanted: list[tuple]) -> None:
        todo = [k for k in dict.fromkeys(wanted) if k not in self.segment_cache]
        if not todo:
            return
        items = [(cls[0], tup, cls[1], cls[2], cls[3]) for cls, tup in todo]
        t0 = time.perf_counter()
        answers = map_segments(self.evaluator.executor, items)
        self.solve_time += time.perf_counter() - t0
        self.n_segment_solves += len(items)
        for k, a in zip(todo, answers, strict=True):
            self.segment_cache[k] = float(Answer(*a).duration)

    def _seg(self, key) -> float:
        v = self.segment_cache[key]
        return v if np.isfinite(v) else PENALTY

    def segment_sum(self, tour) -> float:
        """Segments mode: the sum of the tour's segment times (s) = its T; each infeasible
        segment counts :data:`PENALTY` (so the sum is >= PENALTY for an infeasible tour)."""
        keys = [self._seg_key(j, k) for j, k in enumerate(segment_keys(tour))]
        self._solve_segments(keys)
        return float(sum(self._seg(k) for k in keys))

    @staticmethod
    def true_value(value: float) -> float:
        """T (s) of a value: inf for a penalized (infeasible) sum."""
        return float(value) if value < PENALTY else float("inf")

    # -- the current tour ----------------------------------------------------------------
    def _index(self, tour) -> dict:
        out = {}
        for j, key in enumerate(segment_keys(tour)):
            out[key] = j
            if self.mirror and key[0] == MID:
                out[(MID, key[1][::-1])] = j
        return out

    def set_current(self, tour, duration: float | None = None) -> float:
        """Measure moves from ``tour`` (solved in full, through the evaluator's cache)."""
        tour = tuple(int(v) for v in tour)
        if self.mode == "window":
            ans, a, seg = self._full_profile(tour)
            d = ans.duration
            a_node = None if a is None else {v: float(x) for v, x in zip(tour, a, strict=True)}
            self.current = Current(tour, d, self._index(tour), seg, a_node)
            return d
        if duration is None:
            duration = (self.segment_sum(tour) if self.mode == "segments" and self.uniform
                        else float(self.evaluator.evaluate([tour])[0]))
        self.current = Current(tour, float(duration), self._index(tour) if self.mode != "full"
                               else {})
        return float(duration)

    def _full_profile(self, tour):
        if tour in self._profiles:
            self.evaluator.record(tour, self._profiles[tour][0])
            return self._profiles[tour]
        t0 = time.perf_counter()
        ans, a, seg = self.evaluator.executor.map(solve_profile, [tour])[0]
        self.solve_time += time.perf_counter() - t0
        self.n_full += 1
        out = (Answer(*ans), a, seg)
        self.evaluator.record(tour, out[0])
        if len(self._profiles) > 64:
            self._profiles.pop(next(iter(self._profiles)))
        self._profiles[tour] = out
        return out

    def accept(self, tour) -> float:
        """Make ``tour`` current (one full solve in window mode); returns its certified T."""
        return self.set_current(tour)

    # -- values of moves -----------------------------------------------------------------
    def changed(self, tour) -> list[int]:
        """Positions of the segments of ``tour`` that are not segments of the current tour."""
        cur = self.current.tour
        n = self.n
        diff = [p for p in range(n) if tour[p] != cur[p]]
        if not diff:
            return []
        lo, hi = diff[0], diff[-1]
        keys = self.current.keys
        out = []
        for j in range(max(0, lo - 2), min(n - 1, hi + 2)):
            kind = FIRST if j == 0 else LAST if j == n - 2 else MID
            tup = tour[0:3] if kind == FIRST else tour[n - 3:] if kind == LAST \
                else tour[j - 1:j + 3]
            if (kind, tup) not in keys:
                out.append(j)
        return out

    def kept(self, tours) -> tuple[np.ndarray, np.ndarray]:
        """Which segments of each tour are segments of the current tour, and which, batched.

        Parameters
        ----------
        tours : sequence of B node sequences (n,)

        Returns
        -------
        kept : bool array (B, n - 1)
            Segment ``j`` of tour ``b`` is a segment of the current tour (the same nodes, or
            their mirror image where allowed): ``~kept`` is :meth:`changed`.
        source : int array (B, n - 1)
            Its position in the current tour (meaningless where not kept).
        """
        cur = self.current.tour
        n = self.n
        T = np.asarray(tours, dtype=np.int64).reshape(-1, n)
        pos = np.full(max(int(T.max(initial=0)), max(cur)) + 1, -4 * n, dtype=np.int64)
        pos[list(cur)] = np.arange(n)
        P = pos[T]  # each node's position in the current tour (far away if absent)
        d = np.diff(P, axis=1)  # (B, n - 1)
        fwd, bwd = d == 1, d == -1
        kept = np.zeros((T.shape[0], n - 1), bool)
        source = np.zeros((T.shape[0], n - 1), dtype=np.int64)
        # interior segment j: nodes j-1 .. j+2, consecutive in the current tour
        f = fwd[:, :-2] & fwd[:, 1:-1] & fwd[:, 2:]
        kept[:, 1:-1] = f
        source[:, 1:-1] = P[:, 1:-2]
        if self.mirror:
            b = bwd[:, :-2] & bwd[:, 1:-1] & bwd[:, 2:]
            kept[:, 1:-1] |= b
            source[:, 1:-1] = np.where(b, P[:, 2:-1], source[:, 1:-1])
        c = np.asarray(cur)
        kept[:, 0] = (T[:, :3] == c[:3]).all(axis=1)
        kept[:, -1] = (T[:, -3:] == c[-3:]).all(axis=1)
        source[:, -1] = n - 2
        return kept, source

    def values(self, tours, margin: int | None = None) -> np.ndarray:
        """T (s) of each tour: exact (segments mode, full mode) or an upper bound (window
        mode, with ``margin`` segments on each side of the changed ones, default the
        evaluator's; inf when a window is infeasible with the current knot speeds). Segments
        mode: infeasible segments count :data:`PENALTY` each (see :meth:`true_value`)."""
        tours = [t if type(t) is tuple else tuple(int(v) for v in t) for t in tours]
        if self.mode == "full" or self.current is None:
            return self.evaluator.evaluate(tours)
        self.n_moves += len(tours)
        self.evaluator.n_incremental += len(tours)
        if self.mode == "segments":
            if not self.uniform:  # a segment's class depends on its position: sum them all
                return np.array([self.segment_sum(t) for t in tours])
            return self._segment_values(tours)
        return self._window_values(tours, self.margin if margin is None else int(margin))

    def _segment_values(self, tours) -> np.ndarray:
        cur = self.current
        plans = []
        wanted = []
        for t in tours:
            ch = self.changed(t)
            new = [self._seg_key(j, k) for j, k in ((j, self._key_at(t, j)) for j in ch)]
            old = self._removed(t, ch)
            plans.append((new, old))
            wanted += new + old
        if not self.screen:
            self._solve_segments(wanted)
            return np.array([self._plan_value(new, old) for new, old in plans])
        # screen: greedy reachability times (upper bounds) of the unknown new segments, then
        # the exact programs only for the moves that may improve on them
        self._solve_segments([k for _, old in plans for k in old])
        self._reach_segments([k for new, _ in plans for k in new])
        approx = np.array([self._plan_value(new, old, self.reach_cache) for new, old in plans])
        maybe = np.flatnonzero(approx < cur.duration * (1 + SCREEN_RTOL))
        self._solve_segments([k for i in maybe for k in plans[i][0]])
        out = approx
        for i in maybe:
            out[i] = self._plan_value(*plans[i])
        return out

    def _plan_value(self, new, old, fallback=None) -> float:
        def val(k):
            if k in self.segment_cache or fallback is None:
                return self._seg(k)
            v = fallback[k]
            return v if np.isfinite(v) else PENALTY

        return self.current.duration + sum(val(k) for k in new) - sum(self._seg(k) for k in old)

    def _reach_segments(self, wanted) -> None:
        todo = [k for k in dict.fromkeys(wanted)
                if k not in self.segment_cache and k not in self.reach_cache]
        if not todo:
            return
        items = [(cls[0], tup, cls[1], cls[2], cls[3]) for cls, tup in todo]
        ex = self.evaluator.executor
        n_chunks = max(1, min(len(items) // 16, 2 * ex.workers))
        size = -(-len(items) // n_chunks)
        chunks = [items[i:i + size] for i in range(0, len(items), size)]
        t0 = time.perf_counter()
        vals = [v for part in ex.map(reach_segments, chunks, chunks_per_worker=1) for v in part]
        self.solve_time += time.perf_counter() - t0
        self.n_reach_segments += len(items)
        for k, v in zip(todo, vals, strict=True):
            self.reach_cache[k] = float(v)

    def _key_at(self, tour, j: int) -> tuple:
        n = self.n
        if j == 0:
            return FIRST, tour[0:3]
        if j == n - 2:
            return LAST, tour[n - 3:]
        return MID, tour[j - 1:j + 3]

    def _removed(self, tour, changed: list[int]) -> list[tuple]:
        """Cache keys of the current tour's segments that ``tour`` does not keep."""
        new_keys = {self._key_at(tour, j) for j in range(self.n - 1)} if changed else set()
        cur = self.current.tour
        out = []
        for j in range(self.n - 1):
            key = self._key_at(cur, j)
            if key in new_keys or (self.mirror and key[0] == MID
                                   and (MID, key[1][::-1]) in new_keys):
                continue
            out.append(self._seg_key(j, key))
        return out

    def windows(self, tour, changed: list[int], margin: int | None = None
                ) -> list[tuple[int, int]]:
        """Segment ranges ``[j0, j1)`` of ``tour`` to solve again: changed segments with
        ``margin`` (default the evaluator's) on each side, merged."""
        m, last = self.margin if margin is None else margin, self.n - 1
        out: list[list[int]] = []
        for j in changed:
            a, b = max(0, j - m), min(last, j + m + 1)
            if out and a <= out[-1][1]:
                out[-1][1] = max(out[-1][1], b)
            else:
                out.append([a, b])
        return [(a, b) for a, b in out]

    def _window_values(self, tours, margin: int) -> np.ndarray:
        cur = self.current
        out = np.full(len(tours), np.inf)
        if not np.isfinite(cur.duration) or cur.a_node is None:
            return self.evaluator.evaluate(tours)
        plans, items, full = [], [], []
        n = self.n
        kept_all, source = self.kept(tours)
        for i, t in enumerate(tours):
            ch = np.flatnonzero(~kept_all[i]).tolist()
            if not ch:
                out[i] = cur.duration
                plans.append(None)
                continue
            wins = self.windows(t, ch, margin)
            if sum(b - a for a, b in wins) > self.max_window:
                full.append(i)
                plans.append(None)
                continue
            kept = np.ones(n - 1, bool)
            start = len(items)
            for a, b in wins:
                kept[a:b] = False
                kinds = [FIRST if j == 0 else LAST if j == n - 2 else MID for j in range(a, b)]
                tups = [self._key_at(t, j)[1] for j in range(a, b)]
                a0 = None if a == 0 else cur.a_node[t[a]]
                a1 = None if b == n - 1 else cur.a_node[t[b]]
                items.append((tuple(kinds), tuple(tups), self.count, a0, a1, self.h))
            # the kept segments are segments of the current tour: their times add up
            kept_time = float(cur.seg_time[source[i][kept]].sum())
            plans.append((start, len(items), kept_time, wins))
        self._plans = {}
        if items:
            t0 = time.perf_counter()
            res = self._solve_windows(items)
            self.solve_time += time.perf_counter() - t0
            self.n_window_solves += len(items)
            for i, p in enumerate(plans):
                if p is not None:
                    start, stop, kept_time, wins = p
                    out[i] = kept_time + float(sum(r[0] for r in res[start:stop]))
                    if np.isfinite(out[i]) and res[start][1] is not None:
                        self._plans[tours[i]] = (float(out[i]), wins, res[start:stop])
        if full:
            out[full] = self.evaluator.evaluate([tours[i] for i in full])
        return out

    def adopt(self, tour) -> float:
        """Window mode: make ``tour`` current without a full solve, with the profile its value
        was built from (the current profile outside its windows, the windows' own inside):
        feasible, so its T (returned) is an upper bound on the tour's optimum. Only for a tour
        of the last :meth:`values` batch whose windows were timed by reachability; otherwise
        a full solve (:meth:`accept`)."""
        tour = tuple(int(v) for v in tour)
        plan = self._plans.get(tour)
        if self.mode != "window" or plan is None:
            return self.accept(tour)
        value, wins, res = plan
        cur = self.current
        n = self.n
        seg = np.empty(n - 1)
        inside = np.zeros(n - 1, bool)
        a_node = dict(cur.a_node)
        for (a, b), (_, knot_a, seg_t) in zip(wins, res, strict=True):
            inside[a:b] = True
            seg[a:b] = seg_t
            for p in range(a + 1, b):
                a_node[tour[p]] = float(knot_a[p - a])
        for j in np.flatnonzero(~inside):
            seg[j] = cur.seg_time[cur.keys[self._key_at(tour, j)]]
        self.current = Current(tour, float(seg.sum()), self._index(tour), seg, a_node)
        self.current.lazy = True
        self.n_adopted += 1
        return self.current.duration

    def _solve_windows(self, items) -> list:
        ex = self.evaluator.executor
        if self.window_solver != "reach":
            return [(t, None, None) for t in ex.map(solve_window, items)]
        n_chunks = max(1, min(len(items) // 8, 2 * ex.workers))
        size = -(-len(items) // n_chunks)
        chunks = [items[i:i + size] for i in range(0, len(items), size)]
        out = []
        for part in ex.map(reach_windows, chunks, chunks_per_worker=1):
            out.extend(part)
        return out

    def stats(self) -> dict:
        return {"incremental": self.mode, "incremental_reason": self.reason,
                "move_values": self.n_moves, "segment_solves": self.n_segment_solves,
                "segment_screens": self.n_reach_segments,
                "window_solves": self.n_window_solves, "full_solves": self.n_full,
                "moves_adopted": self.n_adopted,
                "incremental_solve_time": self.solve_time}


__all__ = ["Current", "Incremental", "MODES", "incremental_mode", "segment_keys",
           "solve_profile", "solve_window", "window_path"]
