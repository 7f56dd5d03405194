"""Path segments as independent timing problems: the decomposition behind the exact search.

On the Hermite path (uniform knots) segment ``j`` joins the points at positions ``j`` and
``j + 1`` with tangents from the points at ``j - 1`` and ``j + 2`` (one-sided at the ends), so
it is fixed by four consecutive points of the order (three for the first and the last
segment). Reparametrized to ``sigma`` in [0, 1], ``q_j(sigma) = q(s_j + sigma h)``, its cubic
depends on the points only, not on ``h``: ``q_j(0) = P_j``,
``q_j'(0) = (P_{j+1} - P_{j-1}) / 2`` (or ``P_1 - P_0`` at the start).

With every interior knot speed prescribed, ``a`` is fixed at every knot and every constraint
row of the separable schemes lives on one interval and reads that interval's own segment, while
T sums over intervals: the discretized program separates into one small program per segment
(the interval count the full grid gives that segment, the two knot speeds as boundary speeds;
tool speed does not change under reparametrization). So T(L) is exactly a sum of 4-tuple
segment times. With free knot speeds each segment program is a relaxation of the segment's
share, so the sum is a lower bound on T(L).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...errors import ProblemError, ToptourError
from ...model.path import PiecewiseCubicPath, hermite_coefficients
from ...topp import batch
from ...topp.grid import make_grid
from ...topp.registry import solve_discretization
from ...topp.result import Status
from ...topp.timing import TimingProblem
from ..evaluator import Answer, WorkerState, settled_answers
from ..nodes import NodeSet

#: schemes whose every row reads one interval's own segment (so the program separates)
SEPARABLE_SCHEMES = ("hull", "endpoints", "midpoint", "collocation")
FIRST, MID, LAST = 0, 1, 2
#: a free knot speed in a segment class
FREE = -1.0
_KIND_NAMES = {FIRST: "first", MID: "interior", LAST: "last"}


def segment_coefficients(kind: int, P: np.ndarray) -> np.ndarray:
    """Cubic coefficients in ``sigma`` of segments given by their defining points.

    Parameters
    ----------
    kind : {FIRST, MID, LAST}
    P : array (B, 3, n) for FIRST / LAST, (B, 4, n) for MID
        Joint points (rad): (x, y, z) for the first segment (x -> y, tangent at y from x, z),
        (w, x, y, z) for an interior one (x -> y), (x, y, z) for the last one (y -> z).

    Returns
    -------
    array (B, 4, n)
        ``q(sigma) = sum_j c[:, j] sigma^j``, ``sigma`` in [0, 1].
    """
    P = np.asarray(P, dtype=float)
    if kind == FIRST:
        P0, P1 = P[:, 0], P[:, 1]
        m0, m1 = P[:, 1] - P[:, 0], 0.5 * (P[:, 2] - P[:, 0])
    elif kind == MID:
        P0, P1 = P[:, 1], P[:, 2]
        m0, m1 = 0.5 * (P[:, 2] - P[:, 0]), 0.5 * (P[:, 3] - P[:, 1])
    else:
        P0, P1 = P[:, 1], P[:, 2]
        m0, m1 = 0.5 * (P[:, 2] - P[:, 0]), P[:, 2] - P[:, 1]
    return hermite_coefficients(P0, P1, m0, m1, 1.0)


def segment_problem(problem, coeffs: np.ndarray, v0: float, v1: float) -> TimingProblem:
    """The inner problem of one segment: ``coeffs`` (4, n), tool speeds (m/s) at its ends.

    A free end (``FREE``) gets a placeholder 0 here; :func:`segment_discretization` drops it.
    """
    c = np.asarray(coeffs, dtype=float)
    pts = np.stack([c[0], c.sum(axis=0)])
    path = PiecewiseCubicPath(knots=np.array([0.0, 1.0]), points=pts, coeffs=c[None])
    return TimingProblem(path=path, robot=problem.robot, limits=problem.limits,
                         boundary_speed=(max(v0, 0.0), max(v1, 0.0)))


def segment_discretization(timing: TimingProblem, count: int, scheme: str, v0: float,
                           v1: float):
    """Discretization of a segment problem with the free ends (``FREE``) not prescribed."""
    disc = timing.discretize(count, scheme)
    keep = [i for i, v in enumerate((v0, v1)) if v != FREE]
    if len(keep) < 2:
        disc = dataclasses.replace(disc, fixed_index=disc.fixed_index[keep],
                                   fixed_value=disc.fixed_value[keep])
    return disc


def solve_segment(state: WorkerState, item) -> Answer:
    """Worker task: the :class:`Answer` of one segment ``(kind, nodes, count, v0, v1)``."""
    kind, tup, count, v0, v1 = item
    inner = state.inner
    P = state.nodes.q[list(tup)][None]
    c = segment_coefficients(kind, P)[0]
    try:
        timing = segment_problem(state.problem, c, v0, v1)
        disc = segment_discretization(timing, count, inner.scheme, v0, v1)
        r = solve_discretization(disc, inner.entry, inner.option_dict)
    except ToptourError as exc:
        return Answer(float("inf"), Status.INVALID, f"segment: {type(exc).__name__}: {exc}")
    return Answer.of(r)


_UNIT = np.array([0.0, 1.0])


def segment_batch(coeffs) -> batch.CubicBatch:
    """Segment programs' cubics ``coeffs`` (B, 4, n) in sigma as one-piece paths on [0, 1]."""
    return batch.CubicBatch(np.asarray(coeffs, dtype=float)[:, None], _UNIT)


