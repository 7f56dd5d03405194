"""Third-order limits (jerk, torque rate) and the continuous-acceleration profile."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER_TOML

import toptour
from toptour.cli import trajectory_columns, write_trajectory
from toptour.constraints.third_order import JerkLimit, TorqueRateLimit, dynamics_derivatives
from toptour.io.problem_file import loads_problem
from toptour.topp.smooth import SmoothParameterization


def _random_problem(rng, n_points=5, **limits):
    robot = toptour.PlanarTwoLink()
    pts = np.cumsum(rng.uniform(-1.2, 1.2, size=(n_points, 2)), axis=0)
    return toptour.TraversalProblem(robot, pts, torque_limit=140.0, path="cubic", **limits)


def _fd_rates(traj):
    """Jerk and torque rate by finite differences of the 1 kHz samples (rad/s^3, N·m/s)."""
    dt = np.diff(traj.t)[:, None]
    return np.diff(traj.qdd, axis=0) / dt, np.diff(traj.tau, axis=0) / dt


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sampled_jerk_and_torque_rate_within_limits(seed):
    """On random C2 paths, the 1 kHz samples keep every limit within 1 %, jerk and torque
    rate computed by finite differences of the sampled qdd and tau."""
    rng = np.random.default_rng(seed)
    jerk = rng.uniform(100.0, 600.0, size=2)
    rate = rng.uniform(800.0, 4000.0, size=2)
    prob = _random_problem(rng, jerk_limit=jerk, torque_rate_limit=rate)
    res = prob.evaluate(range(prob.n_points), n_grid=60)
    assert isinstance(res, SmoothParameterization)
    assert res.status == "feasible", res.message
    assert "converged" in res.message
    traj = res.sample(0.001)
    fd_jerk, fd_rate = _fd_rates(traj)
    assert np.all(np.abs(fd_jerk) <= 1.01 * jerk)
    assert np.all(np.abs(fd_rate) <= 1.01 * rate)
    assert np.abs(traj.tau).max() <= 1.01 * 140.0
    # the analytic jerk of the samples agrees with the differences (except across the jumps
    # of the path jerk at grid points, where a difference averages both sides)
    mid_jerk = 0.5 * (traj.qddd[1:] + traj.qddd[:-1])
    assert np.median(np.abs(mid_jerk - fd_jerk)) <= 1e-3 * jerk.max()
    assert np.abs(fd_jerk).max() <= 1.001 * np.abs(traj.qddd).max()
    ratios = res.limit_ratios()
    assert {"torque", "jerk", "torque_rate"} <= set(ratios)
    assert ratios["worst"] <= 1.005
    # rest to rest, with zero acceleration at both ends (jerk-limited start and stop)
    assert np.abs(traj.qd[[0, -1]]).max() < 1e-9
    assert np.abs(traj.qdd[[0, -1]]).max() < 1e-6
    # each step was certified, and T never increased
    hist = res.extra["history"]
    assert all(b <= a for a, b in zip(hist, hist[1:], strict=False))
    assert res.duration == pytest.approx(hist[-1])
    assert res.duration >= res.extra["T0"]


def test_without_third_order_limits_acceleration_is_continuous():
    rng = np.random.default_rng(5)
    prob = _random_problem(rng)
    res = prob.evaluate(range(prob.n_points), method="sequential", n_grid=60)
    assert res.status == "optimal"
    def step(r, dt):  # largest change of qdd from one sample to the next
        return np.abs(np.diff(r.sample(dt).qdd, axis=0)).max()

    # continuous: the largest step halves with the sampling step; piecewise-constant sddot
    # jumps by the same amount at any rate
    assert step(res, 0.00025) < 0.6 * step(res, 0.0005)
    piecewise = prob.evaluate(range(prob.n_points), n_grid=60)
    assert step(piecewise, 0.00025) > 0.9 * step(piecewise, 0.0005)
    assert res.limit_ratios()["torque"] <= 1.005
    # a different discretization of the same problem (its end intervals refined): close
    assert res.duration == pytest.approx(piecewise.duration, rel=0.05)


def test_torque_rate_coefficients_match_inverse_dynamics():
    """d tau / dt from the row coefficients equals the time derivative of ID along the
    sampled trajectory (two independent computations)."""
    rng = np.random.default_rng(7)
    prob = _random_problem(rng, torque_rate_limit=3000.0)
    res = prob.evaluate(range(prob.n_points), n_grid=40)
    traj = res.sample(0.01)
    timing = res.timing
    seg = timing.path.segment_index(traj.s)
    data = timing.path_data(traj.s, seg)
    rows = TorqueRateLimit(-np.full(2, 3000.0), np.full(2, 3000.0)).rows3(data)
    sdot = np.linalg.norm(traj.qd, axis=1) / np.linalg.norm(data.dq, axis=1)
    k, u = res.profile.locate(traj.t)
    a, b, j = res.profile.at(k, u)
    np.testing.assert_allclose(np.sqrt(a), sdot, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(rows.values(a, b, j), traj.tau_rate, rtol=1e-5, atol=1e-3)
    m, c, g, *_ = dynamics_derivatives(data)
    np.testing.assert_allclose(m * b[:, None] + c * a[:, None] + g, traj.tau, atol=1e-8)


def test_other_methods_refuse_third_order_limits():
    prob = _random_problem(np.random.default_rng(1), jerk_limit=300.0)
    assert prob.default_method == "sequential"
    for method in ("convex", "toppra", "rbf"):
        with pytest.raises(toptour.ProblemError, match=r"method: .*third-order.*'sequential'"):
            prob.evaluate(range(prob.n_points), method=method, n_grid=40)


def test_third_order_limits_need_a_c2_path(paper):
    with pytest.raises(toptour.ProblemError, match=r"path: .*cubic"):
        toptour.TraversalProblem(paper.robot, paper.points, torque_limit=140.0,
                                 jerk_limit=100.0)
    with pytest.raises(toptour.ProblemError, match=r"jerk_limit\[:, 1\]: .*both signs"):
        toptour.TraversalProblem(paper.robot, paper.points, torque_limit=140.0, path="cubic",
                                 jerk_limit=[[-1.0, 1.0], [1.0, 2.0]])
    with pytest.raises(toptour.ProblemError, match=r"torque_rate_limit\[1\]"):
        toptour.TraversalProblem(paper.robot, paper.points, torque_limit=140.0, path="cubic",
                                 torque_rate_limit=[10.0, -1.0])


def test_jerk_limit_is_honoured_asymmetric():
    rng = np.random.default_rng(3)
    lim = np.array([[-150.0, -400.0], [300.0, 200.0]])
    prob = _random_problem(rng, n_points=4, jerk_limit=lim)
    res = prob.evaluate(range(4), n_grid=40)
    assert res.success, res.message
    q3 = res.sample(0.001).qddd
    assert np.all(q3 <= 1.005 * lim[1]) and np.all(q3 >= 1.005 * lim[0])
    assert isinstance(prob.limits.get("jerk"), JerkLimit)


def test_problem_file_keys_and_default_method():
    text = PAPER_TOML.replace("torque = 140.0", "torque = 140.0\njerk = 300.0\n"
                              "torque_rate = [2000.0, 3000.0]") + '[inner]\npath = "cubic"\n'
    pf = loads_problem(text)
    assert pf.inner["method"] == "sequential"
    assert {"jerk", "torque_rate"} <= set(pf.problem.limits.families)
    with pytest.raises(toptour.ProblemError, match=r"\[limits\] jerk: expected"):
        loads_problem(PAPER_TOML.replace("torque = 140.0", "torque = 140.0\njerk = 'fast'"))


def test_trajectory_csv_names_the_joints(tmp_path):
    rng = np.random.default_rng(4)
    prob = _random_problem(rng, n_points=3, jerk_limit=400.0)
    traj = prob.evaluate(range(3), n_grid=30).sample(0.01)
    head = trajectory_columns(traj)
    assert head[:4] == ["t", "s", "q1", "q2"] and "qddd1" in head and "tau_rate2" in head

    class Named:
        joint_names = ("shoulder", "elbow")

        def joint_label(self, j):
            return self.joint_names[j]

    write_trajectory(tmp_path / "t.csv", traj, Named())
    first = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert first[2:4] == ["q_shoulder", "q_elbow"] and "tau_rate_elbow" in first
    assert len(first) == 2 + 6 * 2 + 1


def test_default_inner_path_unchanged(paper):
    """No third-order limits: the default method and its T are those of the convex program
    (the default exact back end against Clarabel: two solvers, agreeing to their tolerance)."""
    assert paper.default_method == "convex"
    res = paper.evaluate(range(11), n_grid=100)
    assert res.method == "convex" and res.status == "optimal"
    assert res.duration == pytest.approx(
        paper.evaluate(range(11), method="clarabel", n_grid=100).duration, rel=1e-7)


def test_sequential_refusals_and_infeasible_status():
    rng = np.random.default_rng(6)
    robot = toptour.PlanarTwoLink()
    pts = np.cumsum(rng.uniform(-1.0, 1.0, size=(4, 2)), axis=0)
    moving = toptour.TraversalProblem(robot, pts, torque_limit=140.0, path="cubic",
                                      jerk_limit=300.0, boundary_speed=(0.5, 0.0))
    with pytest.raises(toptour.ProblemError, match="boundary_speed"):
        moving.evaluate(range(4), n_grid=30)
    knots = toptour.TraversalProblem(robot, pts, torque_limit=140.0, path="cubic",
                                     jerk_limit=300.0, knot_speed=0.5)
    with pytest.raises(toptour.ProblemError, match="knot_speed"):
        knots.evaluate(range(4), n_grid=30)
    weak = toptour.TraversalProblem(robot, pts, torque_limit=1.0, path="cubic",
                                    jerk_limit=300.0)  # gravity alone needs more
    res = weak.evaluate(range(4), n_grid=30)
    assert res.status == "infeasible" and res.duration == float("inf")
    with pytest.raises(toptour.NoSolutionError):
        res.sample(0.01)
