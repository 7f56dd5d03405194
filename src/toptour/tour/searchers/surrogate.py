"""Cheap pairwise surrogates of the traversal time, solved as an open-path TSP.

Costs between nodes (points, or (point, configuration) pairs):

``"joint"``
    Euclidean joint-space distance (rad).
``"tool"``
    Cartesian distance of the tool positions (m).
``"time"``
    An estimate of each leg's time (s): the rest-to-rest minimum time of the straight
    joint-space move between the two nodes (:func:`rest_leg_times`: bang-bang, or
    trapezoidal under speed limits, with the acceleration the problem's limits allow at rest
    at a few points along the line). Unlike joint distance it weighs each joint by what moving
    it costs (inertia, gravity load, torque, speed and acceleration limits), and it grows
    like the square root of the distance, as short rest-to-rest moves do.
``"segment"``
    A per-leg lower bound on time (s): the least time of the segment between the two nodes
    over every choice of the neighbours that fix its tangents, from the segment programs of
    :mod:`toptour.tour.exact` (free knot speeds rest to rest, the prescribed ones
    otherwise). Costs one segment solve per 4-tuple of nodes.

The open path minimizing the summed cost is found by LKH through ``elkai`` (a dummy node at
distance 0 from all closes the path into a tour; LKH takes integer weights, so the costs are
scaled to integers up to 10^6). With several configurations per point the order is found on
the least cost over configurations and the configurations by dynamic programming along the
order, alternately, until neither changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._validate import as_choice
from ...errors import ProblemError
from ..moves import moves
from .base import BudgetOptions, Outcome, Searcher, register

COSTS = ("joint", "tool", "time", "segment")
#: the "segment" surrogate solves every 4-tuple of nodes: refused above this many
MAX_SEGMENT_TUPLES = 2e6
#: finite costs are scaled to integers up to this for LKH
_SCALE = 10**6


def cost_matrix(evaluator, kind: str = "joint", progress=None,
                budget=None) -> tuple[np.ndarray, dict]:
    """Pairwise surrogate costs between nodes, shape (M, M); inf between nodes of one point."""
    nodes = evaluator.nodes
    problem = evaluator.problem
    info: dict = {"surrogate": kind}
    if kind == "joint":
        D = np.linalg.norm(nodes.q[:, None, :] - nodes.q[None, :, :], axis=2)
    elif kind == "tool":
        p = problem.robot.forward_kinematics(nodes.q)
        D = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    elif kind == "time":
        D = rest_leg_times(problem, nodes)
        if D is None:
            info["surrogate"] = "joint (no first- or second-order limits to time legs by)"
            D, _ = cost_matrix(evaluator, "joint")
    elif kind == "segment":
        from ..exact import build_tables, check_exact

        check_exact(problem, evaluator.inner, np.inf, nodes.n_nodes)
        if nodes.n_nodes**4 > MAX_SEGMENT_TUPLES:
            raise ProblemError(
                f"surrogate='segment': {nodes.n_nodes} nodes need about {nodes.n_nodes**4:.3g} "
                f"segment programs (more than {MAX_SEGMENT_TUPLES:.0e}); use method='scalable'")
        tables = build_tables(evaluator, free_knots=problem.knot_speed is None,
                              progress=progress, budget=budget)
        if tables is None:  # out of time: fall back on joint distance
            info["surrogate"] = "joint (the time limit ran out while solving segments)"
            return cost_matrix(evaluator, "joint")
        D = np.minimum(tables.first.min(axis=2), tables.last.min(axis=0))
        for m in tables.mid:
            D = np.minimum(D, m.min(axis=(0, 3)))
        info["segment_solves"] = tables.n_solves
    else:
        raise ProblemError(f"surrogate: unknown value {kind!r}; choose one of {list(COSTS)}")
    D = np.array(D, dtype=float)
    same = nodes.point[:, None] == nodes.point[None, :]
    D[same] = np.inf
    return D, info


#: points along a leg (fractions of it) where the limits are read by :func:`rest_leg_times`
LEG_SAMPLES = (0.0, 0.25, 0.5, 0.75, 1.0)
#: :func:`rest_leg_times` evaluates the limits at this many points at a time
_LEG_CHUNK = 200_000


def rest_leg_times(problem, nodes, samples=LEG_SAMPLES) -> np.ndarray | None:
    """Estimated time (s) of each leg between two nodes, (M, M) (0 on the diagonal): the
    straight joint-space move ``q(s) = q_x + s (q_y - q_x)``, ``s`` from 0 to 1, from rest to
    rest, with the path acceleration ``b = sddot`` bounded by the problem's first- and
    second-order limits read at ``a = sdot^2 = 0`` (no velocity-dependent terms) and the
    path speed bounded by its first-order limits, each the least over ``samples`` along the
    line: ``sqrt(2 (1/b_acc + 1/b_dec))`` (bang-bang), or the trapezoidal time where the speed
    bound is reached. An estimate for ordering, not a bound: the path is not straight, and it
    need not stop at the points. None when the problem has no such limits."""
    from ...constraints.base import PathData
    from ...topp.batch import CubicBatch

    limits = problem.limits
    if not limits.timing_constraints:
        return None
    q = np.asarray(nodes.q, dtype=float)
    M, n = q.shape
    i, j = np.triu_indices(M, 1)
    P = i.size
    s = np.asarray(samples, dtype=float)
    K = s.size
    acc, dec, cap = np.full(P, np.inf), np.full(P, np.inf), np.full(P, np.inf)
    step = max(1, _LEG_CHUNK // K)
    for c0 in range(0, P, step):
        sl = slice(c0, min(P, c0 + step))
        B = sl.stop - sl.start
        coeffs = np.zeros((B, 1, 4, n))
        coeffs[:, 0, 0] = q[i[sl]]
        coeffs[:, 0, 1] = q[j[sl]] - q[i[sl]]
        rows = limits.rows(PathData(CubicBatch(coeffs, np.array([0.0, 1.0])), problem.robot,
                                    np.tile(s, B), np.repeat(np.arange(B), K)))
        if not rows.n_rows:
            return None
        A, Bc = rows.A.reshape(B, K, -1), rows.B.reshape(B, K, -1)
        lo, hi = rows.lo.reshape(B, K, -1), rows.hi.reshape(B, K, -1)
        first = (rows.orders == 1)[None, None, :] | (Bc == 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            # b > 0 (accelerating): B b <= hi where B > 0, B b >= lo where B < 0
            up = np.where(Bc > 0, hi / Bc, np.where(Bc < 0, lo / Bc, np.inf))
            down = np.where(Bc > 0, -lo / Bc, np.where(Bc < 0, -hi / Bc, np.inf))
            vmax = np.where(first & (A > 0), hi / A, np.inf)
        up, down = np.where(first, np.inf, up), np.where(first, np.inf, down)
        acc[sl] = np.nanmin(up, axis=(1, 2))
        dec[sl] = np.nanmin(down, axis=(1, 2))
        cap[sl] = np.nanmin(vmax, axis=(1, 2))
    tiny = 1e-12
    acc, dec, cap = np.maximum(acc, tiny), np.maximum(dec, tiny), np.maximum(cap, tiny)
    inv = 1.0 / acc + 1.0 / dec  # 0 without second-order limits
    with np.errstate(divide="ignore", invalid="ignore"):
        peak2 = np.where(inv > 0, 2.0 / inv, np.inf)  # sdot^2 at the bang-bang switch
        v = np.sqrt(cap)
        t = np.where(peak2 <= cap, np.sqrt(2.0 * inv), 1.0 / v + 0.5 * v * inv)
    t = np.where(np.isfinite(t), t, np.inf)
    if not np.isfinite(t).any():
        return None
    D = np.zeros((M, M))
    D[i, j] = t
    D[j, i] = t
    return D


def path_cost(D: np.ndarray, seq) -> float:
    seq = list(seq)
    return float(sum(D[a, b] for a, b in zip(seq[:-1], seq[1:], strict=True)))


def _to_int(D: np.ndarray) -> np.ndarray:
    fin = np.isfinite(D)
    top = D[fin].max() if fin.any() else 1.0
    scale = _SCALE / top if top > 0 else 1.0
    W = np.where(fin, np.rint(D * scale), 0).astype(np.int64)
    big = int(W.max()) * (D.shape[0] + 1) + 1
    W[~fin] = big
    return W


def open_path_tsp(D: np.ndarray, runs: int = 10, solver: str = "auto") -> list[int]:
    """Order of 0..m-1 (an open path, free ends) with least ``sum D[o_i, o_{i+1}]``.

    ``solver="elkai"`` (LKH), ``"own"`` (nearest neighbour from every start, then 2-opt and
    or-opt on the matrix) or ``"auto"`` (elkai when installed). Both are deterministic.
    """
    m = D.shape[0]
    if m <= 3:
        import itertools

        best = min(itertools.permutations(range(m)), key=lambda s: path_cost(D, s))
        return list(best)
    if solver in ("auto", "elkai"):
        try:
            import elkai
        except ImportError:
            if solver == "elkai":
                raise
            solver = "own"
        else:
            W = np.zeros((m + 1, m + 1), dtype=np.int64)
            W[:m, :m] = _to_int(D)
            np.fill_diagonal(W, 0)
            tour = elkai.DistanceMatrix(W.tolist()).solve_tsp(runs=runs)[:-1]
            i = tour.index(m)
            seq = tour[i + 1:] + tour[:i]
            return [int(v) for v in seq]
    if solver != "own":
        raise ProblemError(f"solver: unknown value {solver!r}; choose 'auto', 'elkai', 'own'")
    return _own_tsp(D)


def _own_tsp(D: np.ndarray) -> list[int]:
    m = D.shape[0]
    best, best_c = None, np.inf
    for start in range(m):
        seq, left = [start], set(range(m)) - {start}
        while left:
            a = seq[-1]
            b = min(left, key=lambda j: (D[a, j], j))
            seq.append(b)
            left.remove(b)
        seq = _improve(D, seq)
        c = path_cost(D, seq)
        if c < best_c - 1e-12:
            best, best_c = seq, c
    return best


def _improve(D: np.ndarray, seq: list[int]) -> list[int]:
    """2-opt (segment reversal) and or-opt (blocks of 1-3) on an open path, to a local optimum."""
    cur, cur_c = tuple(seq), path_cost(D, seq)
    improved = True
    while improved:
        improved = False
        for c in moves(cur, swaps=False):
            cc = path_cost(D, c)
            if cc < cur_c - 1e-12 * max(1.0, abs(cur_c)):
                cur, cur_c, improved = c, cc, True
                break
    return list(cur)


def choose_configs(D: np.ndarray, nodes, order) -> tuple[int, ...]:
    """Best node of each point along a fixed point order (dynamic programming on ``D``)."""
    layers = [list(range(nodes.offset[p], nodes.offset[p + 1])) for p in order]
    cost = np.zeros(len(layers[0]))
    back = []
    for prev, cur in zip(layers[:-1], layers[1:], strict=True):
        tot = cost[:, None] + D[np.ix_(prev, cur)]
        back.append(np.argmin(tot, axis=0))
        cost = tot.min(axis=0)
    j = int(np.argmin(cost))
    picks = [j]
    for b in reversed(back):
        j = int(b[j])
        picks.append(j)
    picks.reverse()
    return tuple(int(layers[i][k]) for i, k in enumerate(picks))


def surrogate_tour(evaluator, kind: str = "joint", progress=None, runs: int = 10,
                   solver: str = "auto", budget=None) -> tuple[tuple[int, ...], dict]:
    """A tour (node sequence) minimizing the surrogate, and details (costs, solver)."""
    D, info = cost_matrix(evaluator, kind, progress, budget=budget)
    nodes = evaluator.nodes
    n = nodes.n_points
    if not nodes.multi:
        tour = tuple(open_path_tsp(D, runs=runs, solver=solver))
    else:
        # point-level costs: the least over configurations, then alternate
        Dp = np.full((n, n), np.inf)
        for i in range(n):
            for j in range(n):
                if i != j:
                    blk = D[nodes.offset[i]:nodes.offset[i + 1],
                            nodes.offset[j]:nodes.offset[j + 1]]
                    Dp[i, j] = blk.min()
        order = open_path_tsp(Dp, runs=runs, solver=solver)
        tour = choose_configs(D, nodes, order)
        for _ in range(5):
            chosen = np.array(sorted(tour, key=lambda v: nodes.point[v]))
            sub = D[np.ix_(chosen, chosen)]
            order = open_path_tsp(sub, runs=runs, solver=solver)
            new = choose_configs(D, nodes, order)
            if path_cost(D, new) >= path_cost(D, tour) - 1e-12:
                break
            tour = new
    info["surrogate_cost"] = path_cost(D, tour)
    return tuple(int(v) for v in tour), info


@dataclass(frozen=True)
class SurrogateOptions(BudgetOptions):
    """The surrogate's pairwise cost: ``"joint"``, ``"tool"`` or ``"segment"``."""

    surrogate: str = "joint"

    def __post_init__(self):
        super().__post_init__()
        as_choice("surrogate", self.surrogate, COSTS)


def _run(ctx, options: SurrogateOptions) -> Outcome:
    tour, info = surrogate_tour(ctx.evaluator, options.surrogate, progress=ctx.progress,
                                budget=ctx.budget)
    info["start"] = f"surrogate ({options.surrogate})"
    T = float(ctx.evaluator.evaluate([tour])[0])
    return Outcome(tour=tour, best=T, extra=info,
                   history=[{"stage": "surrogate",
                             "evaluations": ctx.evaluator.n_evaluations, "best": T}])


register(Searcher(name="surrogate", run=_run, options=SurrogateOptions,
                  description="open-path TSP (LKH via elkai) on joint distance, tool distance, "
                              "estimated leg times or per-leg time bounds, evaluated once"))
