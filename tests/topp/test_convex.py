"""The convex inner solver: analytic cases, identities and independent cross-checks."""

import numpy as np
import pytest
from conftest import KNOT_FEASIBLE_ORDER, DoubleIntegrator, solved_directly

import toptour
from toptour import TraversalProblem
from toptour.topp.registry import solve_discretization


def line_problem(a_max=2.0, length=3.0, family="torque", n_points=3):
    robot = DoubleIntegrator(1)
    pts = np.linspace(0.0, length, n_points)[:, None]
    kw = {"torque_limit": a_max} if family == "torque" else {"acceleration_limit": a_max}
    return TraversalProblem(robot, pts, **kw)


@pytest.mark.parametrize("family", ["torque", "acceleration"])
@pytest.mark.parametrize("scheme", ["hull", "endpoints", "interpolation", "collocation",
                                    "midpoint"])
def test_double_integrator_bang_bang(family, scheme):
    """A straight joint-space line, |qdd| <= a_max, rest to rest: T = 2 sqrt(L / a_max)."""
    L, a_max = 3.0, 2.0
    prob = line_problem(a_max, L, family)
    exact = 2 * np.sqrt(L / a_max)
    for N in (50, 200):
        r = prob.evaluate([0, 1, 2], n_grid=N, scheme=scheme)
        assert r.status == "optimal"
        # a = sdot^2 is exactly piecewise linear here, so the discretization is exact
        assert r.duration == pytest.approx(exact, rel=1e-6)


def test_clarabel_direct_equals_cvxpy_definition(paper, paper_knots, orders):
    cases = [(paper, o) for o in orders[:4]] + [(paper_knots, KNOT_FEASIBLE_ORDER)]
    for prob, order in cases:
        for scheme in ("hull", "interpolation"):
            disc = prob.timing(order).discretize(200, scheme)
            direct = solve_discretization(disc, "clarabel")
            readable = solve_discretization(disc, "cvxpy")
            assert direct.status == readable.status == "optimal"
            assert direct.duration == pytest.approx(readable.duration, rel=1e-6)


def test_convex_vs_toppra_interpolation(paper, orders):
    """Same path, grid and scheme: toppra's reachability analysis, toppra's own constraints.

    Run at N = 400: toppra's greedy forward pass is not optimal where the grid is coarse
    against the path's curvature (2 ds c/m > 1 makes the next reachable sdot^2 decrease with
    the current one), which the Hermite knots of the paper's paths produce at N = 200 (see
    ``test_toppra_is_never_faster``); at N = 400 the two agree as the issue requires.
    """
    assert len(orders) >= 10
    for order in orders:
        ours = paper.evaluate(order, method="convex", scheme="interpolation", n_grid=400)
        theirs = paper.evaluate(order, method="toppra", scheme="interpolation", n_grid=400)
        assert ours.status == "optimal" and theirs.status == "feasible"
        rel = theirs.duration / ours.duration - 1
        assert abs(rel) <= 0.006, (order, ours.duration, theirs.duration)
        assert rel >= -0.001, "toppra faster than the convex optimum by more than 0.1%"
        # toppra's own time law gives the same duration from its profile
        assert theirs.extra["toppra_duration"] == pytest.approx(theirs.duration, rel=1e-9)


@pytest.mark.parametrize("n_grid", [100, 200])
def test_toppra_is_never_faster(paper, orders, n_grid):
    """The convex optimum is never beaten by toppra on the same discretized problem."""
    for order in orders[:6]:
        ours = paper.evaluate(order, scheme="interpolation", n_grid=n_grid)
        theirs = paper.evaluate(order, method="toppra", n_grid=n_grid)
        assert theirs.duration >= ours.duration * (1 - 1e-3)


def test_knot_speeds_are_met(paper_knots):
    r = paper_knots.evaluate(KNOT_FEASIBLE_ORDER)
    assert r.status == "optimal"
    grid = r.discretization.grid
    inner = r.t[grid.knot_index[1:-1]]
    traj = r.sample_at(inner)
    np.testing.assert_allclose(traj.tool_speed, 2.0, atol=1e-3)
    end = r.sample_at([0.0, r.duration])
    np.testing.assert_allclose(end.tool_speed, 0.0, atol=1e-3)


def test_torque_below_gravity_is_infeasible():
    prob = toptour.paper_example(torque_limit=20.0)  # static gravity torque reaches ~60 N·m
    r = prob.evaluate(range(11))
    assert r.status == "infeasible"
    assert r.duration == float("inf") and not r.success
    assert "infeasible" in r.message
    with pytest.raises(toptour.NoSolutionError, match="infeasible"):
        r.sample(0.01)
    t = prob.evaluate(range(11), method="toppra")
    assert t.status == "infeasible"


