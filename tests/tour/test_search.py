"""Tour search: GA, local search, surrogate, exact search, cache and parallel evaluation."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from conftest import KNOT_FEASIBLE_ORDER

import toptour
from toptour import ProblemError, TraversalProblem
from toptour.tour import (
    NodeSet,
    make_evaluator,
    reversal_symmetry,
    segment_symmetry,
)
from toptour.tour.exact import (
    FIRST,
    LAST,
    MID,
    build_tables,
    segment_coefficients,
    segment_times,
)
from toptour.tour.moves import neighbours
from toptour.tour.searchers.ga import mutants

N_SMALL = 60  # grid intervals for the small instances (divisible by 5 and 6 segments)


def small(n: int, knot_speed=None, **kw) -> TraversalProblem:
    """The first n of the paper's points (textbook model, elbow +1)."""
    base = toptour.paper_example()
    return TraversalProblem(base.robot, base.points[:n], torque_limit=140.0,
                            knot_speed=knot_speed, task_points=base.task_points[:n], **kw)


def brute_force_tables(tables, nodes) -> tuple[float, tuple]:
    """Least segment sum over every order (one node per point), by enumeration."""
    best, arg = np.inf, None
    n = nodes.n_points
    for conf in nodes.all_configs():
        for perm in itertools.permutations(range(n)):
            t = nodes.tour(perm, conf)
            v = tables.order_time(t)
            if v < best:
                best, arg = v, t
    return best, arg


# -- the decomposition ------------------------------------------------------------------------
def test_segment_coefficients_are_the_hermite_segments(paper):
    rng = np.random.default_rng(1)
    order = rng.permutation(11)
    path = paper.joint_path(order)
    P = paper.points[order]
    h = 1.0 / 10
    scale = (h ** np.arange(4))[:, None]
    for j in range(10):
        kind = FIRST if j == 0 else LAST if j == 9 else MID
        pts = P[0:3] if kind == FIRST else P[8:11] if kind == LAST else P[j - 1:j + 3]
        c = segment_coefficients(kind, pts[None])[0]
        np.testing.assert_allclose(c, path.coeffs[j] * scale, rtol=0, atol=1e-12)


def test_segment_times_sum_to_full_time_with_knot_speeds(paper_knots):
    # KNOT_FEASIBLE_ORDER, the optimum found by exact search and an order a GA run found
    for order in (KNOT_FEASIBLE_ORDER, [4, 3, 5, 9, 10, 8, 0, 7, 1, 2, 6],
                  [4, 3, 5, 9, 10, 8, 0, 1, 2, 6, 7]):
        full = paper_knots.evaluate(order).duration
        seg = segment_times(paper_knots, order)
        assert np.isfinite(full)
        assert seg.sum() == pytest.approx(full, rel=1e-6)
        rev = paper_knots.evaluate(order[::-1]).duration
        assert rev == pytest.approx(full, rel=1e-7)


def test_infeasible_iff_some_segment_is(paper_knots):
    rng = np.random.default_rng(2)
    for _ in range(6):
        order = rng.permutation(11)
        full = paper_knots.evaluate(order, n_grid=100)
        seg = segment_times(paper_knots, order, n_grid=100)
        assert full.success == bool(np.isfinite(seg).all())
        if full.success:
            assert seg.sum() == pytest.approx(full.duration, rel=1e-6)


def test_free_knot_segment_times_bound_the_full_time(paper):
    rng = np.random.default_rng(3)
    for _ in range(5):
        order = rng.permutation(11)
        T = paper.evaluate(order).duration
        lb = segment_times(paper, order).sum()
        assert lb <= T * (1 + 1e-8)
        assert lb > 0.5 * T  # not a vacuous bound


