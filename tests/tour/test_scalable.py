"""Issue 14: per-segment grids, incremental move values, the scalable search, lower bounds and
budgets."""

from __future__ import annotations

import dataclasses
import itertools
import time

import numpy as np
import pytest

import toptour
from toptour import ProblemError
from toptour.examples import random_planar_example, random_planar_points
from toptour.topp.grid import resolve_n_grid
from toptour.tour import make_evaluator, reversal_symmetry
from toptour.tour.bounds import held_karp_path, leg_costs, lower_bound
from toptour.tour.incremental import PENALTY, Incremental, reach_windows, solve_window
from toptour.tour.searchers import names
from toptour.tour.searchers.scalable import config_moves, kick, neighbour_lists, point_moves

K = 6  # intervals per segment for the small instances


def moved(tour, rng, n_moves=24, nodes=None):
    """Random neighbours of ``tour``: reversals, block moves, swaps (and configurations)."""
    t = tuple(tour)
    n = len(t)
    out = []
    while len(out) < n_moves:
        i, j = sorted(rng.choice(n, size=2, replace=False).tolist())
        kind = rng.integers(3)
        if kind == 0:
            c = t[:i] + t[i:j + 1][::-1] + t[j + 1:]
        elif kind == 1:
            b = int(rng.integers(1, 4))
            if i + b > n:
                continue
            block, rest = t[i:i + b], t[:i] + t[i + b:]
            p = int(rng.integers(0, len(rest) + 1))
            c = rest[:p] + (block[::-1] if rng.random() < 0.5 else block) + rest[p:]
        else:
            s = list(t)
            s[i], s[j] = s[j], s[i]
            c = tuple(s)
        if nodes is not None and nodes.multi and rng.random() < 0.5:
            k = int(rng.integers(n))
            c = c[:k] + (nodes.other_config(c[k], rng),) + c[k + 1:]
        if c != t:
            out.append(c)
    return out


# -- grid resolution per segment --------------------------------------------------------------
def test_grid_per_segment_default_and_explicit_total(paper):
    assert resolve_n_grid(10) == 200
    assert resolve_n_grid(10, intervals_per_segment=7) == 70
    assert resolve_n_grid(10, n_grid=33) == 33
    with pytest.raises(ProblemError, match="not both"):
        resolve_n_grid(10, n_grid=200, intervals_per_segment=20)
    with pytest.raises(ProblemError, match="intervals_per_segment"):
        resolve_n_grid(10, intervals_per_segment=0)
    order = [4, 9, 10, 8, 5, 3, 0, 7, 6, 2, 1]
    default = paper.evaluate(order)  # 20 per segment: the paper example's N = 200
    total = paper.evaluate(order, n_grid=200)
    assert default.discretization.n_intervals == 200
    assert default.duration == total.duration


def test_grid_per_segment_is_reversal_symmetric():
    prob = random_planar_example(9, seed=3)
    ok, why = reversal_symmetry(prob, n_grid=resolve_n_grid(8, intervals_per_segment=5))
    assert ok, why
    bad, why = reversal_symmetry(prob, n_grid=41)  # 41 over 8 segments: uneven
    assert not bad and "mirror-symmetric" in why
    rng = np.random.default_rng(0)
    for _ in range(3):
        order = rng.permutation(9)
        a = prob.evaluate(order, intervals_per_segment=5)
        b = prob.evaluate(order[::-1], intervals_per_segment=5)
        if a.success or b.success:
            assert a.duration == pytest.approx(b.duration, rel=1e-7)


def test_problem_file_intervals_per_segment():
    from conftest import PAPER_TOML

    from toptour.io.problem_file import loads_problem

    assert loads_problem(PAPER_TOML).inner["n_grid"] == 200
    pf = loads_problem(PAPER_TOML + "[inner]\nintervals_per_segment = 8\n")
    assert pf.inner["n_grid"] == 80
    with pytest.raises(ProblemError, match=r"\[inner\]"):
        loads_problem(PAPER_TOML + "[inner]\nintervals_per_segment = 8\nn_grid = 80\n")


