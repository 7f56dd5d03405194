import numpy as np
import pytest

from toptour import CubicSplinePath, HermitePath, ProblemError, make_grid


@pytest.fixture
def points():
    rng = np.random.default_rng(7)
    return rng.uniform(-2, 2, (6, 3))


@pytest.mark.parametrize("cls", [HermitePath, CubicSplinePath])
def test_interpolates_points(cls, points):
    path = cls(points)
    np.testing.assert_allclose(path(path.knots, side="right"), points, atol=1e-12)
    np.testing.assert_allclose(path(path.knots, side="left"), points, atol=1e-12)


@pytest.mark.parametrize("cls", [HermitePath, CubicSplinePath])
def test_derivatives_match_finite_differences(cls, points):
    path = cls(points)
    h = 1e-6
    # strictly inside segments
    s = (path.knots[:-1, None] + np.diff(path.knots)[:, None] * np.array([0.2, 0.5, 0.8])).ravel()
    q, dq, ddq = path.evaluate(s)
    np.testing.assert_allclose(dq, (path(s + h) - path(s - h)) / (2 * h), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ddq, (path(s + h, 1) - path(s - h, 1)) / (2 * h), rtol=1e-5,
                               atol=1e-5)


def test_hermite_tangents_are_eq7(points):
    path = HermitePath(points)
    s = path.knots
    h = np.diff(s)[0]
    expect = np.empty_like(points)
    expect[1:-1] = (points[2:] - points[1:-1]) / (2 * h) + (points[1:-1] - points[:-2]) / (2 * h)
    expect[0] = (points[1] - points[0]) / h
    expect[-1] = (points[-1] - points[-2]) / h
    np.testing.assert_allclose(path(s, 1, side="right"), expect, atol=1e-10)


def test_hermite_is_c1_not_c2(points):
    path = HermitePath(points)
    inner = path.knots[1:-1]
    np.testing.assert_allclose(path(inner, 1, side="left"), path(inner, 1, side="right"),
                               atol=1e-10)
    jump = np.abs(path(inner, 2, side="left") - path(inner, 2, side="right")).max()
    assert jump > 1e-3  # q'' jumps at knots: the path is C1, not C2


def test_cubic_spline_is_c2(points):
    path = CubicSplinePath(points)
    inner = path.knots[1:-1]
    np.testing.assert_allclose(path(inner, 2, side="left"), path(inner, 2, side="right"),
                               atol=1e-8)


def test_grid_contains_knots():
    knots = np.linspace(0, 1, 11)
    for N in (10, 37, 200, 1000):
        g = make_grid(knots, N)
        assert g.s.size == N + 1
        np.testing.assert_array_equal(g.s[g.knot_index], knots)
        assert np.all(np.diff(g.s) > 0)
        # every interval lies on its segment
        assert np.all(g.s[:-1] >= knots[g.segment]) and np.all(g.s[1:] <= knots[g.segment + 1])
    with pytest.raises(ProblemError, match="n_grid"):
        make_grid(knots, 9)


def test_bad_points():
    with pytest.raises(ProblemError, match="at least 2"):
        HermitePath(np.zeros((1, 2)))
    with pytest.raises(ProblemError, match=r"points\[1\] and points\[2\] coincide"):
        HermitePath([[0, 0], [1, 1], [1, 1], [2, 0]])
    with pytest.raises(ProblemError, match="finite"):
        HermitePath([[0, 0], [np.nan, 1]])
    with pytest.raises(ProblemError, match=r"s: path parameter"):
        HermitePath([[0, 0], [1, 1]]).evaluate([1.5])