# -- exact search equals brute force ----------------------------------------------------------
@pytest.mark.parametrize("n", [6, 7])
def test_exact_with_knot_speeds_equals_brute_force(n):
    prob = small(n, knot_speed=1.0)
    ev, _ = make_evaluator(prob, n_grid=N_SMALL, workers=1)
    tables = build_tables(ev, free_knots=False)
    brute, arg = brute_force_tables(tables, ev.nodes)
    res = toptour.search(prob, method="exact", n_grid=N_SMALL, workers=1)
    assert res.status == "optimal" and res.gap == 0.0
    assert res.duration == pytest.approx(brute, rel=1e-7)
    # the tables are not circular: check orders against the full inner problem
    rng = np.random.default_rng(n)
    checks = [arg, tuple(res.order)] + [tuple(rng.permutation(n)) for _ in range(6)]
    for t in checks:
        full = prob.evaluate(list(t), n_grid=N_SMALL).duration
        tab = tables.order_time(t)
        if np.isfinite(full) or np.isfinite(tab):
            assert full == pytest.approx(tab, rel=1e-6)
    if n == 6:  # full brute force over every order
        ex = toptour.search(prob, method="exhaustive", n_grid=N_SMALL, workers=1)
        assert ex.duration == pytest.approx(res.duration, rel=1e-7)
        assert ex.n_distinct == math.factorial(n) // 2


@pytest.mark.parametrize("n, n_grid, workers", [
    (6, N_SMALL, 1), pytest.param(7, 30, 2, marks=pytest.mark.slow)])
def test_exact_rest_to_rest_equals_exhaustive(n, n_grid, workers):
    prob = small(n)
    ex = toptour.search(prob, method="exhaustive", n_grid=n_grid, workers=workers)
    bb = toptour.search(prob, method="exact", n_grid=n_grid, workers=workers)
    assert ex.status == bb.status == "optimal"
    assert bb.duration == pytest.approx(ex.duration, rel=1e-7)
    assert bb.gap is not None and 0.0 <= bb.gap <= 1e-6
    assert bb.extra["root_lower_bound"] <= bb.duration
    assert bb.n_distinct < ex.n_distinct  # the bound pruned most orders


def test_exact_budget_reports_a_gap():
    prob = small(7)
    res = toptour.search(prob, method="exact", n_grid=N_SMALL, workers=1, max_evaluations=1,
                         batch=1)
    assert res.n_distinct == 1
    assert res.status == "feasible"
    lb = res.extra["bnb_lower_bound"]
    assert res.gap == pytest.approx((res.duration - lb) / res.duration)
    assert res.gap > 0


def test_exact_refuses_coupled_settings():
    prob = small(5)
    with pytest.raises(ProblemError, match="scheme 'interpolation'"):
        toptour.search(prob, method="exact", n_grid=40, workers=1, scheme="interpolation")
    cubic = small(5, path="cubic")
    with pytest.raises(ProblemError, match="Hermite"):
        toptour.search(cubic, method="exact", n_grid=40, workers=1)


# -- GA -------------------------------------------------------------------------------------
def test_mutation_operators():
    t = np.arange(8)
    flip, swap, slide = mutants(t, 2, 5)
    assert flip.tolist() == [0, 1, 5, 4, 3, 2, 6, 7]
    assert swap.tolist() == [0, 1, 5, 3, 4, 2, 6, 7]
    assert slide.tolist() == [0, 1, 3, 4, 5, 2, 6, 7]


def test_ga_reproducible_and_serial_equals_parallel():
    prob = small(7)
    kw = dict(method="ga", n_grid=N_SMALL, pop_size=12, max_gen=6, seed=5)
    a = toptour.search(prob, workers=1, **kw)
    b = toptour.search(prob, workers=1, **kw)
    c = toptour.search(prob, workers=2, **kw)
    for r in (b, c):
        assert r.order == a.order
        assert r.duration == a.duration
        assert r.history == a.history
        assert (r.n_distinct, r.n_evaluations) == (a.n_distinct, a.n_evaluations)
    assert a.n_evaluations == 12 * 6
    assert a.n_cache_hits == a.n_evaluations - a.n_distinct >= 3 * 5  # kept group bests
    best = [h["best"] for h in a.history]
    assert best == sorted(best, reverse=True)  # best-so-far never worsens
    d = toptour.search(prob, workers=1, **{**kw, "seed": 6})
    assert d.history != a.history


