"""Batched segment programs (topp.batch) against the general path, program by program."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import toptour
from toptour.topp import batch
from toptour.topp.grid import make_grid
from toptour.topp.registry import InnerSettings
from toptour.tour.evaluator import WorkerState
from toptour.tour.exact.segments import (
    FREE,
    MID,
    _tuples,
    segment_batch,
    segment_classes,
    segment_coefficients,
    segment_prescribed,
    solve_segment,
    solve_segments,
)
from toptour.tour.nodes import NodeSet

pytest.importorskip("numba")


def _state(prob, n_grid=200, scheme=None, method="convex"):
    inner = InnerSettings.create(method, n_grid, scheme)
    return WorkerState(problem=prob, inner=inner, nodes=NodeSet.of(prob))


def _items(prob, state, n, seed, count=None, speeds=None):
    """``n`` random interior segment items of the problem's interior class."""
    kind, c, v0, v1 = segment_classes(prob, state.inner.n_grid, False)[1]
    if speeds is not None:
        v0, v1 = speeds
    tup = _tuples(state.nodes.point, 4)
    pick = tup[np.random.default_rng(seed).choice(len(tup), n, replace=False)]
    return [(MID, tuple(int(i) for i in t), count or c, v0, v1) for t in pick]


def _general(state, items):
    return [solve_segment(state, it) for it in items]


def assert_same_answers(got, ref, messages: bool = True) -> int:
    """Same status (and message) per item, T equal to 1e-12 relative; the feasible count."""
    assert [a.status for a in got] == [a.status for a in ref]
    if messages:
        assert [a.message for a in got] == [a.message for a in ref]
    d_ref = np.array([a.duration for a in ref])
    d_got = np.array([a.duration for a in got])
    fin = np.isfinite(d_ref)
    assert fin.any()
    assert np.array_equal(np.isfinite(d_got), fin)
    assert np.max(np.abs(d_got[fin] - d_ref[fin]) / d_ref[fin]) < 1e-12
    return int(fin.sum())