def test_random_instances_are_seeded_and_reachable():
    a, b = random_planar_points(30, seed=4), random_planar_points(30, seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, random_planar_points(30, seed=5))
    r = np.linalg.norm(a, axis=1)
    assert r.min() >= 0.2 and r.max() <= 1.8
    prob = random_planar_example(30, seed=4)
    fk = prob.robot.forward_kinematics(prob.points)
    assert np.allclose(fk, a, atol=1e-9)  # the IK is exact


# -- incremental move values ------------------------------------------------------------------
def test_incremental_with_knot_speeds_is_exact():
    """Segments mode: a move's value equals the full re-evaluation (or both infeasible)."""
    prob = random_planar_example(8, seed=1, knot_speed=0.3)
    ev, _ = make_evaluator(prob, n_grid=K * 7, workers=1)
    inc = Incremental(ev)
    assert inc.mode == "segments"
    rng = np.random.default_rng(2)
    start = tuple(rng.permutation(8).tolist())
    inc.set_current(start)
    cands = moved(start, rng, 30)
    vals = inc.values(cands)
    full = ev.evaluate(cands)
    n_fin = 0
    for v, f in zip(vals, full, strict=True):
        if np.isfinite(f):
            n_fin += 1
            assert v == pytest.approx(f, rel=1e-6)
        else:
            assert v >= PENALTY
    assert n_fin >= 5  # the property was tested on feasible orders too
    # a second step from an accepted move still agrees
    best = cands[int(np.argmin(vals))]
    inc.set_current(best)
    more = moved(best, rng, 10)
    v2, f2 = inc.values(more), ev.evaluate(more)
    fin = np.isfinite(f2)
    assert np.allclose(v2[fin], f2[fin], rtol=1e-6)


@pytest.mark.parametrize("solver", ["reach", "inner"])
def test_incremental_rest_to_rest_is_an_upper_bound(solver):
    """Window mode: the full re-evaluation is never slower than the window value, and the
    window value is close to it (within 5% here)."""
    prob = random_planar_example(9, seed=2)
    ev, _ = make_evaluator(prob, n_grid=K * 8, workers=1)
    inc = Incremental(ev, window_solver=solver, margin=1)
    assert inc.mode == "window"
    rng = np.random.default_rng(3)
    start = tuple(rng.permutation(9).tolist())
    T0 = inc.set_current(start)
    assert np.isfinite(T0)
    cands = moved(start, rng, 24)
    vals = inc.values(cands)
    full = ev.evaluate(cands)
    fin = np.isfinite(vals)
    assert fin.sum() >= 8
    assert np.all(full[fin] <= vals[fin] * (1 + 1e-6))
    assert np.median(vals[fin] / full[fin]) < 1.05
    if solver == "reach":  # a move taken with its windows' profile: still an upper bound
        k = int(np.argmin(vals))
        T = inc.adopt(cands[k])
        assert T == pytest.approx(vals[k], rel=1e-9) and inc.current.lazy
        assert inc.current.seg_time.sum() == pytest.approx(T, rel=1e-12)
        more = moved(cands[k], rng, 12)
        v2 = inc.values(more)
        f2 = ev.evaluate(more)
        ok = np.isfinite(v2)
        assert ok.any() and np.all(f2[ok] <= v2[ok] * (1 + 1e-6))
        # wider windows (a margin given per call): still upper bounds, and feasible
        # wherever the narrower ones are (their profile extended by the current one is
        # feasible for the wider window)
        narrow, wide = inc.values(more, margin=0), inc.values(more, margin=3)
        assert np.all(np.isfinite(wide)[np.isfinite(narrow)])
        assert np.isfinite(wide).sum() > np.isfinite(narrow).sum()
        ok = np.isfinite(wide)
        assert np.all(f2[ok] <= wide[ok] * (1 + 1e-6))


