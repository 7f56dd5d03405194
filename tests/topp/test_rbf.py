"""The paper's RBF method (section 3.1, eq. 15-21): identities, bounds and cross-checks."""

import numpy as np
import pytest
from conftest import KNOT_FEASIBLE_ORDER, DoubleIntegrator
from scipy.integrate import quad

import toptour
from toptour.topp.solvers import rbf

CONVEX_SCHEMES = ("hull", "endpoints", "interpolation", "collocation", "midpoint")


def line_problem():
    """Unit-mass double integrator along a straight 3 m line, |tau| <= 2, rest to rest."""
    return toptour.TraversalProblem(DoubleIntegrator(1), np.linspace(0.0, 3.0, 3)[:, None],
                                    torque_limit=2.0)


def test_gaussian_basis_derivative_and_truncation():
    centres = np.linspace(0.0, 1.0, 41)
    delta = 0.03
    s = np.random.default_rng(0).uniform(0, 1, 50)
    Phi, dPhi = rbf.gaussian_basis(s, centres, delta)
    exact = np.exp(-0.5 * ((s[:, None] - centres[None, :]) / delta) ** 2)
    np.testing.assert_allclose(Phi.toarray(), exact, atol=1e-15)
    h = 1e-6
    fd = (rbf.gaussian_basis(s + h, centres, delta)[0]
          - rbf.gaussian_basis(s - h, centres, delta)[0]).toarray() / (2 * h)
    np.testing.assert_allclose(dPhi.toarray(), fd, atol=1e-6 * np.abs(fd).max())


@pytest.mark.parametrize("delta_f, eps_f", [(1, 0.1), (2, 0.1), (2, 1.0), (4, 0.1)])
def test_true_time_never_below_convex(paper, orders, delta_f, eps_f):
    """On the same grid the RBF profile's true time is not below the convex optimum.

    Not a theorem (the RBF limits hold only at the grid points, the convex ones with b constant
    per interval); checked against the least restrictive convex scheme on each order.
    """
    N = 100
    for order in orders[:3]:
        timing = paper.timing(order)
        best = min(toptour.solve(timing, n_grid=N, scheme=sc).duration for sc in CONVEX_SCHEMES)
        sigma = rbf.build_program(timing, N).sigma
        r = toptour.solve(timing, method="rbf", n_grid=N, delta=delta_f / N, eps=eps_f * sigma)
        assert r.status == "optimal"
        assert r.duration >= best * (1 - 1e-6), (order, r.duration, best)


def test_cvxpy_and_slsqp_reach_the_same_optimum():
    prob = line_problem()
    N = 20
    timing = prob.timing([0, 1, 2])
    sigma = rbf.build_program(timing, N).sigma
    kw = {"n_grid": N, "delta": 1.0 / N, "eps": 0.1 * sigma}
    a = toptour.solve(timing, method="rbf", solver="cvxpy", **kw)
    b = toptour.solve(timing, method="rbf", solver="slsqp", **kw)
    assert a.status == b.status == "optimal"
    assert b.extra["rectangle_time"] == pytest.approx(a.extra["rectangle_time"], rel=1e-6)
    assert b.duration == pytest.approx(a.duration, rel=1e-4)


def test_slsqp_never_beats_the_convex_program(paper):
    """The program is convex: a feasible SLSQP point cannot have a lower objective."""
    timing = paper.timing(range(11))
    N = 20
    sigma = rbf.build_program(timing, N).sigma
    for delta_f, eps_f in [(1, 0.1), (2, 0.1), (2, 1.0)]:
        kw = {"n_grid": N, "delta": delta_f / N, "eps": eps_f * sigma}
        a = toptour.solve(timing, method="rbf", **kw)
        b = toptour.solve(timing, method="rbf", solver="slsqp", **kw)
        assert a.status == "optimal"
        if b.success:
            assert b.extra["rectangle_time"] >= a.extra["rectangle_time"] * (1 - 1e-7)


@pytest.mark.parametrize("knots", [False, True])
def test_constraints_hold_where_imposed(paper, paper_knots, knots):
    prob, order = (paper_knots, KNOT_FEASIBLE_ORDER) if knots else (paper, list(range(11)))
    timing = prob.timing(order)
    r = toptour.solve(timing, method="rbf", n_grid=120)
    assert r.status == "optimal"
    w = r.extra["weights"]
    assert np.all(w >= 0)
    grid = r.extra["grid"]
    prog = r.extra["program"]
    # every grid point, and the interior knots again on their left-hand segment
    seg = np.append(grid.segment, grid.segment[-1])
    inner = grid.knot_index[1:-1]
    s = np.concatenate([grid.s, grid.s[inner]])
    segment = np.concatenate([seg, grid.segment[inner - 1]])
    a, b = prog.profile(w, s)
    rows = timing.rows_at(s, segment)
    assert rows.ratios(a, b).max() <= 1 + 1e-6
    assert a.min() >= -1e-9 * a.max()
    # prescribed speeds at the knots: rest at both ends, 2 m/s inside when asked
    a_knots = a[grid.knot_index]
    speed = timing.tool_speed_factor(grid.s[grid.knot_index]) * np.sqrt(np.maximum(a_knots, 0))
    np.testing.assert_allclose(speed[[0, -1]], 0.0, atol=1e-4)
    if knots:
        np.testing.assert_allclose(speed[1:-1], 2.0, atol=1e-4)


