"""Path shape optimisation: families, the dual gradient, the optimiser, the adapter."""

from __future__ import annotations

import numpy as np
import pytest

import toptour
from toptour.model.path import HermitePath
from toptour.shape import _inner
from toptour.shape.families import FAMILIES, Family, build_path, fd_tangents, preset_knots
from toptour.shape.gradient import central_difference
from toptour.shape.optimize import objective, optimize_shape
from toptour.topp.grid import make_grid
from toptour.topp.registry import solve_discretization
from toptour.topp.scaling import scaled_rows

#: the paper example's proven-best order rest to rest (fixed-shape T 1.6679 s)
ORDER = [1, 2, 6, 7, 0, 3, 5, 8, 10, 9, 4]
#: best known order with the paper's 2 m/s knot speeds (fixed-shape T 2.1318 s)
ORDER_KS = [4, 3, 5, 9, 10, 8, 0, 7, 1, 2, 6]
#: an order whose paper path is infeasible with 2 m/s knot speeds
ORDER_INFEASIBLE = [4, 6, 7, 2, 0, 3, 5, 10, 9, 8, 1]


def _check_gradient(obj, x, n_check=8, rel=1e-3, seed=0, min_stable=None):
    """Dual gradient against central differences of re-solved T at ``x``."""
    trial = obj.time(x)
    assert trial.ok
    g = obj.gradient(trial)
    rng = np.random.default_rng(seed)
    big = np.argsort(-np.abs(g))[:n_check // 2]
    idx = np.unique(np.concatenate([big, rng.choice(x.size, n_check // 2, replace=False)]))
    scale = np.abs(g).max()
    stable = 0
    for j in idx:
        fd = central_difference(obj, x, g, j)
        if fd is None:
            continue
        stable += 1
        if abs(fd) < 1e-2 * scale:  # too small to test relatively
            assert abs(g[j] - fd) < 1e-4 * scale
        else:
            assert abs(g[j] - fd) <= rel * abs(fd), (j, g[j], fd)
    assert stable >= (min_stable if min_stable is not None else len(idx) - 2)


@pytest.mark.parametrize("family", ["cubic", "quintic", "quintic-c2", "magnitude"])
def test_dual_gradient_matches_finite_differences(paper, family):
    obj = objective(paper, ORDER, family)
    x = obj.family.x0 + 0.03 * np.random.default_rng(1).standard_normal(obj.family.n_params)
    _check_gradient(obj, x)


def test_dual_gradient_with_prescribed_knot_speeds(paper_knots):
    # the prescribed a at the knots move with |J q'|: their terms enter through the cones
    obj = objective(paper_knots, ORDER_KS, "cubic")
    _check_gradient(obj, obj.family.x0)


def test_gradient_credits_every_change(paper):
    """Every perturbed interval lies in the range of exactly the parameter it is credited to."""
    from toptour.shape.gradient import theta_gradient

    obj = objective(paper, ORDER, "quintic")
    trial = obj.time(obj.family.x0)
    _, info = theta_gradient(obj.family, trial.theta, trial.sol, obj.discretize)
    assert info.leak == 0.0
    assert info.n_discretizations == 3 * (1 + 2) + 2 * 2 * 2  # colours x kinds + bubbles


def test_phase1_gradient_matches_finite_differences(paper_knots):
    obj = objective(paper_knots, ORDER_INFEASIBLE, "cubic")
    x = obj.family.x0
    tr = obj.phase1(x, 0.99)
    assert tr.ok and tr.sol.gamma.max() > 1  # the paper's path is infeasible here
    g = obj.gradient(tr)
    big = np.argsort(-np.abs(g))[:4]
    for j in big:
        h = 1e-4
        f = [obj.phase1(x + s * h * np.eye(x.size)[j], 0.99).value for s in (1, -1)]
        fd = (f[0] - f[1]) / (2 * h)
        assert abs(g[j] - fd) <= 1e-3 * abs(fd), (j, g[j], fd)


def test_families_pass_points_and_are_c1():
    rng = np.random.default_rng(3)
    Q = np.cumsum(rng.standard_normal((7, 3)), axis=0)
    for name in FAMILIES:
        fam = Family(Q, name)
        x = fam.x0 + 0.2 * rng.standard_normal(fam.n_params)
        path = fam.path(x)
        k = path.knots
        right = path.evaluate(k, side="right")
        left = path.evaluate(k, side="left")
        np.testing.assert_allclose(right[0], Q, atol=1e-12)
        np.testing.assert_allclose(left[0], Q, atol=1e-12)
        np.testing.assert_allclose(left[1], right[1], rtol=1e-9, atol=1e-9)  # C1
        if fam.spec.c2:
            np.testing.assert_allclose(left[2], right[2], rtol=1e-8, atol=1e-8)


def test_polynomial_path_derivatives_match_differences():
    rng = np.random.default_rng(4)
    Q = rng.standard_normal((5, 2))
    s = np.array([0.0, 0.2, 0.45, 0.8, 1.0])
    path = build_path(Q, s, rng.standard_normal((5, 2)),
                      bubble_coeffs=rng.standard_normal((4, 4, 2)))
    assert path.degree == 7
    u = np.linspace(0.01, 0.99, 37)
    u = u[np.min(np.abs(u[:, None] - s[None, :]), axis=1) > 1e-3]
    h = 1e-6
    q, dq, ddq = path.evaluate(u)
    seg = path.segment_index(u)
    qp, dqp, _ = path.evaluate(u + h, segment=seg)
    qm, dqm, _ = path.evaluate(u - h, segment=seg)
    np.testing.assert_allclose(dq, (qp - qm) / (2 * h), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ddq, (dqp - dqm) / (2 * h), rtol=1e-5, atol=1e-5)


def test_cubic_with_fd_tangents_is_the_paper_path(paper):
    Q = paper.points[ORDER]
    for preset in ("uniform", "chord"):
        s = preset_knots(Q, preset)
        mine = build_path(Q, s, fd_tangents(Q, s))
        np.testing.assert_allclose(mine.coeffs, HermitePath(Q, s).coeffs, rtol=1e-13,
                                   atol=1e-13)


def test_preset_shapes(paper):
    r = optimize_shape(paper, ORDER, shape="uniform")
    assert r.duration == pytest.approx(paper.evaluate(ORDER).duration, rel=1e-12)
    r = optimize_shape(paper, ORDER, shape="chord")
    Q = paper.points[ORDER]
    d = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(d)]) / d.sum()
    s[-1] = 1.0
    ref = toptour.solve(toptour.TimingProblem(path=HermitePath(Q, s), robot=paper.robot,
                                              limits=paper.limits))
    assert r.duration == pytest.approx(ref.duration, rel=1e-9)


def test_adapter_reproduces_the_convex_solver(paper_knots):
    """The adapter's scaled rows are the solvers' (topp.scaling.scaled_rows); its T is the
    certified convex solve's."""
    tp = paper_knots.timing(ORDER_KS)
    disc = tp.discretize_on(make_grid(tp.path.knots, 200), "hull")
    mine, _ = _inner.scaled(disc, _inner.scale_of(disc))
    ref = scaled_rows(disc)
    assert mine.sigma == ref.sigma
    for name in ("k", "p", "q", "rhs", "weight", "source"):
        np.testing.assert_array_equal(getattr(mine, name), getattr(ref, name))
    sol = _inner.solve_time(disc)
    assert sol.value == pytest.approx(solve_discretization(disc, "convex").duration, rel=1e-7)


def _dense_q(path, n=20001):
    return path(np.linspace(0.0, 1.0, n))


def test_optimised_path_rest_to_rest(paper):
    res = optimize_shape(paper, ORDER, max_iter=6)
    rep = res.extra["shape"]
    assert res.status == "optimal"
    assert res.duration <= rep["start_T"] + 1e-12
    assert res.duration < 0.9 * paper.evaluate(ORDER).duration  # shape matters here
    path = res.discretization.timing.path
    np.testing.assert_allclose(path(path.knots), paper.points[ORDER], atol=1e-12)
    assert res.limit_ratios()["worst"] <= 1.005
    # the trajectory a user samples is consistent with the path (round trip through time)
    traj = res.sample(1e-3)
    assert traj.t[-1] == pytest.approx(res.duration)
    np.testing.assert_allclose(traj.q[-1], paper.points[ORDER][-1], atol=1e-6)


def test_optimised_path_keeps_knot_speeds(paper_knots):
    res = optimize_shape(paper_knots, ORDER_KS, max_iter=5)
    assert res.status == "optimal"
    assert res.duration <= res.extra["shape"]["start_T"] + 1e-12
    speed = res.tool_speed()[res.discretization.grid.knot_index]
    np.testing.assert_allclose(speed[1:-1], 2.0, rtol=1e-6)
    np.testing.assert_allclose(speed[[0, -1]], 0.0, atol=1e-9)
    assert res.limit_ratios()["worst"] <= 1.005


def test_phase1_finds_a_feasible_shape(paper_knots):
    assert paper_knots.evaluate(ORDER_INFEASIBLE).status == "infeasible"
    res = optimize_shape(paper_knots, ORDER_INFEASIBLE, family="cubic", max_iter=10)
    rep = res.extra["shape"]
    assert rep["gamma_start"] > 1 and rep["gamma"] <= 1
    assert res.status == "optimal"
    speed = res.tool_speed()[res.discretization.grid.knot_index[1:-1]]
    np.testing.assert_allclose(speed, 2.0, rtol=1e-6)
    assert res.limit_ratios()["worst"] <= 1.005


def test_joint_position_limits_hold_along_the_path():
    """A box just around the points: the paper's path overshoots it, the result must not."""
    base = toptour.paper_example()
    Q = base.points
    robot = toptour.PlanarTwoLink()
    lo, hi = Q.min(axis=0) - 0.02, Q.max(axis=0) + 0.02
    object.__setattr__(robot, "position_lower", lo)
    object.__setattr__(robot, "position_upper", hi)
    prob = toptour.TraversalProblem(robot=robot, points=Q, torque_limit=140.0)
    q_paper = _dense_q(base.timing(ORDER).path)
    assert np.any(q_paper < lo) or np.any(q_paper > hi)  # the test would be vacuous
    res = optimize_shape(prob, ORDER, max_iter=5)
    assert res.status == "optimal"
    q = _dense_q(res.discretization.timing.path)
    assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)
    assert res.limit_ratios()["worst"] <= 1.005


def test_lbfgs_never_worse_than_start(paper):
    res = optimize_shape(paper, ORDER, family="knots", method="lbfgs", max_iter=4)
    assert res.status == "optimal"
    hist = res.extra["shape"]["history"]
    assert all(b <= a for a, b in zip(hist, hist[1:], strict=False))
    assert res.duration <= hist[0] + 1e-12


@pytest.mark.parametrize("kwargs, field", [
    (dict(family="hexic"), "family"),
    (dict(shape="zigzag"), "shape"),
    (dict(method="newton"), "method"),
    (dict(time_limit=-1.0), "time_limit"),
    (dict(max_iter=-2), "max_iter"),
    (dict(n_grid=15), "n_grid"),
    (dict(target=1.5), "target"),
    (dict(margin=-0.1), "margin"),
    (dict(max_refine=1.5), "max_refine"),
])
def test_bad_input_names_the_field(paper, kwargs, field):
    with pytest.raises(toptour.ProblemError, match=field):
        optimize_shape(paper, ORDER, **kwargs)


def test_bad_order(paper):
    with pytest.raises(toptour.ProblemError, match="order"):
        optimize_shape(paper, [0, 1, 2])


def test_six_axis_gradient_and_limits():
    """URDF robot: joint speed and tool speed bounds (merged first-order rows), position
    limits from the URDF."""
    pytest.importorskip("pinocchio")
    prob = toptour.six_axis_example()
    order = list(range(10))
    obj = objective(prob, order, "cubic")
    _check_gradient(obj, obj.family.x0, n_check=6)
    res = optimize_shape(prob, order, family="cubic", max_iter=2)
    assert res.status == "optimal"
    assert res.duration <= res.extra["shape"]["start_T"] + 1e-12
    assert res.limit_ratios()["worst"] <= 1.005
    q = _dense_q(res.discretization.timing.path)
    assert np.all(q >= prob.robot.position_lower) and np.all(q <= prob.robot.position_upper)


def test_c2_shape_agrees_with_toppra(paper):
    """An independent computation: toppra on a shaped C2 path (q'' continuous, so toppra's
    single-valued knots are exact) gives the convex solver's T."""
    pytest.importorskip("toppra")
    res = optimize_shape(paper, ORDER, family="quintic-c2", max_iter=5)
    tp = res.discretization.timing
    a = toptour.solve(tp, n_grid=1000)
    b = toptour.solve(tp, method="toppra", n_grid=1000)
    assert a.status == "optimal" and b.status == "feasible"
    assert b.duration == pytest.approx(a.duration, rel=3e-3)