def test_reach_windows_bound_the_inner_optimum():
    """Greedy reachability (the fast window solver) is feasible, so never below the exact
    window optimum, and close to it at the default 20 intervals per segment (on coarse grids
    the greedy pass falls further behind)."""
    prob = random_planar_example(10, seed=5)
    ev, _ = make_evaluator(prob, n_grid=20 * 9, workers=1)
    inc = Incremental(ev, margin=1)
    rng = np.random.default_rng(4)
    tour = tuple(rng.permutation(10).tolist())
    inc.set_current(tour)
    items = []
    for c in moved(tour, rng, 12):
        ch = inc.changed(c)
        for a, b in inc.windows(c, ch):
            kinds = [0 if j == 0 else 2 if j == 8 else 1 for j in range(a, b)]
            tups = [inc._key_at(c, j)[1] for j in range(a, b)]
            a0 = None if a == 0 else inc.current.a_node[c[a]]
            a1 = None if b == 9 else inc.current.a_node[c[b]]
            items.append((tuple(kinds), tuple(tups), 20, a0, a1, 1 / 9))
    state = ev.executor.state
    fast = np.array([r[0] for r in reach_windows(state, items)])
    exact = np.array([solve_window(state, it) for it in items])
    both = np.isfinite(fast) & np.isfinite(exact)
    assert both.sum() >= 5
    assert np.all(fast[both] >= exact[both] * (1 - 1e-7))
    assert np.median(fast[both] / exact[both]) < 1.01
    assert not np.any(np.isfinite(fast) & ~np.isfinite(exact))  # feasible means feasible


def _window_items(inc, tours):
    """The window programs ``(kinds, tuples, count, a0, a1, h)`` of moved tours."""
    n, cur = inc.n, inc.current
    items = []
    for c in tours:
        for a, b in inc.windows(c, inc.changed(c)):
            kinds = [0 if j == 0 else 2 if j == n - 2 else 1 for j in range(a, b)]
            tups = [inc._key_at(c, j)[1] for j in range(a, b)]
            a0 = None if a == 0 else cur.a_node[c[a]]
            a1 = None if b == n - 1 else cur.a_node[c[b]]
            items.append((tuple(kinds), tuple(tups), inc.count, a0, a1, inc.h))
    return items


def _speed_limited(n, seed):
    from toptour.model.planar import PlanarTwoLink

    base = random_planar_example(n, seed=seed)
    return toptour.TraversalProblem(robot=PlanarTwoLink(), points=base.points,
                                    torque_limit=140.0, velocity_limit=[2.0, 2.5],
                                    boundary_speed=(0.0, 0.0))


def _position_limited(n, seed):
    """Joint limits just outside the points: some windows' paths overshoot them."""
    from toptour.constraints.limits import PositionLimit

    base = random_planar_example(n, seed=seed)
    lo, hi = base.points.min(axis=0) - 0.25, base.points.max(axis=0) + 0.25
    return dataclasses.replace(base, constraints=(PositionLimit(lo, hi),))