def test_time_identities(paper):
    """Rectangle time (eq. 20) and true time, recomputed independently from the weights."""
    timing = paper.timing(range(11))
    r = toptour.solve(timing, method="rbf", n_grid=60)
    w, grid = r.extra["weights"], r.extra["grid"]
    delta, eps = r.extra["delta"], r.extra["eps"]

    def a_of(s):  # eq. 15 written out here, not through toptour's basis code
        s = np.atleast_1d(s)
        return np.exp(-((s[:, None] - grid.s[None, :]) ** 2) / (2 * delta**2)) @ w - eps

    mid = 0.5 * (grid.s[:-1] + grid.s[1:])
    assert r.extra["rectangle_time"] == pytest.approx(np.sum(grid.ds / np.sqrt(a_of(mid))),
                                                      rel=1e-9)

    def inv_speed(s):
        return 1.0 / np.sqrt(max(float(a_of(s)[0]), 1e-300))

    true, _ = quad(inv_speed, 0.0, 1.0, points=grid.s[grid.knot_index[1:-1]], limit=500)
    assert r.duration == pytest.approx(true, rel=2e-3)
    assert r.extra["true_time"] == r.duration
    # the rectangle rule underestimates near the rest points, where a -> 0
    assert r.extra["rectangle_time"] < r.duration


@pytest.mark.parametrize("delta_f, eps_f", [(1, 0.1), (2, 0.1), (2, 1.0), (4, 0.3)])
def test_acceleration_from_rest_is_capped(paper, delta_f, eps_f):
    """w >= 0 and a(0) = 0 give b(0) <= eps / (2 delta^2), the bound in the module docstring."""
    timing = paper.timing(range(11))
    N = 80
    sigma = rbf.build_program(timing, N).sigma
    r = toptour.solve(timing, method="rbf", n_grid=N, delta=delta_f / N, eps=eps_f * sigma)
    assert r.success
    cap = r.extra["start_accel_cap"]
    assert cap == pytest.approx(r.extra["eps"] / (2 * r.extra["delta"] ** 2))
    assert 0 < r.extra["start_accel"] <= cap * (1 + 1e-9)
    assert -cap * (1 + 1e-9) <= r.extra["b_grid"][-1] < 0


def test_result_interface(paper):
    order = [3, 1, 4, 0, 5, 9, 2, 6, 8, 7, 10]
    r = paper.evaluate(order, method="rbf", n_grid=80)
    assert r.success and r.method == "rbf" and r.scheme == "rbf-grid"
    assert r.order == order
    fine = r.discretization.grid
    assert fine.n_intervals == 80 * r.extra["refine"]
    traj = r.sample(0.002)
    assert traj.t[-1] == pytest.approx(r.duration)
    np.testing.assert_allclose(traj.q[0], paper.points[order[0]], atol=1e-9)
    np.testing.assert_allclose(traj.q[-1], paper.points[order[-1]], atol=1e-9)
    # the fine profile is the RBF a(s) at the fine points, its chord slopes the RBF b = a'/2
    # at the fine midpoints (to O(ds_fine^2))
    prog, w = r.extra["program"], r.extra["weights"]
    a_ex, _ = prog.profile(w, fine.s)
    np.testing.assert_allclose(r.a, np.maximum(a_ex, 0.0), atol=1e-12)
    _, b_mid = prog.profile(w, 0.5 * (fine.s[:-1] + fine.s[1:]))
    assert np.abs(r.b - b_mid).max() <= 1e-3 * np.abs(b_mid).max()
    ratios = r.limit_ratios()
    assert set(ratios) == {"torque", "worst"}
    assert r.summary()["method"] == "rbf"


def test_infeasible_is_a_status(paper_knots):
    r = paper_knots.evaluate(range(11), method="rbf", n_grid=60)
    assert r.status == "infeasible" and r.duration == np.inf and not r.success


def test_bad_options(paper):
    with pytest.raises(toptour.ProblemError, match="scheme"):
        paper.evaluate(range(11), method="rbf", scheme="hull")
    with pytest.raises(toptour.ProblemError, match="solver"):
        paper.evaluate(range(11), method="rbf", solver="fmincon")
    with pytest.raises(toptour.ProblemError, match="refine"):
        paper.evaluate(range(11), method="rbf", refine=0)
    with pytest.raises(toptour.ProblemError, match="delta"):
        paper.evaluate(range(11), method="rbf", delta=-1.0)