def test_default_scheme_respects_torque_limits_between_grid_points(paper, orders):
    for order in orders[:6]:
        r = paper.evaluate(order, n_grid=200)
        assert r.scheme == "hull"
        ratios = r.limit_ratios(n_dense=32)
        assert ratios["torque"] <= 1.005, (order, ratios)
        # and the old endpoints scheme alone is measurably worse on some of these paths
    worst_ends = max(paper.evaluate(o, scheme="endpoints").limit_ratios(32)["torque"]
                     for o in orders[:6])
    assert worst_ends > 1.005


def test_sampled_torque_equals_result_torque(paper, orders):
    r = paper.evaluate(orders[1])
    traj = r.sample_at(r.t[:-1])  # each sample at the start of its interval
    np.testing.assert_allclose(traj.tau, r.tau[:-1], rtol=1e-9, atol=1e-8)
    traj = r.sample(0.002)
    assert traj.t[0] == 0 and traj.t[-1] == pytest.approx(r.duration)
    assert np.max(np.abs(np.diff(traj.t))) <= 0.002 + 1e-12
    np.testing.assert_allclose(traj.q[0], paper.points[orders[1][0]], atol=1e-9)
    np.testing.assert_allclose(traj.q[-1], paper.points[orders[1][-1]], atol=1e-9)
    # the dense torque stays within the limit (hull scheme) also on the time samples
    assert np.abs(traj.tau).max() / 140.0 <= 1.005


@pytest.mark.parametrize("factor", [1e-4, 1.0, 1e4])
@pytest.mark.parametrize("method", ["convex", "clarabel"])
def test_scaling_of_sdot_squared(factor, method):
    """sdot^2 from 1e-4 to 1e4: the solver itself reports optimal (the default IPM and
    Clarabel) and T scales as 1/sqrt(factor)."""
    base = line_problem(a_max=1.0, length=1.0, n_points=4)
    scaled = line_problem(a_max=factor, length=1.0, n_points=4)
    r0, r1 = base.evaluate(range(4), method=method), scaled.evaluate(range(4), method=method)
    assert r1.status == "optimal" and solved_directly(r1)
    assert r1.duration == pytest.approx(r0.duration / np.sqrt(factor), rel=1e-6)
    assert r1.a.max() == pytest.approx(r0.a.max() * factor, rel=1e-5)


def test_paper_torques_scaled(paper, orders):
    """The paper arm with torque limits x1e4 (sdot^2 ~1e4 times larger) still solves optimal."""
    big = toptour.paper_example(torque_limit=140.0e4)
    r = big.evaluate(orders[2])
    assert r.status == "optimal"
    assert r.a.max() > 1e2 * paper.evaluate(orders[2]).a.max()


def test_toppra_rejects_knot_speeds(paper_knots):
    with pytest.raises(toptour.ProblemError, match="knot_speed"):
        paper_knots.evaluate(range(11), method="toppra")


def test_unknown_method_and_scheme(paper):
    with pytest.raises(toptour.ProblemError, match="method"):
        paper.evaluate(range(11), method="magic")
    with pytest.raises(toptour.ProblemError, match="scheme"):
        paper.evaluate(range(11), scheme="trapezoid")
    with pytest.raises(toptour.ProblemError, match="scheme"):
        paper.evaluate(range(11), method="toppra", scheme="hull")


@pytest.mark.parametrize("scheme", ["hull", "interpolation"])
def test_idle_joint_with_round_off_motion(scheme):
    """A joint that moves only by round-off (IK noise ~1e-12 rad, as a wrist held at -pi/2)
    gives rows whose coefficients are ~1e-24 against their bounds; the solve must still be
    optimal and equal the problem without that joint."""
    rng = np.random.default_rng(0)
    x = np.array([0.0, 0.4, 1.1, 0.7, 1.6])
    pts = np.column_stack([x, -np.pi / 2 + 1e-12 * rng.standard_normal(x.size)])
    kw = dict(torque_limit=2.0, velocity_limit=1.5)
    two = TraversalProblem(DoubleIntegrator(2), pts, **kw)
    one = TraversalProblem(DoubleIntegrator(1), x[:, None], **kw)
    order = list(range(x.size))
    r2 = two.evaluate(order, n_grid=200, scheme=scheme)
    r1 = one.evaluate(order, n_grid=200, scheme=scheme)
    assert r2.status == r1.status == "optimal"
    assert r2.duration == pytest.approx(r1.duration, rel=1e-6)