@pytest.mark.parametrize("limits", ["torque", "torque+speed", "torque+position"])
def test_reach_windows_from_segment_rows_match_the_window_programs(limits, monkeypatch):
    """A window's rows assembled from its segments' cached rows (discretized in batches)
    time it as its own discretization does, and
    the compiled sweep gives the reference sweep's profile; with a cache too small to hold a
    chunk's segments too."""
    from toptour.tour import incremental
    from toptour.tour.reach import reach_times, reach_times_reference

    n = 14
    make = {"torque": lambda n, s: random_planar_example(n, seed=s),
            "torque+speed": _speed_limited, "torque+position": _position_limited}[limits]
    prob = make(n, 12)
    ev, _ = make_evaluator(prob, n_grid=12 * (n - 1), workers=1)
    inc = Incremental(ev, margin=1)
    rng = np.random.default_rng(13)
    tour = tuple(rng.permutation(n).tolist())
    assert np.isfinite(inc.set_current(tour))
    items = _window_items(inc, moved(tour, rng, 30))
    state = ev.executor.state
    discs = [incremental.window_discretization(state, it) for it in items]
    ref, ref_prof = reach_times_reference(discs, profiles=True)
    fast, fast_prof = reach_times(discs, profiles=True)
    fin = np.isfinite(ref)
    assert fin.sum() >= 10 and np.array_equal(np.isfinite(fast), fin)
    if limits == "torque+position":  # some windows leave the joint limits
        assert any("position limit" in (d.infeasible or "") for d in discs)
    assert np.allclose(fast[fin], ref[fin], rtol=1e-12)
    for p, q in zip(fast_prof, ref_prof, strict=True):
        if q is not None:
            assert np.allclose(p, q, rtol=1e-12, atol=1e-12 * q.max())
    for size in (incremental.ROW_CACHE_SIZE, 5):
        monkeypatch.setattr(incremental, "ROW_CACHE_SIZE", size)
        incremental._ROW_CACHES.clear()
        for _ in range(2):  # cold, then from the cache
            res = incremental.reach_windows(state, items)
            T = np.array([r[0] for r in res])
            assert np.array_equal(np.isfinite(T), fin)
            assert np.allclose(T[fin], ref[fin], rtol=1e-7)
            for it, r, d, q in zip(items, res, discs, ref_prof, strict=True):
                if q is None:
                    continue
                m = len(it[0])
                knot_a = q[d.grid.knot_index] * (m * inc.h) ** 2
                assert np.allclose(r[1], knot_a, rtol=1e-7, atol=1e-9 * knot_a.max())
                assert r[2].sum() == pytest.approx(r[0], rel=1e-12)
    # and the cold pass discretized them in batches (topp.batch), first-order limits or not
    calls = []
    monkeypatch.setattr(incremental, "_segment_one",
                        lambda *a: calls.append(a) or pytest.fail("one by one"))
    incremental._ROW_CACHES.clear()
    res = incremental.reach_windows(state, items)
    assert np.allclose([r[0] for r in res if np.isfinite(r[0])], ref[fin], rtol=1e-7)


def test_kept_segments_match_changed():
    for mirror_prob in (random_planar_example(11, seed=14), _speed_limited(11, 14)):
        ev, _ = make_evaluator(mirror_prob, n_grid=4 * 10, workers=1)
        inc = Incremental(ev)
        rng = np.random.default_rng(15)
        tour = tuple(rng.permutation(11).tolist())
        inc.set_current(tour)
        cands = moved(tour, rng, 40) + [tour, tour[::-1]]
        kept, source = inc.kept(cands)
        for c, k, src in zip(cands, kept, source, strict=True):
            assert np.flatnonzero(~k).tolist() == inc.changed(c)
            for j in np.flatnonzero(k):
                assert inc.current.keys[inc._key_at(c, j)] == src[j]


def test_moves_make_points_adjacent():
    t = tuple(range(9))
    for i, j in itertools.permutations(range(9), 2):
        for c in point_moves(t, i, j, 3):
            assert sorted(c) == list(range(9))
            p = c.index(i)
            assert j in c[max(p - 1, 0):p + 2]
    rng = np.random.default_rng(0)
    for _ in range(20):
        k = kick(t, rng)
        assert sorted(k) == list(range(9)) and k != t
    both = random_planar_example(6, seed=0, elbow="both")
    from toptour.tour import NodeSet

    nodes = NodeSet.of(both)
    tour = nodes.tour(range(6))
    cm = config_moves(tour, 2, nodes)
    assert len(cm) == 1 and nodes.point[cm[0][2]] == nodes.point[tour[2]]
    nb = neighbour_lists(nodes, 3)
    assert nb.shape == (6, 3) and not np.any(nb == np.arange(6)[:, None])


