"""The compiled single-program forms (topp/_hull.py) against their numpy references, bit for
bit: the hull scheme's assembly (discretization.scheme_arrays), the scaling
(scaling.scaled_arrays) and the certificate's check (certify.check without the kernels)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import toptour
from toptour.constraints.base import FIRST_ORDER, SECOND_ORDER, RowSet
from toptour.topp import _hull, certify, scaling
from toptour.topp import discretization as D
from toptour.topp import registry as R
from toptour.topp.grid import make_grid

pytestmark = pytest.mark.skipif(not _hull.HAVE_NUMBA, reason="the kernels need numba")

INF = np.inf


def _problems():
    paper = toptour.paper_example()
    return {
        "paper (torque)": paper,
        # first-order columns (speed, tool speed) and one-sided rows (acceleration)
        "paper, speeds and one-sided accelerations": dataclasses.replace(
            paper, velocity_limit=2.5, tool_speed_limit=1.5,
            acceleration_limit=[[-INF, -40.0], [60.0, INF]]),
        "six-axis": toptour.six_axis_example(),
    }


PROBLEMS = _problems()


def _discretizations(prob, seed, grids=(7, 40, 200)):
    rng = np.random.default_rng(seed)
    for N in grids:
        timing = prob.timing(rng.permutation(prob.n_points))
        N = max(N, timing.path.knots.size - 1)
        yield timing, make_grid(timing.path.knots, N)


def _equal(x, y):
    x, y = np.asarray(x), np.asarray(y)
    return x.shape == y.shape and x.dtype.kind == y.dtype.kind and np.array_equal(
        x, y, equal_nan=True)


def assert_same_arrays(got, ref):
    for f in ("interval", "P", "Q", "lo", "hi", "bound_interval", "bound_P", "bound_Q",
              "bound_hi", "scale"):
        assert _equal(getattr(got, f), getattr(ref, f)), f
    assert (got.names, got.families) == (ref.names, ref.families)


def _numpy_scheme(monkeypatch, rows, grid):
    """scheme_arrays' numpy lines (the reference of the compiled assembly)."""
    interval, alpha, _, _ = D.layout(grid, "hull")
    with monkeypatch.context() as m:
        m.setattr(_hull, "HAVE_NUMBA", False)
        return D.scheme_arrays(rows, grid, "hull", interval, alpha)


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_hull_arrays_equal_scheme_arrays(name, monkeypatch):
    for timing, grid in _discretizations(PROBLEMS[name], 1):
        disc = timing.discretize_on(grid)  # the compiled assembly
        ref = _numpy_scheme(monkeypatch, disc.scheme_rows, grid)
        got = D.hull_arrays(disc.scheme_rows, grid)
        assert_same_arrays(got, ref)
        assert (got.names, got.families) == (ref.names, ref.families)
        assert _equal(disc.P, ref.P) and disc.scale == float(ref.scale)
        if "speeds" in name:
            assert ref.bound_hi.size and np.isinf(ref.lo).any(), "the case must cover them"


def _random_rows(rng, E, R, first):
    """Random canonical rows: two- and one-sided columns, offsets, first-order columns with
    B = 0, one-sided and positive as speed rows are."""
    A = rng.normal(size=(E, R)) * rng.uniform(0.1, 10, R)
    B = rng.normal(size=(E, R))
    off = rng.normal(size=(E, R))
    lo = -rng.uniform(1, 5, (E, R))
    hi = rng.uniform(1, 5, (E, R))
    lo[:, ::3] = -INF
    hi[:, 1::4] = INF
    if R > 2:  # a column unbounded on both sides (rowset_arrays drops those; kept here)
        hi[:, 2] = INF
        lo[:, 2] = -INF
    A[:, first] = np.abs(A[:, first])
    B[:, first] = 0.0
    off[:, first] = 0.0
    lo[:, first] = -INF
    hi[:, first] = rng.uniform(0.5, 2, (E, int(np.sum(first))))
    A[3:7, first] = 0.0  # no speed limit binds there: the merged bound is NO_BOUND
    orders = np.where(first, FIRST_ORDER, SECOND_ORDER)
    return RowSet(A=A, B=B, lo=lo, hi=hi, offset=off, squared=first.copy(),
                  names=tuple(f"r{j}" for j in range(R)), families=("x",) * R, orders=orders)


@pytest.mark.parametrize("R, n_first", [(1, 0), (6, 0), (7, 2), (5, 5), (0, 0)])
def test_hull_arrays_on_random_rows(R, n_first, monkeypatch):
    rng = np.random.default_rng(R * 10 + n_first)
    grid = make_grid(np.array([0.0, 0.3, 1.0]), 9)
    first = np.zeros(R, bool)
    first[rng.permutation(R)[:n_first]] = True
    rows = _random_rows(rng, 3 * grid.n_intervals, R, first)
    assert_same_arrays(D.hull_arrays(rows, grid), _numpy_scheme(monkeypatch, rows, grid))


def _random_batch(seed, B):
    """A grid and ``B`` programs' random rows on it, arrays (B, 3N, R)."""
    rng = np.random.default_rng(seed)
    grid = make_grid(np.array([0.0, 0.5, 1.0]), 12)
    first = np.array([False, True, False, True, False])
    parts = [_random_rows(rng, 3 * grid.n_intervals, first.size, first) for _ in range(B)]
    stack = {f: np.stack([getattr(r, f) for r in parts]) for f in ("A", "B", "lo", "hi",
                                                                   "offset")}
    return grid, dataclasses.replace(parts[0], **stack)