CASES = {
    "paper, free knots": dict(make=lambda: toptour.paper_example(elbow="both"), speeds=None),
    "paper, 2 m/s": dict(make=lambda: toptour.paper_example(elbow="both", knot_speed=2.0),
                         speeds=None),
    "paper, 2 m/s then free": dict(make=lambda: toptour.paper_example(elbow="both"),
                                   speeds=(2.0, FREE)),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_batch_answers_equal_the_general_path(case):
    prob = CASES[case]["make"]()
    state = _state(prob)
    items = _items(prob, state, 120, seed=len(case), speeds=CASES[case]["speeds"])
    ref = _general(state, items)
    got = solve_segments(state, items)
    assert_same_answers(got, ref)
    # and the batch itself settled nearly all of them (else this compares the general path
    # with itself)
    kind, _, count, v0, v1 = items[0]
    P = state.nodes.q[np.array([it[1] for it in items])]
    res = batch.solve_batch(prob.robot, prob.limits, segment_batch(segment_coefficients(kind, P)),
                            make_grid(np.array([0.0, 1.0]), count),
                            segment_prescribed(count, v0, v1))
    assert res.settled.mean() > 0.9
    if "2 m/s" in case:
        assert res.infeasible, "the 2 m/s programs include infeasible ones"


def test_batch_on_the_six_axis_arm_equals_the_general_path():
    prob = toptour.six_axis_example()
    state = _state(prob, n_grid=90)
    items = _items(prob, state, 40, seed=3)
    assert assert_same_answers(solve_segments(state, items), _general(state, items)) >= 30


def test_what_the_batch_cannot_certify_goes_the_general_way():
    """Two intervals a segment and a tight speed limit: the hull's quadratic model misses the
    speed peaks, the certificate asks for dense rows, and the batch must leave those programs
    to the general path (which mends them); the answers still agree."""
    prob = toptour.paper_example(elbow="both")
    prob = dataclasses.replace(prob, velocity_limit=2.0)
    state = _state(prob, n_grid=20)
    items = _items(prob, state, 60, seed=5, count=2)
    kind, _, count, v0, v1 = items[0]
    P = state.nodes.q[np.array([it[1] for it in items])]
    res = batch.solve_batch(prob.robot, prob.limits, segment_batch(segment_coefficients(kind, P)),
                            make_grid(np.array([0.0, 1.0]), count),
                            segment_prescribed(count, v0, v1))
    assert (~res.settled).any()
    assert res.settled.any()
    assert_same_answers(solve_segments(state, items), _general(state, items))
    refined = [solve_segment(state, it) for it, s in zip(items, res.settled, strict=True)
               if not s]
    assert any("optimal" in str(a.status) for a in refined)


def test_unsupported_settings_take_the_general_path():
    prob = toptour.paper_example(elbow="both")
    assert batch.unsupported(prob.limits, "endpoints", _state(prob).inner.entry)
    assert batch.unsupported(prob.limits, "hull", _state(prob, method="clarabel").inner.entry)
    state = _state(prob, scheme="endpoints")
    items = _items(prob, state, 10, seed=1)
    assert solve_segments(state, items) == _general(state, items)


# -- whole orders (tour.evaluator.solve_tours) ----------------------------------------------------
#: orders of the paper example known feasible with 2 m/s knot speeds
KNOT_FEASIBLE = ([4, 3, 7, 2, 9, 10, 8, 5, 0, 6, 1], [4, 3, 5, 9, 10, 8, 0, 7, 1, 2, 6])

TOUR_CASES = {
    "paper, rest": lambda: toptour.paper_example(),
    "paper, 2 m/s": lambda: toptour.paper_example(knot_speed=2.0),
    "paper, both elbows": lambda: toptour.paper_example(elbow="both"),
    "six-axis": lambda: toptour.six_axis_example(),
}


@pytest.mark.parametrize("case", sorted(TOUR_CASES))
def test_batched_orders_equal_the_general_path(case):
    from toptour.tour.evaluator import solve_tour, solve_tours

    prob = TOUR_CASES[case]()
    n_grid = 90 if case == "six-axis" else 200
    state = _state(prob, n_grid=n_grid)
    rng = np.random.default_rng(7)
    tours = [state.nodes.random_tour(rng) for _ in range(16)]
    if "2 m/s" in case:
        tours += [tuple(o) for o in KNOT_FEASIBLE]
    ref = [solve_tour(state, t) for t in tours]
    got = solve_tours(state, tours)
    assert_same_answers(got, ref)
    # the batch settled most of them itself
    from toptour.topp.grid import make_grid as grid_of

    timings = [prob.timing(*state.nodes.split(t)) for t in tours]
    grid = grid_of(timings[0].path.knots, n_grid)
    res = batch.solve_batch(prob.robot, prob.limits,
                            batch.CubicBatch(np.stack([t.path.coeffs for t in timings]),
                                             timings[0].path.knots),
                            grid, timings[0].prescribed_speeds(grid))
    assert res.settled.mean() > 0.8
    assert batch.unsupported(prob.limits, state.inner.scheme, state.inner.entry) is None


def test_orders_whose_path_leaves_the_position_limits_take_the_general_path():
    """Joint limits just outside the task points: some paths overshoot them between points
    (infeasible, with the joint named), others stay inside; batch and general path agree."""
    from toptour.constraints.limits import PositionLimit
    from toptour.tour.evaluator import solve_tour, solve_tours

    base = toptour.paper_example()
    lo, hi = base.points.min(axis=0) - 0.02, base.points.max(axis=0) + 0.02
    prob = dataclasses.replace(base, constraints=(PositionLimit(lo, hi),))
    state = _state(prob)
    rng = np.random.default_rng(2)
    tours = [state.nodes.random_tour(rng) for _ in range(20)]
    ref = [solve_tour(state, t) for t in tours]
    got = solve_tours(state, tours)
    assert [a.status for a in got] == [a.status for a in ref]
    assert [a.message for a in got] == [a.message for a in ref]
    msgs = [a.message for a in ref if "position limit" in a.message]
    assert msgs and len(msgs) < len(tours)


@pytest.mark.parametrize("scheme", ["hull", "endpoints", "interpolation", "midpoint"])
def test_path_data_at_distinct_points_gives_the_rows_at_every_point(scheme):
    from toptour.constraints.base import PathData
    from toptour.topp.discretization import distinct_points, scheme_points

    prob = toptour.paper_example(knot_speed=2.0)
    timing = prob.timing(np.random.default_rng(4).permutation(prob.n_points))
    grid = make_grid(timing.path.knots, 60)
    _, _, s_eval, seg_eval = scheme_points(grid, scheme)
    s_u, seg_u, index = distinct_points(grid, scheme)
    full = timing.limits.rows(PathData(timing.path, timing.robot, s_eval, seg_eval))
    once = timing.limits.rows(PathData(timing.path, timing.robot, s_u, seg_u)).take(index)
    for name in ("A", "B", "lo", "hi", "offset"):
        np.testing.assert_array_equal(getattr(once, name), getattr(full, name))
    if scheme in ("hull", "endpoints"):  # the interior grid points off the knots, once
        assert s_u.size == s_eval.size - (grid.n_intervals - (prob.n_points - 1))