# -- the scalable search and auto -------------------------------------------------------------
def test_scalable_reaches_the_proven_optimum_with_knot_speeds():
    prob = random_planar_example(6, seed=6, knot_speed=0.3)
    ex = toptour.search(prob, method="exact", intervals_per_segment=K, workers=1)
    sc = toptour.search(prob, method="scalable", intervals_per_segment=K, workers=1,
                        time_limit=20, seed=0)
    assert ex.status == "optimal"
    assert sc.duration == pytest.approx(ex.duration, rel=1e-6)
    assert sc.status == "optimal" and sc.gap == 0.0  # the bound closed
    assert "cached_duration_mismatch" not in sc.extra


@pytest.mark.parametrize("points_per_batch", [1, 3, 14])
def test_scalable_ends_at_a_local_optimum_of_its_moves(points_per_batch):
    """With exact move values (knot speeds) and no kicks, the search stops only where no move
    of any point improves, however many points' moves are valued per batch."""
    from toptour.tour import NodeSet

    n = 14
    prob = random_planar_example(n, seed=16, knot_speed=0.3)
    sc = toptour.search(prob, method="scalable", intervals_per_segment=K, workers=1,
                        kicks=False, neighbours=3, blocks=2,
                        points_per_batch=points_per_batch, seed=0)
    assert sc.extra["local_optimum"] is True and sc.success
    ev, _ = make_evaluator(prob, n_grid=K * (n - 1), workers=1)
    nodes = NodeSet.of(prob)
    tour = nodes.tour(sc.order, sc.configs)
    inc = Incremental(ev)
    assert inc.mode == "segments"
    T = inc.set_current(tour)
    assert T == pytest.approx(sc.duration, rel=1e-6)
    nbrs = neighbour_lists(nodes, 3)
    pos = {int(nodes.point[v]): k for k, v in enumerate(tour)}
    cands = [c for p in range(n) for b in nbrs[p]
             for c in point_moves(tour, pos[p], pos[int(b)], 2) if c != tour]
    assert len(cands) > 50
    assert np.min(inc.values(cands)) >= T * (1 - 1e-6)


def test_scalable_rest_to_rest_improves_on_its_start_and_reports_a_bound():
    prob = random_planar_example(6, seed=7)
    ex = toptour.search(prob, method="exact", intervals_per_segment=K, workers=1)
    sc = toptour.search(prob, method="scalable", intervals_per_segment=K, workers=1,
                        kicks=False)
    assert sc.extra["local_optimum"] is True
    assert sc.duration <= sc.history[0]["best"] + 1e-12
    assert ex.duration <= sc.duration * (1 + 1e-7)
    assert sc.lower_bound is not None and sc.lower_bound <= ex.duration * (1 + 1e-7)
    assert sc.gap == pytest.approx((sc.duration - sc.lower_bound) / sc.duration)
    assert "cached_duration_mismatch" not in sc.extra