def test_hull_arrays_with_a_batch_axis(monkeypatch):
    """Several programs at once (toptour.topp.batch) equal scheme_arrays' batched form."""
    grid, rows = _random_batch(7, 4)
    ref = _numpy_scheme(monkeypatch, rows, grid)
    got = D.hull_arrays(rows, grid)
    assert got.P.shape[0] == 4
    assert_same_arrays(got, ref)


def _numpy_scaled(monkeypatch, *args):
    with monkeypatch.context() as m:
        m.setattr(_hull, "HAVE_NUMBA", False)
        return scaling.scaled_arrays(*args)


def _assert_same_scaled(got, ref):
    for f in ("k", "p", "q", "rhs", "weight", "source"):
        assert _equal(getattr(got, f), getattr(ref, f)), f
    assert _equal(got.sigma, ref.sigma)


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_scaled_rows_equal_scaled_arrays(name, monkeypatch):
    for timing, grid in _discretizations(PROBLEMS[name], 2):
        disc = timing.discretize_on(grid)
        for sigma in (None, 0.37):
            got = scaling.scaled_rows(disc, sigma)  # compiled
            s = disc.scale if sigma is None else sigma
            ref = _numpy_scaled(monkeypatch, disc.interval, disc.P, disc.Q, disc.lo, disc.hi,
                                disc.bound_interval, disc.bound_P, disc.bound_Q,
                                disc.bound_hi, s)
            _assert_same_scaled(got, ref)


def test_scaled_arrays_with_a_batch_axis(monkeypatch):
    grid, rows = _random_batch(8, 3)
    sa = D.hull_arrays(rows, grid)
    args = (sa.interval, sa.P, sa.Q, sa.lo, sa.hi, sa.bound_interval, sa.bound_P, sa.bound_Q,
            sa.bound_hi, sa.scale)
    got = scaling.scaled_arrays(*args)
    assert got.p.shape[0] == 3 and np.isinf(sa.lo).any()
    _assert_same_scaled(got, _numpy_scaled(monkeypatch, *args))


def test_batched_hull_checks_equal_numpy(monkeypatch):
    """certify.hull_checks (what topp.batch certifies with) compiled and in numpy, on
    profiles that break limits at the grid, between grid points and on coarse intervals."""
    prob = PROBLEMS["paper, speeds and one-sided accelerations"]
    rng = np.random.default_rng(9)
    timing, grid = next(_discretizations(prob, 6, grids=(40,)))
    disc = timing.discretize_on(grid)
    a0 = R.solve_discretization(disc, "convex").a
    a = np.stack([a0, a0 * 1.2] + [np.maximum(a0 * (1 + 0.3 * rng.normal(size=a0.size)), 0)
                                   for _ in range(4)])
    b = np.diff(a, axis=1) / (2 * grid.ds)
    rows = dataclasses.replace(disc.scheme_rows, **{
        f: np.ascontiguousarray(np.broadcast_to(getattr(disc.scheme_rows, f),
                                                (a.shape[0],) + disc.scheme_rows.A.shape))
        for f in ("A", "B", "lo", "hi", "offset")})
    dense = dataclasses.replace(disc.dense_rows, **{
        f: np.ascontiguousarray(np.broadcast_to(getattr(disc.dense_rows, f),
                                                (a.shape[0],) + disc.dense_rows.A.shape))
        for f in ("A", "B", "lo", "hi", "offset")})
    got = certify.hull_checks(rows, dense, grid, a, b)
    with monkeypatch.context() as m:
        m.setattr(_hull, "HAVE_NUMBA", False)
        ref = certify.hull_checks(rows, dense, grid, a, b)
    for x, y in zip(got, ref, strict=True):
        assert _equal(x, y)
    assert ref[0].max() > 1.01 and ref[6].any() and not ref[6].all()


def _profiles(disc, rng):
    """The optimal profile, and scaled and jittered ones that break limits (at grid and
    dense points, and on the intervals the quadratic model does not fit)."""
    res = R.solve_discretization(disc, "convex")
    assert res.a is not None
    a = res.a
    yield a
    yield a * 1.3
    for _ in range(3):
        a2 = np.maximum(a * (1 + 0.2 * rng.normal(size=a.size)), 0.0)
        yield a2


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_certificate_check_equals_numpy(name, monkeypatch):
    rng = np.random.default_rng(4)
    coarse = 0
    for timing, grid in _discretizations(PROBLEMS[name], 3, grids=(7, 40)):
        disc = timing.discretize_on(grid)
        for a in _profiles(disc, rng):
            b = np.diff(a) / (2 * grid.ds)
            got = certify.check(disc, a, b)
            with monkeypatch.context() as m:
                m.setattr(_hull, "HAVE_NUMBA", False)
                ref = certify.check(disc, a, b)
            assert got == ref
            coarse += got.dense_points > len(certify.DENSE_U)
    assert coarse, "some profiles must send intervals to the full resampling"


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_whole_solve_equals_the_numpy_path(name, monkeypatch):
    """An order's result, the kernels on and off: the same T, status, message, certificate."""
    prob = PROBLEMS[name]
    rng = np.random.default_rng(5)
    for _ in range(3):
        order = rng.permutation(prob.n_points)
        got = prob.evaluate(order, n_grid=60)
        with monkeypatch.context() as m:
            m.setattr(_hull, "HAVE_NUMBA", False)
            ref = prob.evaluate(order, n_grid=60)
        assert (got.status, got.message, got.certificate) == (ref.status, ref.message,
                                                              ref.certificate)
        assert got.duration == ref.duration
        assert _equal(got.a, ref.a)