def test_ga_bad_settings():
    prob = small(5)
    with pytest.raises(ProblemError, match="pop_size"):
        toptour.search(prob, method="ga", n_grid=40, workers=1, pop_size=10)
    with pytest.raises(ProblemError, match="workers"):
        toptour.search(prob, method="ga", n_grid=40, workers=0)
    with pytest.raises(ProblemError, match="method"):
        toptour.search(prob, method="anneal", n_grid=40, workers=1)
    with pytest.raises(ProblemError, match="seed"):
        toptour.search(prob, method="ga", n_grid=40, workers=1, seed=-1)


# -- local search ---------------------------------------------------------------------------
def test_neighbourhood():
    t = tuple(range(6))
    nb = neighbours(t)
    assert t not in nb and len(nb) == len(set(nb))
    assert (0, 1, 4, 3, 2, 5) in nb  # reversal
    assert (0, 2, 3, 4, 1, 5) in nb  # block (1) moved
    assert (3, 4, 5, 0, 1, 2) in nb  # block (3) moved
    assert (5, 1, 2, 3, 4, 0) in nb  # swap
    assert all(sorted(x) == list(t) for x in nb)


def test_local_search_ends_at_a_local_optimum():
    prob = small(7)
    start = [6, 0, 5, 1, 4, 2, 3]
    res = toptour.search(prob, method="local", n_grid=N_SMALL, workers=1, start=start)
    assert res.extra["local_optimum"]
    assert res.duration <= prob.evaluate(start, n_grid=N_SMALL).duration
    ev, _ = make_evaluator(prob, n_grid=N_SMALL, workers=1)
    T = ev.evaluate(neighbours(res.order))
    assert T.min() >= res.duration * (1 - 1e-8)
    par = toptour.search(prob, method="local", n_grid=N_SMALL, workers=2, start=start)
    assert par.order == res.order and par.history == res.history


def test_surrogate_seed_and_local_from_it():
    """The surrogate's order is the open path of least joint distance (checked by brute
    force), evaluated once; local search starts there and ends where no neighbour is faster."""
    prob = small(7)
    sur = toptour.search(prob, method="surrogate", n_grid=N_SMALL, workers=1)
    assert sur.n_distinct == 1 and sur.status == "feasible"
    D = np.linalg.norm(prob.points[:, None] - prob.points[None], axis=2)

    def length(o):
        return sum(D[a, b] for a, b in zip(o[:-1], o[1:], strict=True))

    best = min(length(p) for p in itertools.permutations(range(7)))
    assert length(sur.order) == pytest.approx(best, rel=1e-9)
    loc = toptour.search(prob, method="local", n_grid=N_SMALL, workers=1)
    assert loc.history[0]["best"] == pytest.approx(sur.duration)
    assert loc.duration <= sur.duration
    assert loc.extra["local_optimum"]
    T = [prob.evaluate(list(nb), n_grid=N_SMALL).duration for nb in neighbours(loc.order)]
    assert min(T) >= loc.duration * (1 - 1e-9)


# -- reversal symmetry and the cache ----------------------------------------------------------
def test_reversal_symmetry_holds_where_used(paper, orders):
    ok, why = reversal_symmetry(paper)
    assert ok, why
    assert segment_symmetry(paper)
    for o in orders[:4]:
        a = paper.evaluate(o).duration
        b = paper.evaluate(o[::-1]).duration
        assert b == pytest.approx(a, rel=1e-8)
    ev, _ = make_evaluator(paper, workers=1)
    o = tuple(orders[1].tolist())
    ev.evaluate([o, o[::-1]])
    assert ev.n_distinct == 1 and ev.n_cache_hits == 1