def segment_prescribed(count: int, v0: float, v1: float):
    """The prescribed speeds of a segment program (:func:`segment_discretization`): each end
    whose speed is not ``FREE``, as (grid index, m/s, name)."""
    ends = [(0, v0, "boundary_speed[0]"), (count, v1, "boundary_speed[1]")]
    keep = [(i, max(v, 0.0), n) for i, v, n in ends if v != FREE]
    return (np.array([k[0] for k in keep], dtype=int), np.array([k[1] for k in keep]),
            tuple(k[2] for k in keep))


def solve_segments(state: WorkerState, items) -> list[Answer]:
    """Worker task: the :class:`Answer` of each segment of a chunk (as :func:`solve_segment`).

    Runs of items of one class (kind, count, speeds) are timed together by
    :func:`toptour.topp.batch.solve_batch`; what it does not settle (and every item, where the
    batch does not apply: another scheme or solver) goes through :func:`solve_segment`.
    """
    inner = state.inner
    limits = state.problem.limits
    out: list = [None] * len(items)
    if batch.unsupported(limits, inner.scheme, inner.entry) is None:
        opts = inner.entry.make_options(inner.option_dict)
        start = 0
        while start < len(items):
            kind, _, count, v0, v1 = items[start]
            stop = start
            while stop < len(items) and (items[stop][0], *items[stop][2:]) == (kind, count,
                                                                              v0, v1):
                stop += 1
            P = state.nodes.q[np.array([it[1] for it in items[start:stop]])]
            res = batch.solve_batch(state.problem.robot, limits,
                                    segment_batch(segment_coefficients(kind, P)),
                                    make_grid(_UNIT, count), segment_prescribed(count, v0, v1),
                                    opts)
            out[start:stop] = settled_answers(res)
            start = stop
    return [a if a is not None else solve_segment(state, it)
            for a, it in zip(out, items, strict=True)]


def segment_items(problem, tour, n_grid: int, free_knots: bool) -> list[tuple]:
    """The segment programs ``(kind, nodes, count, v0, v1)`` of one tour (node sequence)."""
    t = [int(v) for v in tour]
    n = len(t)
    if n < 3:
        raise ProblemError(f"order: segment decomposition needs at least 3 points, got {n}")
    items = []
    for j, (kind, count, v0, v1) in enumerate(segment_classes(problem, n_grid, free_knots)):
        tup = t[0:3] if kind == FIRST else t[n - 3:] if kind == LAST else t[j - 1:j + 3]
        items.append((kind, tuple(tup), count, v0, v1))
    return items


def segment_times(problem, order, configs=None, n_grid: int = 200, scheme: str | None = None,
                  free_knots: bool = False, options: dict | None = None) -> np.ndarray:
    """Time (s) of each segment program of one order, shape (n_c - 1,); inf if infeasible.

    With prescribed knot speeds their sum is the order's T (the discretized program
    separates); with ``free_knots`` (or rest to rest) it is a lower bound on T.
    """
    from ...topp.registry import InnerSettings
    from ..problem import check_order

    nodes = NodeSet.of(problem)
    tour = nodes.tour(check_order(order, problem.n_points), configs)
    inner = InnerSettings.create("convex", n_grid, scheme, **(options or {}))
    state = WorkerState(problem=problem, inner=inner, nodes=nodes)
    free = free_knots or problem.knot_speed is None
    items = segment_items(problem, tour, n_grid, free)
    return np.array([solve_segment(state, it)[0] for it in items])


def segment_classes(problem, n_grid: int, free_knots: bool) -> list[tuple]:
    """Per segment j: (kind, interval count, speed at its start, speed at its end)."""
    n = problem.n_points
    counts = np.diff(make_grid(np.linspace(0.0, 1.0, n), n_grid).knot_index)
    knots = [float(problem.boundary_speed[0])]
    if problem.knot_speed is None or free_knots:
        knots += [FREE] * (n - 2)
    else:
        knots += np.broadcast_to(np.asarray(problem.knot_speed, float), (n - 2,)).tolist()
    knots.append(float(problem.boundary_speed[1]))
    out = []
    for j in range(n - 1):
        kind = FIRST if j == 0 else LAST if j == n - 2 else MID
        out.append((kind, int(counts[j]), knots[j], knots[j + 1]))
    return out


def _mirror(cls: tuple) -> tuple:
    kind, count, v0, v1 = cls
    return ({FIRST: LAST, MID: MID, LAST: FIRST}[kind], count, v1, v0)


def _tuples(groups: np.ndarray, k: int) -> np.ndarray:
    """Every k-tuple of nodes with pairwise different groups, shape (B, k)."""
    M = groups.size
    idx = np.indices((M,) * k).reshape(k, -1).T
    g = groups[idx]
    ok = np.ones(idx.shape[0], bool)
    for a in range(k):
        for b in range(a + 1, k):
            ok &= g[:, a] != g[:, b]
    return idx[ok]