def test_time_surrogate_is_the_straight_rest_to_rest_time():
    """``rest_leg_times``: for a double integrator (torque = acceleration box, speed limits)
    the straight rest-to-rest move's exact time, bang-bang or trapezoidal; for the planar
    arm (gravity, configuration-dependent inertia) an estimate near the timed straight
    move."""
    from conftest import DoubleIntegrator

    from toptour.model.path import PiecewiseCubicPath
    from toptour.topp.registry import solve
    from toptour.topp.timing import TimingProblem
    from toptour.tour import NodeSet
    from toptour.tour.searchers.surrogate import rest_leg_times

    rng = np.random.default_rng(11)
    pts = rng.uniform(-1, 1, (6, 2))
    tau, vel, tool = np.array([0.6, 0.9]), np.array([0.8, 1.1]), 1.0
    prob = toptour.TraversalProblem(DoubleIntegrator(2), pts, torque_limit=tau,
                                    velocity_limit=vel, tool_speed_limit=tool)
    D = rest_leg_times(prob, NodeSet.of(prob))
    assert np.all(np.diag(D) == 0) and np.array_equal(D, D.T)
    kinds = set()
    for x, y in itertools.combinations(range(6), 2):
        d = np.abs(pts[y] - pts[x])
        u = np.min(tau / d)  # path acceleration (s from 0 to 1)
        cap = min(np.min(vel / d), tool / np.linalg.norm(d))  # path speed
        t = 2 / np.sqrt(u) if np.sqrt(u) <= cap else 1 / cap + cap / u
        kinds.add(bool(np.sqrt(u) <= cap))
        assert D[x, y] == pytest.approx(t, rel=1e-9)
    assert kinds == {True, False}  # both profiles occur

    prob = random_planar_example(12, seed=3)
    nodes = NodeSet.of(prob)
    D = rest_leg_times(prob, nodes)
    for x, y in [(0, 1), (2, 7), (3, 11), (4, 5), (8, 9)]:
        q0, q1 = nodes.q[x], nodes.q[y]
        coeffs = np.zeros((1, 4, 2))
        coeffs[0, 0], coeffs[0, 1] = q0, q1 - q0
        line = PiecewiseCubicPath(knots=np.array([0.0, 1.0]), points=np.array([q0, q1]),
                                  coeffs=coeffs)
        T = solve(TimingProblem(path=line, robot=prob.robot, limits=prob.limits),
                  n_grid=100).duration
        assert 0.9 * T < D[x, y] < 1.6 * T


def test_scalable_auto_start_takes_the_faster_surrogate_tour():
    prob = random_planar_example(14, seed=12)
    sc = toptour.search(prob, method="scalable", intervals_per_segment=K, workers=1,
                        kicks=False, bound=False)
    cand = sc.extra["start_candidates"]
    assert set(cand) == {"time", "joint"} and all(np.isfinite(v) for v in cand.values())
    best = min(cand, key=cand.get)
    assert sc.extra["surrogate"] == best
    assert sc.history[0]["best"] == pytest.approx(cand[best], rel=1e-9)
    given = toptour.search(prob, method="scalable", intervals_per_segment=K, workers=1,
                           kicks=False, bound=False, surrogate="joint")
    assert "start_candidates" not in given.extra and given.extra["surrogate"] == "joint"
    assert given.history[0]["best"] == pytest.approx(cand["joint"], rel=1e-9)


def test_auto_picks_by_size():
    small = toptour.search(random_planar_example(5, seed=8), method="auto",
                           intervals_per_segment=K, workers=1)
    assert small.extra["auto"].startswith("exact") and small.status == "optimal"
    big = toptour.search(random_planar_example(14, seed=8), method="auto",
                         intervals_per_segment=K, workers=1, time_limit=3)
    assert big.extra["auto"].startswith("scalable") and big.success


def test_scalable_options_are_validated():
    prob = random_planar_example(6, seed=0)
    with pytest.raises(ProblemError, match="window_solver"):
        toptour.search(prob, method="scalable", window_solver="fast", workers=1)
    with pytest.raises(ProblemError, match="points_per_batch"):
        toptour.search(prob, method="scalable", points_per_batch=0, workers=1)
    with pytest.raises(ProblemError, match="kick_margin"):
        toptour.search(prob, method="scalable", kick_margin=-1, workers=1)
    with pytest.raises(ProblemError, match="pop_size: not an option of method 'scalable'"):
        toptour.search(prob, method="scalable", pop_size=8, workers=1)