@pytest.mark.parametrize("change, match", [
    (dict(boundary_speed=(0.0, 0.3)), "boundary speeds differ"),
    (dict(n_grid=62), "not mirror-symmetric"),
    (dict(scheme="collocation"), "scheme 'collocation'"),
    (dict(method="toppra"), "toppra"),
])
def test_reversal_symmetry_not_used_where_it_fails(change, match):
    kw = dict(change)
    n_grid = kw.pop("n_grid", N_SMALL)
    scheme = kw.pop("scheme", None)
    method = kw.pop("method", "convex")
    prob = small(6, **kw)
    ok, why = reversal_symmetry(prob, n_grid=n_grid, scheme=scheme, method=method)
    assert not ok and match in why
    ev, _ = make_evaluator(prob, n_grid=n_grid, scheme=scheme, method=method, workers=1)
    assert not ev.symmetric
    o = (3, 0, 5, 1, 4, 2)
    T = ev.evaluate([o, o[::-1]])
    assert ev.n_distinct == 2
    if "boundary_speed" in change or scheme == "collocation":
        assert abs(T[0] - T[1]) > 1e-6 * T[0]  # the two really differ


def test_velocity_odd_dynamics_are_detected():
    from conftest import DoubleIntegrator

    class Damped(DoubleIntegrator):
        def inverse_dynamics(self, q, qd, qdd):
            return super().inverse_dynamics(q, qd, qdd) + 0.1 * np.asarray(qd)

    prob = TraversalProblem(Damped(2), [[0, 0], [1, 0.5], [0.3, 1.2], [1.5, 1.0]],
                            torque_limit=5.0)
    ok, why = reversal_symmetry(prob, n_grid=30)
    assert not ok and "even" in why
    assert not segment_symmetry(prob)


# -- infeasibility ----------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["ga", "local", "exact", "exhaustive"])
def test_no_feasible_order_is_reported(method):
    base = toptour.paper_example()
    prob = TraversalProblem(base.robot, base.points[:5], torque_limit=20.0)  # < gravity load
    opts = dict(pop_size=8, max_gen=3) if method == "ga" else {}
    res = toptour.search(prob, method=method, n_grid=40, workers=1, **opts)
    # a proof of infeasibility only from the searchers that prove; "not found" otherwise
    proves = method in ("exact", "exhaustive")
    assert res.status == ("infeasible" if proves else "not_found") and not res.success
    assert res.duration == math.inf and res.result is None and res.order == []
    if proves:
        assert res.gap == 0.0 and "proven" in res.extra["message"]
    else:
        assert "not a proof" in res.extra["message"]
    if method != "exact":
        assert res.n_infeasible == res.n_distinct > 0
        assert sum(res.infeasible_reasons.values()) == res.n_infeasible
        assert any("infeasible" in k for k in res.infeasible_reasons)
    else:
        assert res.extra["segment_infeasible"] > 0
    json.dumps(res.to_dict())


def test_mostly_infeasible_orders_do_not_crash():
    prob = small(7, knot_speed=2.0)
    res = toptour.search(prob, method="ga", n_grid=N_SMALL, workers=1, pop_size=8, max_gen=4)
    assert res.n_infeasible > 0
    assert sum(res.infeasible_reasons.values()) == res.n_infeasible
    exact = toptour.search(prob, method="exact", n_grid=N_SMALL, workers=1)
    assert exact.status == "optimal"
    assert res.duration >= exact.duration * (1 - 1e-8)


