"""Lower bounds on the least traversal time over *every* order of a problem's points.

A search result's ``lower_bound`` and ``gap = (T - bound) / T`` say how far from optimal its
answer can be. The bound is the largest of those that apply (each is valid for the discretized
problem, for every order and configuration choice):

``"segments"`` (small problems: at most ``max_tuple_solves`` segment programs)
    The exact search's relaxation (:mod:`toptour.tour.exact`): every 4-point segment program
    with free knot speeds is a relaxation of that segment's share of T, so the least sum of
    segment bounds over all orders (the dynamic program over (visited set, last three)) is a
    lower bound; with prescribed knot speeds it is the optimum itself.
``"legs"`` (joint speed or tool speed limits)
    Any motion from point x to point y takes at least
    ``c(x, y) = max(max_j |q_y,j - q_x,j| / qd_max,j,  |p_y - p_x| / v_tool)``: a joint cannot
    cover its displacement faster than its speed limit, the tool not its straight-line distance
    faster than its speed limit (limits as certified: within ``1 + DENSE_TOL`` of the limit on
    the dense resampling, so the limits are taken that much larger). The least open path over
    ``c`` is bounded from below by the Held-Karp 1-tree bound (subgradient ascent on node
    penalties), with a dummy node closing the path into a tour.

``"energy"`` (the planar arm, textbook model, rest to rest, torque limits)
    Coriolis forces do no work, so the kinetic energy ``K = qd' M qd / 2`` changes at the
    rate ``qd' (tau - g)``; with ``|M^(-1/2) (tau - g)| <= G`` (the torque box, 0.5% slack for
    the certificate, the largest gravity load, the least eigenvalue ``lambda`` of ``M`` over
    every posture), the speed in the inertia metric grows at most at rate ``G`` from rest and
    falls at most at that rate to rest, so a path of length ``L`` in that metric takes
    ``T >= 2 sqrt(L / G)``, with ``L >= sqrt(lambda)`` times the joint-space length of the
    order, at least the Held-Karp bound of the least open path over joint distances.

There is no bound of the second kind for a robot limited by torque alone: along a path close
to a geodesic of its inertia the arm can move arbitrarily fast, so no leg has a time bound
that does not depend on the path's shape, i.e. on the four points of its Hermite segment; a
bound over all 4-point segment programs costs O(n^4) of them, which is why ``"segments"``
applies to small problems only. The energy bound holds for any number of points but allows
that arbitrarily fast motion too, so it is weak (a few per cent of T on random planar tours):
it says little more than that T is positive.
"""

from __future__ import annotations

import time

import numpy as np

from ..constraints.limits import ToolSpeedLimit, VelocityLimit
from ..errors import ProblemError
from ..topp.certify import DENSE_TOL


def leg_costs(problem, nodes) -> np.ndarray | None:
    """Least time (s) of any motion between two nodes under the speed limits, (M, M); None
    when the problem has neither joint nor tool speed limits."""
    q = nodes.q
    out = None
    slack = 1.0 + DENSE_TOL
    for c in problem.limits.constraints:
        if isinstance(c, VelocityLimit):
            d = q[None, :, :] - q[:, None, :]  # d[x, y] = q_y - q_x
            vmax = np.where(d >= 0, c.upper, -c.lower) * slack
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(np.abs(d) > 0, np.abs(d) / vmax, 0.0)
            cost = t.max(axis=2)
        elif isinstance(c, ToolSpeedLimit):
            p = np.asarray(problem.robot.forward_kinematics(q))
            cost = np.linalg.norm(p[None, :, :] - p[:, None, :], axis=2) / (c.v_max * slack)
        else:
            continue
        out = cost if out is None else np.maximum(out, cost)
    return out


def energy_bound(problem, nodes, deadline=None) -> float | None:
    """The energy bound (s) above, or None where it does not apply (see the module)."""
    from ..model.planar import PlanarTwoLink

    robot = problem.robot
    if not isinstance(robot, PlanarTwoLink) or robot.model != "textbook" or any(
            v != 0 for v in problem.boundary_speed):
        return None
    tau = None
    for c in problem.limits.constraints:
        if c.family == "torque":
            tau = np.maximum(np.abs(c.lower), np.abs(c.upper))
    if tau is None or not np.all(np.isfinite(tau)):
        return None
    # least eigenvalue of M over cos(q2) in [-1, 1]: a fine sampling less a Lipschitz margin
    cq = np.linspace(-1.0, 1.0, 20001)
    b = robot.m2 * robot.l1 * robot.l2
    a11 = (robot.m1 + robot.m2) * robot.l1**2 + robot.m2 * robot.l2**2 + 2 * b * cq
    a12 = robot.m2 * robot.l2**2 + b * cq
    a22 = np.full_like(cq, robot.m2 * robot.l2**2)
    tr, det = a11 + a22, a11 * a22 - a12**2
    lam = 0.5 * (tr - np.sqrt(np.maximum(tr**2 - 4 * det, 0.0)))
    lam_min = float(lam.min()) - 2.5 * b * (cq[1] - cq[0])  # |d lambda / d cos q2| <= 2.3 b
    if lam_min <= 0:
        return None
    g = robot.g
    g_max = g * np.hypot((robot.m1 + robot.m2) * robot.l1 + robot.m2 * robot.l2,
                         robot.m2 * robot.l2)
    G = (float(np.linalg.norm(tau * (1.0 + DENSE_TOL))) + g_max) / np.sqrt(lam_min)
    n = nodes.n_points
    D = np.linalg.norm(nodes.q[:, None, :] - nodes.q[None, :, :], axis=2)
    Dp = np.full((n, n), np.inf)
    np.minimum.at(Dp, (nodes.point[:, None], nodes.point[None, :]), D)
    np.fill_diagonal(Dp, 0.0)
    length = np.sqrt(lam_min) * held_karp_path(Dp, deadline=deadline)
    return 2.0 * float(np.sqrt(length / G))


