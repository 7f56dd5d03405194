"""The banded interior-point solver (topp.solvers.ipm) against Clarabel, KKT, proofs, edges."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import toptour
from toptour.topp.diagnose import explain_fixed
from toptour.topp.discretization import SCHEMES
from toptour.topp.solvers.clarabel_ import solve_clarabel as solve_convex
from toptour.topp.solvers.ipm import (
    IpmOptions,
    canonical_arrays,
    solve_ipm,
)
from toptour.topp.solvers.ipm import solve_discretization as _ipm_solve

# without numba the kernels run as plain Python: correct, but far too slow for this file
pytest.importorskip("numba")

#: the two orders of the paper example known feasible with 2 m/s knot speeds
KNOT_FEASIBLE = ([4, 3, 7, 2, 9, 10, 8, 5, 0, 6, 1], [4, 3, 5, 9, 10, 8, 0, 7, 1, 2, 6])
N_ORDERS = 24  # random orders per (example, scheme, N); benchmarks/ipm.py --validate: 200


def _orders(n_points, count, seed):
    rng = np.random.default_rng(seed)
    return [rng.permutation(n_points) for _ in range(count)]


def _compare(disc):
    """(Clarabel status, ipm status, relative T difference or None)."""
    ref = solve_convex(disc)
    if disc.infeasible:  # proved by the data alone; both solvers return it without solving
        return ref.status, _ipm_solve(disc, IpmOptions(fallback=False)).status, None
    ca = canonical_arrays(disc)
    res = solve_ipm(*ca.args())
    rel = None
    if ref.status == "optimal" and res.status == "optimal":
        rel = res.objective / np.sqrt(ca.sigma) / ref.duration - 1
    return ref.status, res.status, rel


def _check_agreement(prob, orders, N, scheme):
    decided = 0
    for order in orders:
        ref, ours, rel = _compare(prob.timing(order).discretize(N, scheme))
        if ref in ("optimal", "infeasible"):  # Clarabel's own "inaccurate" decides nothing
            decided += 1
            assert ours == ref, (list(order), N, scheme, ref, ours)
        assert ours != "solver_error" or ref not in ("optimal", "infeasible")
        if rel is not None:
            assert abs(rel) < 1e-6, (list(order), N, scheme, rel)
    assert decided >= len(orders) - 1


@pytest.mark.parametrize("N", [100, 200])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_paper_rest_to_rest_agrees_with_clarabel(paper, N, scheme):
    _check_agreement(paper, _orders(paper.n_points, N_ORDERS, N), N, scheme)


@pytest.mark.parametrize("N", [100, 200])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_paper_knot_speeds_agree_with_clarabel(paper_knots, N, scheme):
    orders = list(KNOT_FEASIBLE) + _orders(paper_knots.n_points, N_ORDERS, 7 + N)
    _check_agreement(paper_knots, orders, N, scheme)


def test_knot_feasible_orders_are_optimal(paper_knots):
    for order in KNOT_FEASIBLE:
        for scheme in ("hull", "interpolation"):
            ref, ours, rel = _compare(paper_knots.timing(order).discretize(200, scheme))
            assert ref == ours == "optimal"
            assert abs(rel) < 1e-6


def test_speed_limits_agree_with_clarabel(paper):
    prob = toptour.TraversalProblem(paper.robot, paper.points, torque_limit=140,
                                    velocity_limit=3.0, tool_speed_limit=2.5)
    for scheme in SCHEMES:
        _check_agreement(prob, _orders(prob.n_points, 4, 3), 200, scheme)


def test_six_axis_agrees_with_clarabel():
    pytest.importorskip("pinocchio")
    prob = toptour.six_axis_example()
    orders = [np.arange(prob.n_points)] + _orders(prob.n_points, 2, 5)
    for scheme in ("hull", "interpolation"):
        _check_agreement(prob, orders, 200, scheme)


# -- KKT and duals ------------------------------------------------------------------------------
def _grad_T(a, ds, free):
    """Gradient of T (numpy, written independently of the solver's kernels)."""
    u = np.sqrt(a)
    w = u[:-1] + u[1:]
    g = np.zeros_like(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        left = -ds / (u[:-1] * w**2)
        right = -ds / (u[1:] * w**2)
    np.add.at(g, np.arange(ds.size)[free[:-1]], left[free[:-1]])
    np.add.at(g, np.arange(1, ds.size + 1)[free[1:]], right[free[1:]])
    return g


def _T(a, ds):
    return float(np.sum(2 * ds / (np.sqrt(a[:-1]) + np.sqrt(a[1:]))))


@pytest.mark.parametrize("scheme", ["hull", "midpoint"])
@pytest.mark.parametrize("knots", [False, True])
def test_kkt_residuals_at_solver_tolerance(paper, paper_knots, scheme, knots):
    prob = paper_knots if knots else paper
    order = KNOT_FEASIBLE[0] if knots else [3, 1, 4, 0, 5, 9, 2, 6, 8, 7, 10]
    ca = canonical_arrays(prob.timing(order).discretize(200, scheme))
    res = solve_ipm(*ca.args(), tol=1e-9)
    assert res.status == "optimal"
    a, y, z = res.a, res.y, res.z
    free = np.ones(a.size, bool)
    free[ca.fixed_index] = False
    np.testing.assert_array_equal(a[ca.fixed_index], ca.fixed_value)
    assert np.all(a[free] > 0) and np.all(y >= 0) and np.all(z >= 0)
    assert np.all(z[~free] == 0)
    row = ca.p * a[ca.k] + ca.q * a[ca.k + 1]
    slack = ca.r - row
    assert slack.min() >= -1e-8 * (1 + np.abs(ca.r).max())  # primal feasibility
    g = _grad_T(a, ca.ds, free)
    # the gradient formula itself, by central differences at a few free points
    for i in np.flatnonzero(free)[:: max(1, free.sum() // 5)]:
        h = 1e-6 * a[i]
        ap, am = a.copy(), a.copy()
        ap[i] += h
        am[i] -= h
        assert abs((_T(ap, ca.ds) - _T(am, ca.ds)) / (2 * h) - g[i]) < 1e-5 * abs(g[i])
    gy = np.bincount(ca.k, ca.p * y, minlength=a.size) + np.bincount(
        ca.k + 1, ca.q * y, minlength=a.size)
    stat = (g + gy - z)[free]
    assert np.abs(stat).max() <= 1e-7 * (1 + np.abs(g[free]).max())  # stationarity
    T = _T(a, ca.ds)
    assert abs(T - res.objective) < 1e-12 * T
    comp = float(y @ np.abs(slack) + a[free] @ z[free])
    assert comp <= 1e-8 * T  # complementarity
    # the gap bounds the error of T: the Lagrangian dual at (y, z) is within it
    dual = T + float(y @ (row - ca.r)) - float(a[free] @ z[free])
    assert abs(T - dual) <= 1e-8 * T


def test_duals_are_sensitivities(paper):
    """Envelope theorem: dT/dr_e = -y_e, checked by re-solving with r_e moved."""
    ca = canonical_arrays(paper.timing([2, 0, 1, 3, 4, 5, 6, 7, 8, 9, 10]).discretize(100))
    res = solve_ipm(*ca.args(), tol=1e-11)
    assert res.status == "optimal"
    for e in np.argsort(res.y)[-3:]:
        h = 1e-5 * max(abs(ca.r[e]), 1e-3)
        r1, r2 = ca.r.copy(), ca.r.copy()
        r1[e] += h
        r2[e] -= h
        Tp = solve_ipm(ca.ds, ca.k, ca.p, ca.q, r1, ca.fixed_index, ca.fixed_value,
                       tol=1e-11).objective
        Tm = solve_ipm(ca.ds, ca.k, ca.p, ca.q, r2, ca.fixed_index, ca.fixed_value,
                       tol=1e-11).objective
        fd = (Tp - Tm) / (2 * h)
        assert fd == pytest.approx(-res.y[e], rel=2e-3)


# -- proofs of infeasibility ---------------------------------------------------------------
def _assert_farkas(cert, ds, k, p, q, r, fixed_index, fixed_value):
    """The certificate proves infeasibility: checked from the given arrays alone."""
    N = ds.size
    free = np.ones(N + 1, bool)
    free[fixed_index] = False
    af = np.zeros(N + 1)
    af[fixed_index] = fixed_value
    y = cert.y
    assert np.all(y >= 0) and y.sum() > 0
    p_free = np.where(free[k], p, 0.0)
    q_free = np.where(free[k + 1], q, 0.0)
    r_sub = r - np.where(free[k], 0.0, p * af[k]) - np.where(free[k + 1], 0.0, q * af[k + 1])
    comb = np.bincount(k, p_free * y, minlength=N + 1) + np.bincount(
        k + 1, q_free * y, minlength=N + 1)
    scale = np.bincount(k, np.abs(p_free) * y, minlength=N + 1) + np.bincount(
        k + 1, np.abs(q_free) * y, minlength=N + 1)
    assert np.all(comb[free] >= -1e-12 * scale[free])  # sum y_e row_e(a) >= 0 for a >= 0
    assert r_sub @ y < -1e-9 * (np.abs(r_sub) @ y)  # ... but must be <= r'^T y < 0
    assert r_sub @ y == pytest.approx(cert.bound)


def test_chain_infeasibility_is_proved():
    """a_0 = 0, a_N = 10, a_{k+1} - a_k <= 1: infeasible for N < 10, only via all rows."""
    for N, expect in ((5, "infeasible"), (9, "infeasible"), (10, "optimal"), (12, "optimal")):
        ds = np.full(N, 1.0 / N)
        k = np.arange(N)
        p, q, r = -np.ones(N), np.ones(N), np.ones(N)
        res = solve_ipm(ds, k, p, q, r, [0, N], [0.0, 10.0])
        assert res.status == expect, (N, res.message)
        if expect == "infeasible":
            _assert_farkas(res.certificate, ds, k, p, q, r, [0, N], [0.0, 10.0])
            np.testing.assert_allclose(res.certificate.y / res.certificate.y.max(), 1.0)
        else:
            assert np.all(np.diff(res.a) <= 1 + 1e-8)


def test_infeasible_paper_orders_have_certificates(paper_knots):
    found = 0
    for order in _orders(paper_knots.n_points, 10, 99):
        disc = paper_knots.timing(order).discretize(200, "hull")
        if disc.infeasible:
            continue
        ca = canonical_arrays(disc)
        res = solve_ipm(*ca.args())
        ref = solve_convex(disc).status
        assert res.status != "optimal" or ref == "optimal"
        if res.status == "infeasible":
            found += 1
            _assert_farkas(res.certificate, *ca.args())
    assert found >= 5


def test_generated_infeasible_never_optimal():
    """Random interval rows with a prescribed speed beyond what they allow somewhere."""
    rng = np.random.default_rng(4)
    for _ in range(30):
        N = int(rng.integers(2, 40))
        k = np.repeat(np.arange(N), 4)
        p = rng.normal(size=4 * N)
        q = rng.normal(size=4 * N)
        r = rng.uniform(0.1, 1.0, size=4 * N)
        ds = rng.uniform(0.5, 1.5, size=N) / N
        # a_j <= 1 everywhere, and a prescribed a_j = 3 in the middle: infeasible by a row
        # of a neighbouring interval only through the others' constraints
        k = np.concatenate([k, np.arange(N)])
        p = np.concatenate([p, np.ones(N)])
        q = np.concatenate([q, np.zeros(N)])
        r = np.concatenate([r, np.ones(N)])
        j = int(rng.integers(0, N))
        fi, fv = [j], [3.0]
        res = solve_ipm(ds, k, p, q, r, fi, fv)
        assert res.status == "infeasible"
        _assert_farkas(res.certificate, ds, k, p, q, r, fi, fv)


def test_rest_interval_and_failing_fixed_row_are_infeasible():
    ds = np.array([0.5, 0.5])
    res = solve_ipm(ds, [1], [1.0], [1.0], [1.0], [0, 1], [0.0, 0.0])
    assert res.status == "infeasible" and res.certificate.kind == "rest"
    res = solve_ipm(ds, [0, 1], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [0, 1], [1.0, 2.0])
    assert res.status == "infeasible" and res.certificate.kind == "row"
    _assert_farkas(res.certificate, ds, np.array([0, 1]), np.ones(2), np.ones(2), np.ones(2),
                   [0, 1], [1.0, 2.0])


# -- degenerate and analytic cases ----------------------------------------------------------
@pytest.mark.parametrize("u", [1e-4, 1.0, 1e9])
def test_bang_bang_analytic(u):
    """|b| <= u rest to rest on s in [0, 1]: a = 2 u min(s, 1 - s), T = 2 / sqrt(u)."""
    N = 40
    ds = np.full(N, 1.0 / N)
    k = np.concatenate([np.arange(N), np.arange(N)])
    p = np.concatenate([-np.ones(N), np.ones(N)])  # a_{k+1} - a_k <= 2 u ds, and reverse
    q = -p
    r = np.full(2 * N, 2 * u / N)
    res = solve_ipm(ds, k, p, q, r, [0, N], [0.0, 0.0])
    assert res.status == "optimal"
    assert res.objective == pytest.approx(2 / np.sqrt(u), rel=1e-9)
    s = np.linspace(0, 1, N + 1)
    np.testing.assert_allclose(res.a, 2 * u * np.minimum(s, 1 - s), rtol=1e-7, atol=1e-9 * u)


def test_n_equals_one():
    ds = np.array([1.0])
    # a_0 <= 1, a_1 <= 4, both free: T = 2 / (1 + 2)
    res = solve_ipm(ds, [0, 0], [1.0, 0.0], [0.0, 1.0], [1.0, 4.0], [], [])
    assert res.status == "optimal"
    assert res.objective == pytest.approx(2 / 3, rel=1e-9)
    # from rest, b <= 0.5: a_1 = 2 b ds = 1, T = 2 / sqrt(1)
    res = solve_ipm(ds, [0], [-1.0], [1.0], [1.0], [0], [0.0])
    assert res.status == "optimal"
    assert res.objective == pytest.approx(2.0, rel=1e-9)
    np.testing.assert_allclose(res.a, [0.0, 1.0], atol=1e-9)
    # both ends prescribed, non-zero: nothing to optimise
    res = solve_ipm(ds, [0], [1.0], [1.0], [5.0], [0, 1], [1.0, 4.0])
    assert res.status == "optimal" and res.objective == pytest.approx(2 / 3)


@pytest.mark.parametrize("c", [1e-4, 1e-2, 1e3, 1e9])
def test_scale_of_a_does_not_matter(paper, c):
    """a' = c a: T' = T / sqrt(c), y' = y / sqrt(c), a' = c a."""
    ca = canonical_arrays(paper.timing([1, 0, 2, 4, 3, 5, 7, 6, 8, 10, 9]).discretize(200))
    base = solve_ipm(*ca.args())
    res = solve_ipm(ca.ds, ca.k, ca.p / c, ca.q / c, ca.r, ca.fixed_index, c * ca.fixed_value)
    assert base.status == res.status == "optimal"
    assert res.objective * np.sqrt(c) == pytest.approx(base.objective, rel=1e-8)
    np.testing.assert_allclose(res.a / c, base.a, rtol=1e-5, atol=1e-7 * base.a.max())
    big = base.y > 1e-3 * base.y.max()
    np.testing.assert_allclose(res.y[big] * np.sqrt(c), base.y[big], rtol=1e-4)


def test_joint_that_barely_moves(paper):
    """A limit column with tiny coefficients (1e-9 of a torque row's) changes nothing."""
    disc = paper.timing([0, 2, 1, 3, 5, 4, 6, 8, 7, 9, 10]).discretize(200)
    tiny = dataclasses.replace(
        disc, P=np.column_stack([disc.P, 1e-9 * disc.P[:, 0]]),
        Q=np.column_stack([disc.Q, 1e-9 * disc.Q[:, 0]]),
        lo=np.column_stack([disc.lo, disc.lo[:, 0]]), hi=np.column_stack([disc.hi, disc.hi[:, 0]]),
        names=disc.names + ("tiny",), families=disc.families + ("torque",))
    base = _ipm_solve(disc, IpmOptions(fallback=False))
    res = _ipm_solve(tiny, IpmOptions(fallback=False))
    ref = solve_convex(tiny)
    assert base.status == res.status == ref.status == "optimal"
    assert res.duration == pytest.approx(base.duration, rel=1e-9)
    assert res.duration == pytest.approx(ref.duration, rel=1e-6)


def test_solve_discretization_matches_solve_convex(paper):
    disc = paper.timing([5, 4, 3, 2, 1, 0, 6, 7, 8, 9, 10]).discretize(200)
    res = _ipm_solve(disc, IpmOptions(fallback=False))
    ref = solve_convex(disc)
    assert res.status == "optimal" and res.stats.solver == "ipm"
    assert res.duration == pytest.approx(ref.duration, rel=1e-6)
    np.testing.assert_allclose(res.a, ref.a, rtol=1e-3, atol=1e-6 * ref.a.max())


def test_warm_start_gives_the_same_optimum(paper):
    cas = [canonical_arrays(paper.timing(o).discretize(100)) for o in _orders(11, 2, 8)]
    first = solve_ipm(*cas[0].args())
    for ca in cas:
        cold = solve_ipm(*ca.args())
        warm = solve_ipm(*ca.args(), warm_start=first)
        assert cold.status == warm.status == "optimal"
        assert warm.objective == pytest.approx(cold.objective, rel=1e-8)


def test_empty_interval_polygon_is_infeasible_with_or_without_reduction():
    """Rows a_1 <= 1 and a_1 >= 2 on one interval: each alone looks redundant to a 2-D
    clipping test (their lines miss each other's half-plane); the reduction must not drop
    them."""
    ds = np.full(3, 1 / 3)
    k = np.array([0, 1, 1, 2])
    p = np.array([-1.0, 1.0, -1.0, 1.0])
    q = np.array([1.0, 0.0, 0.0, 1.0])
    r = np.array([5.0, 1.0, -2.0, 5.0])
    for reduce in (True, False):
        res = solve_ipm(ds, k, p, q, r, [0, 3], [0.0, 0.0], reduce=reduce)
        assert res.status == "infeasible"
        _assert_farkas(res.certificate, ds, k, p, q, r, [0, 3], [0.0, 0.0])
    r[2] = -0.5  # now 0.5 <= a_1 <= 1: feasible
    res = solve_ipm(ds, k, p, q, r, [0, 3], [0.0, 0.0])
    assert res.status == "optimal"
    assert 0.5 - 1e-8 <= res.a[1] <= 1 + 1e-8


def test_solve_discretization_infeasible_messages(paper_knots):
    for order in _orders(paper_knots.n_points, 10, 21):
        disc = paper_knots.timing(order).discretize(100)
        if disc.infeasible:
            continue
        ref = solve_convex(disc)
        res = _ipm_solve(disc, IpmOptions(fallback=False))
        if ref.status != "infeasible":
            continue
        assert res.status == "infeasible" and res.duration == float("inf")
        if explain_fixed(disc) is not None:  # the same explanation as solve_convex gives
            assert res.message == ref.message
        else:
            assert "Farkas" in res.message
        quick = _ipm_solve(disc, IpmOptions(explain=False, fallback=False))
        assert quick.status == "infeasible" and "Farkas" in quick.message
        return
    pytest.fail("no infeasible order found")


def test_a_row_without_coefficients_is_no_line():
    """Found by the property tests: a joint that does not move on an interval leaves rows
    0 <= r there (no coefficient on either end). Such a row is implied (r >= 0) or proves
    infeasibility (r < 0); the solver agrees with Clarabel either way, with no fallback."""
    pts = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 6.09427213e-119]])
    robot = toptour.PlanarTwoLink()
    for torque in (40.0, 140.0):  # gravity needs ~59 N·m at the first joint here
        prob = toptour.TraversalProblem(robot, pts, torque_limit=torque, velocity_limit=1.0)
        mine = prob.evaluate(range(3), n_grid=100, method="ipm", fallback=False)
        ref = prob.evaluate(range(3), n_grid=100, method="clarabel")
        assert mine.status == ref.status == ("infeasible" if torque < 59 else "optimal")
        if ref.success:
            assert mine.duration == pytest.approx(ref.duration, rel=1e-7)


def test_warm_up_leaves_every_kernel_in_the_on_disk_cache(monkeypatch):
    from toptour.topp.solvers import ipm

    ipm.warm_up()
    assert ipm.kernels_cached()
    # a kernel the cache cannot hold (not a numba function) is never called cached
    monkeypatch.setattr(ipm, "_ENTRY_KERNELS", ipm._ENTRY_KERNELS + ("HAVE_NUMBA",))
    assert not ipm.kernels_cached()


def test_warm_up_compiles_the_signatures_the_solves_use(tmp_path):
    """In a fresh process with an empty numba cache, the warm-up compiles the single-program
    kernels with the argument types the real calls pass (read-only grid arrays, C-contiguous
    rows): one order and one batch afterwards compile nothing more."""
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent("""
        import numpy as np, toptour
        from toptour.topp import _hull, batch
        from toptour.topp.grid import make_grid
        from toptour.topp.solvers import ipm
        from toptour.tour.exact.segments import (MID, _UNIT, segment_batch,
                                                 segment_coefficients, segment_prescribed)
        ipm.warm_up()
        before = {n: len(getattr(_hull, n).signatures) for n in _hull.ENTRY_KERNELS}
        prob = toptour.paper_example()
        prob.evaluate(list(range(11)), n_grid=60)
        P = prob.points[np.random.default_rng(0).integers(0, 11, (5, 4))]
        batch.solve_batch(prob.robot, prob.limits, segment_batch(segment_coefficients(MID, P)),
                          make_grid(_UNIT, 20), segment_prescribed(20, 0.0, 0.0))
        after = {n: len(getattr(_hull, n).signatures) for n in _hull.ENTRY_KERNELS}
        print(before == after and all(v == 1 for v in after.values()))
    """)
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=env, check=True, timeout=600)
    assert out.stdout.strip().splitlines()[-1] == "True", out.stdout + out.stderr