@pytest.mark.parametrize("scheme", ["hull", "endpoints", "interpolation", "collocation",
                                    "midpoint"])
def test_trapezoidal_profile_with_speed_limit(scheme):
    """|qd| <= v and |qdd| <= a on a straight line: T = L / v + v / a (L >= v^2 / a).

    L = 3, a = 2, v = 2: the switches at s = 1/3 and 2/3 fall on grid points for N = 300.
    """
    robot = DoubleIntegrator(1)
    prob = TraversalProblem(robot, np.linspace(0, 3.0, 3)[:, None], acceleration_limit=2.0,
                            velocity_limit=2.0)
    r = prob.evaluate([0, 1, 2], n_grid=300, scheme=scheme)
    assert r.status == "optimal"
    assert r.duration == pytest.approx(3.0 / 2.0 + 2.0 / 2.0, rel=1e-6)
    assert r.limit_ratios()["velocity"] <= 1 + 1e-6


def test_speed_limits_convex_vs_toppra(paper):
    """Joint speed limits (toppra: JointVelocityConstraint, bounds on x) on the paper paths."""
    from toptour import TraversalProblem as TP

    prob = TP(paper.robot, paper.points, torque_limit=140.0, velocity_limit=[2.0, 3.0])
    rng = np.random.default_rng(8)
    for order in [rng.permutation(11) for _ in range(4)]:
        ours = prob.evaluate(order, scheme="interpolation", n_grid=400)
        theirs = prob.evaluate(order, method="toppra", n_grid=400)
        assert ours.status == "optimal" and theirs.status == "feasible"
        assert theirs.duration >= ours.duration * (1 - 1e-3)
        assert theirs.duration <= ours.duration * 1.006
        hull = prob.evaluate(order)
        ratios = hull.limit_ratios(32)
        assert ratios["velocity"] <= 1.005 and ratios["torque"] <= 1.005


def test_reused_solver_equals_fresh_solver(paper, orders):
    """Data updates of one Clarabel solver give bit-for-bit the fresh solver's answer, so a
    result does not depend on what the process solved before (serial == parallel)."""
    first = [paper.evaluate(o, method="clarabel", reuse=True).a for o in orders[:5]]
    fresh = [paper.evaluate(o, method="clarabel", reuse=False).a for o in orders[:5]]
    again = [paper.evaluate(o, method="clarabel", reuse=True).a
             for o in reversed(orders[:5])][::-1]
    for x, y, z in zip(first, fresh, again, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)


def test_dense_resampling_skips_only_intervals_far_from_their_limits(monkeypatch):
    """The certificate resamples a coarse interval (16 points) only where a row could reach
    its limit. On a coarse grid with a joint speed limit, where certifying without any
    resampling lets the 16-point use exceed 1.005, the gated certificate still holds every
    limit there, while it resamples fewer intervals than resampling every coarse one."""
    from toptour.topp import certify

    paper = toptour.paper_example()
    prob = TraversalProblem(robot=paper.robot, points=paper.points, boundary_speed=(0.0, 0.0),
                            torque_limit=140.0, velocity_limit=2.0)

    def worst16(res):
        d = res.discretization
        k, u, s, seg, a_d, b_d = certify.dense_samples(d.grid, res.a, res.b, certify.N_DENSE)
        return float(d.timing.rows_at(s, seg).ratios(a_d, b_d).max())

    rng = np.random.default_rng(0)
    unsafe, fewer = 0, 0
    for _ in range(6):
        order = rng.permutation(11)
        res = prob.evaluate(order, n_grid=20)
        assert res.status == "optimal"
        assert worst16(res) <= 1 + certify.DENSE_TOL
        with monkeypatch.context() as m:
            m.setattr(certify, "HEADROOM_FACTOR", -np.inf)  # never resample
            bare = prob.evaluate(order, n_grid=20)
            unsafe += bare.status == "optimal" and worst16(bare) > 1 + certify.DENSE_TOL
            m.setattr(certify, "HEADROOM_FACTOR", np.inf)  # resample every coarse interval
            every = certify.check(res.discretization, res.a, res.b)
        fewer += certify.check(res.discretization, res.a, res.b).dense_points < every.dense_points
    assert unsafe > 0  # resampling is needed here
    assert fewer > 0  # and the condition did skip intervals