def _mst(W: np.ndarray) -> tuple[float, np.ndarray]:
    """Minimum spanning tree of a dense symmetric matrix (finite off the diagonal): weight and
    degrees (scipy's, on the weights shifted to be positive, which changes no tree's rank)."""
    from scipy.sparse.csgraph import minimum_spanning_tree

    m = W.shape[0]
    off = ~np.eye(m, dtype=bool)
    shift = 1.0 - float(W[off].min())
    tree = minimum_spanning_tree(np.where(off, W + shift, 0.0)).tocoo()
    deg = np.bincount(tree.row, minlength=m) + np.bincount(tree.col, minlength=m)
    return float(tree.data.sum()) - (m - 1) * shift, deg


def held_karp_path(C: np.ndarray, iterations: int = 200, deadline: float | None = None
                   ) -> float:
    """Held-Karp lower bound (s) on the least open Hamiltonian path over the symmetric costs
    ``C`` (m, m): 1-trees of the path closed by a dummy node at cost 0 to every node, with
    node penalties by subgradient ascent."""
    C = np.minimum(C, C.T)
    m = C.shape[0]
    big = C[np.isfinite(C)]
    C = np.where(np.isfinite(C), C, (float(big.max()) if big.size else 1.0) * (m + 1) + 1.0)
    if m < 2:
        return 0.0
    if m == 2:
        return float(C[0, 1])
    pi = np.zeros(m)
    best = -np.inf
    fin = C[np.isfinite(C) & ~np.eye(m, dtype=bool)]
    step = 0.1 * (float(np.median(fin)) if fin.size else 1.0)
    no_gain = 0
    for _ in range(iterations):
        W = C + pi[:, None] + pi[None, :]
        np.fill_diagonal(W, np.inf)
        w, deg = _mst(W)
        two = np.argsort(pi, kind="stable")[:2]  # the dummy's two cheapest edges: 0 + pi
        deg = deg.copy()
        deg[two] += 1
        value = w + float(pi[two].sum()) - 2.0 * float(pi.sum())
        if value > best + 1e-12 * abs(best if np.isfinite(best) else 1.0):
            best, no_gain = value, 0
        else:
            no_gain += 1
            if no_gain >= 10:
                step *= 0.5
                no_gain = 0
        g = deg - 2
        if not g.any() or step < 1e-9 or (deadline is not None
                                             and time.perf_counter() > deadline):
            break
        pi += step * g
    return max(float(best), 0.0)


def lower_bound(evaluator, budget=None, max_tuple_solves: int = 12_000) -> tuple:
    """(bound (s) or None, details): the best of the bounds above that apply."""
    problem, nodes = evaluator.problem, evaluator.nodes
    t0 = time.perf_counter()
    info: dict = {"bound_kinds": {}}
    best = None
    deadline = None
    if budget is not None and budget.time_limit is not None:
        deadline = time.perf_counter() + 0.2 * budget.remaining()
    # legs: speed limits, combined by Held-Karp
    C = leg_costs(problem, nodes)
    if C is not None:
        n = nodes.n_points
        Cp = np.full((n, n), np.inf)
        np.minimum.at(Cp, (nodes.point[:, None], nodes.point[None, :]), C)
        np.fill_diagonal(Cp, 0.0)
        v = held_karp_path(Cp, deadline=deadline)
        info["bound_kinds"]["legs"] = v
        best = v
    v = energy_bound(problem, nodes, deadline=deadline)
    if v is not None:
        info["bound_kinds"]["energy"] = v
        best = v if best is None else max(best, v)
    # segments: the exact search's relaxation, for small problems
    M = nodes.n_nodes
    if M**4 <= max_tuple_solves * 1.0 and problem.n_points >= 4:
        v = _segment_bound(evaluator, budget)
        if v is not None:
            info["bound_kinds"]["segments"] = v
            best = v if best is None else max(best, v)
    if "segments" not in info["bound_kinds"]:
        info["bound_note"] = ("torque limits alone give no leg a time bound; the segment "
                              f"bound would need O(n^4) = {M**4} segment programs")
    info["bound"] = max(info["bound_kinds"], key=info["bound_kinds"].get) \
        if info["bound_kinds"] else None
    info["bound_time"] = time.perf_counter() - t0
    return best, info


def _segment_bound(evaluator, budget):
    from .exact import best_order, build_tables, check_exact, completion_table

    try:
        check_exact(evaluator.problem, evaluator.inner, 2e8, evaluator.nodes.n_nodes)
    except ProblemError:
        return None
    tables = build_tables(evaluator, free_knots=evaluator.problem.knot_speed is None,
                          budget=budget)
    if tables is None:  # the budget ran out
        return None
    H = completion_table(tables, evaluator.nodes.point, budget=budget)
    if H is None:
        return None
    value, _ = best_order(tables, H, evaluator.nodes.point)
    return float(value) if np.isfinite(value) else None


__all__ = ["energy_bound", "held_karp_path", "leg_costs", "lower_bound"]