# -- several configurations per point ---------------------------------------------------------
def test_configuration_api():
    both = toptour.paper_example(elbow="both")
    down = toptour.paper_example(elbow=-1)
    assert both.n_configurations == (2,) * 11 and both.default_configs == (0,) * 11
    order = [3, 1, 4, 0, 5, 9, 2, 6, 10, 8, 7]
    a = both.evaluate(order, configs=[1] * 11, n_grid=100)
    b = down.evaluate(order, n_grid=100)
    assert a.duration == pytest.approx(b.duration, rel=1e-12)
    assert a.configs == [1] * 11
    c = both.evaluate(order, n_grid=100)
    assert c.duration == pytest.approx(toptour.paper_example().evaluate(order, n_grid=100)
                                       .duration, rel=1e-12)
    nodes = NodeSet.of(both)
    conf = [0, 1] * 5 + [1]
    assert nodes.split(nodes.tour(order, conf)) == (order, conf)
    with pytest.raises(ProblemError, match=r"configs\[2\]"):
        both.evaluate(order, configs=[0, 0, 2] + [0] * 8)
    with pytest.raises(ProblemError, match=r"configurations\[0\]: must contain points\[0\]"):
        TraversalProblem(both.robot, both.points[:3], torque_limit=140,
                         configurations=[both.configurations[1], *both.configurations[1:3]])


def test_exact_with_configurations_equals_exhaustive():
    base = toptour.paper_example(elbow="both")
    n = 4
    prob = TraversalProblem(base.robot, base.points[:n], torque_limit=140.0,
                            configurations=list(base.configurations[:n]))
    ex = toptour.search(prob, method="exhaustive", n_grid=30, workers=1)
    bb = toptour.search(prob, method="exact", n_grid=30, workers=1)
    assert ex.n_distinct == math.factorial(n) // 2 * 2**n
    assert bb.duration == pytest.approx(ex.duration, rel=1e-7)
    assert bb.status == "optimal" and len(bb.configs) == n
    fixed = toptour.search(small(n), method="exact", n_grid=30, workers=1)
    assert bb.duration <= fixed.duration * (1 + 1e-9)  # more choice is never worse
    # knot speeds: the DP over (point, configuration) nodes against the tables' brute force
    n = 5
    kprob = TraversalProblem(base.robot, base.points[:n], torque_limit=140.0, knot_speed=1.0,
                             configurations=list(base.configurations[:n]))
    ev, _ = make_evaluator(kprob, n_grid=20, workers=1)
    brute, _ = brute_force_tables(build_tables(ev, free_knots=False), ev.nodes)
    dp = toptour.search(kprob, method="exact", n_grid=20, workers=1)
    assert dp.status == "optimal" and np.isfinite(dp.duration)
    assert dp.duration == pytest.approx(brute, rel=1e-7)
    full = kprob.evaluate(dp.order, configs=dp.configs, n_grid=20).duration
    assert full == pytest.approx(dp.duration, rel=1e-9)


def test_ga_and_local_with_configurations():
    base = toptour.paper_example(elbow="both")
    prob = TraversalProblem(base.robot, base.points[:6], torque_limit=140.0,
                            configurations=list(base.configurations[:6]))
    ga = toptour.search(prob, method="ga", n_grid=N_SMALL, workers=1, pop_size=8, max_gen=5)
    assert len(ga.configs) == 6 and set(ga.configs) <= {0, 1}
    assert ga.duration == pytest.approx(
        prob.evaluate(ga.order, configs=ga.configs, n_grid=N_SMALL).duration, rel=1e-9)
    loc = toptour.search(prob, method="local", n_grid=N_SMALL, workers=1)
    assert loc.extra["local_optimum"] and len(loc.configs) == 6