# -- lower bounds -----------------------------------------------------------------------------
@pytest.mark.parametrize("knot_speed", [None, 0.3])
def test_lower_bound_is_below_the_proven_optimum(knot_speed):
    prob = random_planar_example(5, seed=9, knot_speed=knot_speed)
    ex = toptour.search(prob, method="exact", intervals_per_segment=K, workers=1)
    assert ex.status == "optimal"
    ev, _ = make_evaluator(prob, n_grid=K * 4, workers=1)
    lb, info = lower_bound(ev)
    assert info["bound"] == "segments"
    assert 0 < lb <= ex.duration * (1 + 1e-7)
    assert 0 < info["bound_kinds"]["energy"] <= lb  # valid, and weaker
    ga = toptour.search(prob, method="ga", intervals_per_segment=K, workers=1, pop_size=8,
                        max_gen=3)
    assert ga.lower_bound == pytest.approx(lb)  # every search result gets the bound
    assert ga.gap == pytest.approx((ga.duration - lb) / ga.duration)


def test_leg_bound_with_speed_limits_is_below_the_proven_optimum():
    from conftest import DoubleIntegrator

    rng = np.random.default_rng(10)
    pts = rng.uniform(-1, 1, (5, 2))
    prob = toptour.TraversalProblem(DoubleIntegrator(2), pts, torque_limit=2.0,
                                    velocity_limit=[0.8, 1.1], tool_speed_limit=1.0)
    ex = toptour.search(prob, method="exhaustive", intervals_per_segment=K, workers=1)
    ev, _ = make_evaluator(prob, n_grid=K * 4, workers=1)
    C = leg_costs(prob, ev.nodes)
    d = pts[None] - pts[:, None]
    assert C[0, 1] == pytest.approx(max(np.abs(d[0, 1]).max() / 1.1 / 1.005,
                                        np.linalg.norm(d[0, 1]) / 1.005), rel=1e-9) or \
        C[0, 1] >= np.linalg.norm(d[0, 1]) / 1.005
    lb, info = lower_bound(ev, max_tuple_solves=0)
    assert info["bound"] == "legs"
    assert 0 < lb <= ex.duration
    # every order's motion takes at least its legs' sum
    assert lb <= min(sum(C[a, b] for a, b in itertools.pairwise(p))
                     for p in itertools.permutations(range(5))) + 1e-12


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_held_karp_is_below_the_best_open_path(seed):
    rng = np.random.default_rng(seed)
    P = rng.uniform(0, 1, (7, 2))
    C = np.linalg.norm(P[None] - P[:, None], axis=2)
    best = min(sum(C[a, b] for a, b in itertools.pairwise(p))
               for p in itertools.permutations(range(7)))
    hk = held_karp_path(C)
    assert 0.8 * best <= hk <= best + 1e-9


# -- budgets ------------------------------------------------------------------------------------
BUDGET_CASES = {
    "ga": dict(n=25, options=dict(pop_size=400, max_gen=1000)),
    "local": dict(n=25, options={}),
    "ga+local": dict(n=25, options=dict(pop_size=400, max_gen=1000)),
    "surrogate": dict(n=11, options=dict(surrogate="segment")),
    # both elbow branches: 22 nodes, ~120,000 segment programs, well over the limit
    "exact": dict(n=11, options={}, problem=dict(elbow="both")),
    "exhaustive": dict(n=9, options={}),
    "scalable": dict(n=25, options={}),
    "auto": dict(n=25, options={}),
}


@pytest.mark.parametrize("method", sorted(BUDGET_CASES))
def test_time_limit_is_honoured_by_every_searcher(method):
    case = BUDGET_CASES[method]
    prob = random_planar_example(case["n"], seed=11, **case.get("problem", {}))
    limit = 1.5
    t0 = time.perf_counter()
    res = toptour.search(prob, method=method, workers=1, time_limit=limit,
                         intervals_per_segment=10, **case["options"])
    wall = time.perf_counter() - t0
    assert wall < limit + 5.0, f"{method} took {wall:.1f} s for a {limit} s time limit"
    assert res.extra["stopped_by"] == "time_limit" or method in ("surrogate",)


def test_every_registered_searcher_has_a_budget_case():
    assert set(names()) == set(BUDGET_CASES)
