"""Property tests (hypothesis) and numerical edge cases of the inner solve."""

import numpy as np
import pytest
from conftest import solved_directly
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import toptour
from toptour import PlanarTwoLink, TraversalProblem

ROBOT = PlanarTwoLink()


@st.composite
def instances(draw):
    n = draw(st.integers(3, 5))
    pts = draw(st.lists(st.tuples(st.floats(-3.0, 3.0), st.floats(-2.5, 2.5)),
                        min_size=n, max_size=n))
    pts = np.array(pts)
    if np.min(np.abs(np.diff(pts, axis=0)).max(axis=1)) < 0.05:
        pts[:, 0] += np.arange(n) * 0.1  # keep consecutive points apart
    torque = draw(st.floats(40.0, 300.0))
    velocity = draw(st.one_of(st.none(), st.floats(1.0, 6.0)))
    return pts, torque, velocity


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(instances())
def test_convex_and_toppra_agree_or_both_infeasible(inst):
    """Same path, grid and scheme. The convex optimum is never beaten (beyond 0.1%); toppra's
    greedy pass may be slower where the grid is coarse for the path (measured: median 3e-6,
    max 1.4% over 60 random instances at N = 100), so the upper side allows 3%."""
    pts, torque, velocity = inst
    try:
        prob = TraversalProblem(ROBOT, pts, torque_limit=torque, velocity_limit=velocity)
    except ValueError:
        return  # a generated point set with two equal points is rejected, as it should be
    order = range(len(pts))
    ours = prob.evaluate(order, n_grid=100, scheme="interpolation")
    theirs = prob.evaluate(order, method="toppra", n_grid=100)
    assert ours.success == theirs.success, (ours.message, theirs.message)
    if ours.success:
        assert theirs.duration >= ours.duration * (1 - 1e-3)
        assert theirs.duration <= ours.duration * 1.03


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(instances())
def test_sampled_trajectory_respects_limits(inst):
    pts, torque, velocity = inst
    try:
        prob = TraversalProblem(ROBOT, pts, torque_limit=torque, velocity_limit=velocity)
    except ValueError:
        return
    r = prob.evaluate(range(len(pts)), n_grid=100)
    if not r.success:
        assert r.status == "infeasible"
        return
    traj = r.sample(0.0005)
    assert np.abs(traj.tau).max() <= 1.005 * torque
    if velocity is not None:
        assert np.abs(traj.qd).max() <= 1.005 * velocity


def straight_line(length, n=4):
    base = np.array([0.3, 1.2])
    return base + np.linspace(0, 1, n)[:, None] * length * np.array([1.0, 0.5])


@pytest.mark.parametrize("length", [1e-7, 1e-4, 1e-1])
def test_tiny_motions(length):
    """Tiny motions (toppra's robustness suite goes to 1e-7 rad): T ~ sqrt(length)."""
    small = TraversalProblem(ROBOT, straight_line(length), torque_limit=140.0)
    ref = TraversalProblem(ROBOT, straight_line(1e-2), torque_limit=140.0)
    r = small.evaluate(range(4), n_grid=60)
    assert r.status == "optimal" and solved_directly(r)
    # for small motions gravity and Coriolis terms barely change along the path, so the
    # time scales as sqrt(length) (bang-bang on a straight line)
    expect = ref.evaluate(range(4), n_grid=60).duration * np.sqrt(length / 1e-2)
    assert r.duration == pytest.approx(expect, rel=0.02)


def test_joint_that_does_not_move_on_a_segment():
    pts = np.array([[0.3, 1.0], [0.3, 1.5], [0.8, 1.5], [0.8, 2.0]])
    prob = TraversalProblem(ROBOT, pts, torque_limit=140.0, path="cubic")
    r = prob.evaluate(range(4), n_grid=60)
    t = prob.evaluate(range(4), n_grid=60, method="toppra")
    assert r.status == "optimal" and t.status == "feasible"
    assert t.duration >= r.duration * (1 - 1e-3)


@pytest.mark.parametrize("torque", [1e6, 1e9])
def test_huge_sdot_squared(torque):
    prob = TraversalProblem(ROBOT, straight_line(0.5), torque_limit=torque)
    r = prob.evaluate(range(4), n_grid=60)
    assert r.status == "optimal"
    ref = TraversalProblem(ROBOT, straight_line(0.5), torque_limit=1e4).evaluate(
        range(4), n_grid=60)
    # gravity is negligible against these limits: T ~ 1 / sqrt(torque)
    assert r.duration == pytest.approx(ref.duration * np.sqrt(1e4 / torque), rel=0.02)


@pytest.mark.parametrize("r", [1.8, 1.8 - 1e-12, 0.2, 0.2 + 1e-12])
def test_near_singular_ik(r):
    """At the edge of the workspace (arm stretched or folded) IK still inverts FK."""
    for th in np.linspace(-3.0, 3.0, 7):
        p = r * np.array([np.cos(th), np.sin(th)])
        for elbow in (1, -1):
            q = ROBOT.ik_branch(p, elbow=elbow)
            np.testing.assert_allclose(ROBOT.forward_kinematics(q), p, atol=1e-6)


@pytest.mark.parametrize("method, options, name", [
    ("clarabel", {"max_iter": 3}, "Clarabel"),
    ("ipm", {"max_iter": 3, "fallback": False}, "reduced accuracy|solver error")])