# -- result and progress ----------------------------------------------------------------------
def test_result_to_dict_and_counts(capsys):
    prob = small(6)
    res = toptour.search(prob, method="ga", n_grid=N_SMALL, workers=1, pop_size=8, max_gen=3)
    d = res.to_dict()
    text = json.dumps(d)
    assert json.loads(text)["order"] == res.order
    assert d["n_evaluations"] == d["n_distinct"] + d["n_cache_hits"] == 24
    assert res.result.duration == res.duration and res.result.order == res.order
    assert {"generation", "evaluations", "best"} <= set(res.history[0])
    assert res.seed == 0 and res.method == "ga" and res.wall_time > 0
    assert capsys.readouterr().err == ""  # quiet when not on a terminal
    toptour.search(prob, method="ga", n_grid=N_SMALL, workers=1, pop_size=8, max_gen=2,
                   progress=True)
    assert "GA generation" in capsys.readouterr().err


# -- surrogate and configuration helpers -------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_open_path_tsp_is_optimal_on_small_matrices(seed):
    from toptour.tour.searchers.surrogate import _improve, open_path_tsp, path_cost

    rng = np.random.default_rng(seed)
    pts = rng.random((7, 2))
    D = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    brute = min(path_cost(D, p) for p in itertools.permutations(range(7)))
    lkh = open_path_tsp(D, solver="elkai")
    assert sorted(lkh) == list(range(7))
    assert path_cost(D, lkh) == pytest.approx(brute, rel=1e-4)  # LKH works on 1e-6 integers
    own = open_path_tsp(D, solver="own")
    assert sorted(own) == list(range(7))
    assert _improve(D, own) == own  # a 2-opt / or-opt local optimum
    assert path_cost(D, own) >= brute - 1e-12


def test_choose_configs_is_the_best_choice_along_an_order():
    from toptour.tour.searchers.surrogate import choose_configs, cost_matrix, path_cost

    base = toptour.paper_example(elbow="both")
    prob = TraversalProblem(base.robot, base.points[:5], torque_limit=140.0,
                            configurations=list(base.configurations[:5]))
    ev, _ = make_evaluator(prob, n_grid=20, workers=1)
    D, _ = cost_matrix(ev, "joint")
    order = [2, 0, 4, 1, 3]
    tour = choose_configs(D, ev.nodes, order)
    brute = min(path_cost(D, ev.nodes.tour(order, c)) for c in ev.nodes.all_configs())
    assert ev.nodes.point[list(tour)].tolist() == order
    assert path_cost(D, tour) == pytest.approx(brute, rel=1e-12)


def test_shifted_and_planar_configurations():
    from toptour.model.ik import planar_configurations, shifted_configurations

    C = shifted_configurations([0.5, -1.0], [-2 * np.pi, -np.pi], [2 * np.pi, np.pi])
    np.testing.assert_allclose(C, [[0.5, -1.0], [0.5 - 2 * np.pi, -1.0]])
    robot = toptour.PlanarTwoLink()
    task = toptour.paper_task_points()[:4]
    confs = planar_configurations(robot, task, lower=[-np.pi, -np.pi], upper=[3 * np.pi, np.pi])
    for i, c in enumerate(confs):
        assert c.shape[0] >= 3  # two branches, and q1 + 2 pi fits in [-pi, 3 pi]
        np.testing.assert_allclose(robot.forward_kinematics(c), np.tile(task[i], (len(c), 1)),
                                   atol=1e-12)
        assert np.all(c >= -np.pi - 1e-12) and np.all(c <= [3 * np.pi, np.pi])
    with pytest.raises(ProblemError, match="elbow"):
        toptour.paper_example(elbow="up")


def test_untrusted_inner_results_count_as_infeasible():
    """A solver stopped short (here: two iterations) gives no certified profile; the search
    treats every such order as +inf with its reason, and reports no order, not a poor one."""
    prob = small(5)
    res = toptour.search(prob, method="ga", n_grid=30, workers=1, pop_size=4, max_gen=2,
                         inner="clarabel", inner_options={"max_iter": 2})
    assert res.status == "not_found" and res.result is None and res.order == []
    assert res.n_infeasible == res.n_distinct > 0
    assert all(("accuracy" in k or "solver error" in k or "not certified" in k)
               for k in res.infeasible_reasons), res.infeasible_reasons