def test_solver_stopped_early_is_never_optimal(method, options, name):
    import re

    prob = TraversalProblem(ROBOT, straight_line(0.5), torque_limit=140.0)
    r = prob.evaluate(range(4), n_grid=60, method=method, **options)
    assert r.status in ("inaccurate", "solver_error")
    assert re.search(name, r.message), r.message
    if r.status == "solver_error":
        assert r.duration == float("inf")


def test_ipm_falls_back_to_clarabel_and_says_so():
    prob = TraversalProblem(ROBOT, straight_line(0.5), torque_limit=140.0)
    r = prob.evaluate(range(4), n_grid=60, method="ipm", max_iter=3)
    ref = prob.evaluate(range(4), n_grid=60, method="clarabel")
    assert r.status == "optimal" and "clarabel (ipm:" in r.stats.extra["fallback"]
    assert r.duration == pytest.approx(ref.duration, rel=1e-9)


# -- never a wrong answer called optimal: limits of very different scales ---------------------
@st.composite
def scaled_limits(draw):
    """Limits spanning 1e-6..1e6 in every family (each family present or not)."""
    scale = st.floats(-6.0, 6.0)
    torque = 10 ** draw(scale) * 140.0 if draw(st.booleans()) else None
    velocity = 10 ** draw(scale) if draw(st.booleans()) else None
    accel = 10 ** draw(scale) if draw(st.booleans()) else None
    tool = 10 ** draw(scale) if draw(st.booleans()) else None
    if torque is None and velocity is None and accel is None and tool is None:
        torque = 140.0
    return torque, velocity, accel, tool


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scaled_limits(), st.integers(0, 2**31 - 1))
def test_optimal_only_when_every_limit_holds_densely(limits, seed):
    """A result is "optimal" only if the dense resampling stays within 0.5% of every limit,
    in the original units, whatever the scales of the limits."""
    torque, velocity, accel, tool = limits
    base = toptour.paper_example()
    prob = TraversalProblem(ROBOT, base.points, torque_limit=torque, velocity_limit=velocity,
                            acceleration_limit=accel, tool_speed_limit=tool)
    order = np.random.default_rng(seed).permutation(11)
    r = prob.evaluate(order, n_grid=100)
    if r.status == "optimal":
        worst = r.limit_ratios()["worst"]
        assert worst <= 1.005, (r.limit_ratios(), limits)
        traj = r.sample(r.duration / 4000)
        if torque is not None:
            assert np.abs(traj.tau).max() <= 1.005 * torque
        if velocity is not None:
            assert np.abs(traj.qd).max() <= 1.005 * velocity
        if tool is not None:
            assert traj.tool_speed.max() <= 1.005 * tool
    else:
        assert not r.success


def test_tiny_velocity_limit_beside_torque_is_certified():
    """Issue case: joint speed 1e-3 rad/s beside 140 N·m. The speed alone forces
    T >= max_j (path length in joint j) / 1e-3; the old scaling returned 7277 s, 8.8x over."""
    base = toptour.paper_example()
    order = np.arange(11)
    both = TraversalProblem(ROBOT, base.points, torque_limit=140.0, velocity_limit=1e-3)
    only = TraversalProblem(ROBOT, base.points, velocity_limit=1e-3)
    r = both.evaluate(order)
    v = only.evaluate(order)
    assert r.status == "optimal" and v.status == "optimal"
    assert r.limit_ratios()["worst"] <= 1.005
    s = np.linspace(0, 1, 20001)
    dq = both.timing(order).path(s, order=1)
    bound = np.trapezoid(np.abs(dq), s, axis=0).max() / 1e-3  # time at full joint speed
    assert r.duration >= bound * (1 - 1e-3)
    assert r.duration >= v.duration * (1 - 1e-6)  # a relaxation cannot be slower


def test_every_limit_huge_is_not_below_the_torque_relaxation():
    base = toptour.paper_example()
    order = np.arange(11)
    allh = TraversalProblem(ROBOT, base.points, torque_limit=1e9, velocity_limit=1e9,
                            acceleration_limit=1e9, tool_speed_limit=1e9).evaluate(order)
    torque_only = TraversalProblem(ROBOT, base.points, torque_limit=1e9).evaluate(order)
    assert torque_only.status == "optimal"
    assert allh.status in ("optimal", "inaccurate")
    if allh.status == "optimal":
        assert allh.duration >= torque_only.duration * (1 - 1e-6)
        assert allh.limit_ratios()["worst"] <= 1.005


def test_hull_holds_a_tool_speed_limit_between_grid_points():
    base = toptour.paper_example()
    prob = TraversalProblem(ROBOT, base.points, tool_speed_limit=1.0)
    rng = np.random.default_rng(3)
    for order in [np.arange(11)] + [rng.permutation(11) for _ in range(3)]:
        r = prob.evaluate(order, n_grid=200)
        assert r.status == "optimal"
        assert r.sample(r.duration / 5000).tool_speed.max() <= 1.005
        assert r.limit_ratios()["tool_speed"] <= 1.005


def test_asymmetric_velocity_limit_is_honoured():
    base = toptour.paper_example()
    lim = [[-1.0, -1.0], [2.0, 2.0]]
    order = np.arange(11)
    asym = TraversalProblem(ROBOT, base.points, velocity_limit=lim).evaluate(order)
    sym = TraversalProblem(ROBOT, base.points, velocity_limit=1.0).evaluate(order)
    assert asym.status == sym.status == "optimal"
    qd = asym.sample(asym.duration / 4000).qd
    assert qd.min() >= -1.005 and qd.max() <= 2.01
    assert qd.max() > 1.1  # it does use the larger positive limit
    assert asym.duration < sym.duration
