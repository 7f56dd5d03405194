import numpy as np
import pytest

from toptour import Limits, ProblemError


def test_limit_forms():
    lim = Limits.create(2, torque=140, velocity=[1.0, 2.0], acceleration=[[-1, -2], [3, 4]],
                        tool_speed=1.5)
    np.testing.assert_array_equal(lim.torque[0], [-140, -140])
    np.testing.assert_array_equal(lim.torque[1], [140, 140])
    np.testing.assert_array_equal(lim.velocity[0], [-1.0, -2.0])
    np.testing.assert_array_equal(lim.velocity[1], [1.0, 2.0])
    np.testing.assert_array_equal(lim.acceleration[0], [-1, -2])
    assert lim.tool_speed == 1.5


@pytest.mark.parametrize("kwargs, match", [
    ({"torque": -1.0}, r"torque_limit\[0\].*> 0"),
    ({"torque": 0.0}, r"torque_limit\[0\]"),
    ({"torque": [[1, 1], [0, 2]]}, r"torque_limit\[:, 0\].*lower limit 1.0 must be below"),
    ({"torque": [1, 2, 3]}, r"torque_limit: expected a scalar"),
    ({"torque": np.nan}, r"torque_limit.*finite"),
    ({"velocity": [1.0, -2.0]}, r"velocity_limit\[1\]"),
    ({"tool_speed": 0.0}, r"tool_speed_limit"),
    ({"tool_speed": "fast"}, r"tool_speed_limit"),
])
def test_bad_limits_name_the_field(kwargs, match):
    with pytest.raises(ProblemError, match=match):
        Limits.create(2, **kwargs)


def test_rows_reproduce_torque_velocity_acceleration(paper):
    """Canonical rows evaluated at (a, b) equal the physical quantities of the motion."""
    from toptour.topp.timing import TimingProblem

    lim = Limits.create(2, torque=140, velocity=3.0, acceleration=50.0, tool_speed=2.5)
    timing = TimingProblem(paper.joint_path(range(11)), paper.robot, lim)
    rng = np.random.default_rng(0)
    s = rng.uniform(0, 1, 40)
    seg = timing.path.segment_index(s)
    rows = timing.rows_at(s, seg)
    a = rng.uniform(0, 0.5, 40)
    b = rng.uniform(-2, 2, 40)
    value = rows.A * a[:, None] + rows.B * b[:, None] + rows.offset
    q, dq, ddq = timing.path.evaluate(s, segment=seg)
    qd, qdd = dq * np.sqrt(a)[:, None], dq * b[:, None] + ddq * a[:, None]
    tau = paper.robot.inverse_dynamics(q, qd, qdd)
    v_tool = np.linalg.norm(paper.robot.tool_velocity(q, qd), axis=1)
    fam = np.array(rows.families)
    np.testing.assert_allclose(value[:, fam == "torque"], tau, atol=1e-9)
    np.testing.assert_allclose(value[:, fam == "velocity"], qd**2, atol=1e-12)
    np.testing.assert_allclose(value[:, fam == "acceleration"], qdd, atol=1e-9)
    np.testing.assert_allclose(value[:, fam == "tool_speed"][:, 0], v_tool**2, atol=1e-12)
    ratios = rows.ratios(a, b)
    np.testing.assert_allclose(ratios[:, fam == "torque"], np.abs(tau) / 140, atol=1e-12)
    np.testing.assert_allclose(ratios[:, fam == "velocity"], np.abs(qd) / 3.0, atol=1e-12)


@pytest.mark.parametrize("degree", [1, 2, 3, 5, 7])
def test_position_limit_finds_the_exact_extremum_of_any_degree(degree):
    """The position check finds each segment's true extremum (companion-matrix roots of q'):
    a bound 1e-6 below the densely sampled maximum is reported, 1e-6 above it is not."""
    from toptour.constraints import PositionLimit
    from toptour.model.path import PolynomialPath

    rng = np.random.default_rng(degree)
    S, n = 4, 2
    knots = np.array([0.0, 0.2, 0.55, 0.7, 1.0])
    coeffs = rng.normal(size=(S, degree + 1, n))
    path = PolynomialPath(knots=knots, points=np.zeros((S + 1, n)), coeffs=coeffs)
    # each segment sampled on its own closed interval (the random pieces need not meet)
    q = np.concatenate([path.evaluate(np.linspace(knots[k], knots[k + 1], 100_001),
                                      segment=np.full(100_001, k))[0] for k in range(S)])
    top, bottom = q.max(axis=0), q.min(axis=0)
    far = np.full(n, 1e9)
    assert PositionLimit(-far, top + 1e-6).path_violation(path) is None
    msg = PositionLimit(-far, top - 1e-6).path_violation(path)
    assert msg is not None and "above position_upper" in msg
    assert PositionLimit(bottom - 1e-6, far).path_violation(path) is None
    msg = PositionLimit(bottom + 1e-6, far).path_violation(path)
    assert msg is not None and "below position_lower" in msg


def test_cubic_stationary_points_closed_form_equal_the_companion_roots():
    """Cubic paths take the closed-form roots of q' (the stable quadratic formula): the same
    points inside each segment as the eigenvalues of q''s companion matrix, also at (near)
    double roots, where both are accurate only to about sqrt(eps)."""
    from toptour.constraints.limits import _stationary_points

    rng = np.random.default_rng(12)
    S, n = 60, 6
    c = rng.normal(size=(S, 4, n))
    c[:10, 1] = c[:10, 2] ** 2 / (3 * c[:10, 3])  # q' with a double root
    c[10:15, 2] = 0.0  # q' even: b = 0
    h = rng.uniform(0.05, 3.0, S)
    got = np.sort(_stationary_points(c, h), axis=0)
    der = np.moveaxis(c[:, 1:] * np.array([1.0, 2.0, 3.0])[None, :, None], 2, 1).reshape(-1, 3)
    roots = np.array([np.linalg.eigvals(np.array([[0.0, -d[0] / d[2]], [1.0, -d[1] / d[2]]]))
                      for d in der])
    hh = np.repeat(h, n)[:, None]
    real = np.abs(roots.imag) <= 1e-9 * (1.0 + np.abs(roots.real))
    inside = real & (roots.real > 0) & (roots.real < hh)
    ref = np.moveaxis(np.where(inside, roots.real, 0.0).reshape(S, n, 2), 2, 0)
    ref = np.sort(ref, axis=0)
    assert (ref > 0).sum() > 100
    simple = np.ones((S, n), bool)
    simple[:10] = False
    np.testing.assert_allclose(got[:, simple], ref[:, simple], rtol=0, atol=1e-12)
    # at a double root the eigenvalues may come out as a complex pair just above the
    # "real" threshold; the closed form then keeps the (inflection) point, a harmless extra
    # candidate, and never loses one the eigenvalues find
    for i, j in zip(*np.nonzero(~simple), strict=True):
        for x in ref[:, i, j][ref[:, i, j] > 0]:
            assert np.min(np.abs(got[:, i, j] - x)) < 1e-7


def test_cubic_hull_precheck_never_hides_a_violation():
    """PositionLimit's shortcut for cubic paths (all Bernstein control points inside: no
    violation) agrees with the exact extremum check whenever it answers, and answers often."""
    from toptour.constraints import PositionLimit
    from toptour.constraints.limits import _cubic_inside
    from toptour.model.path import HermitePath

    rng = np.random.default_rng(13)
    answered = 0
    for _ in range(300):
        path = HermitePath(rng.uniform(-1, 1, (6, 2)))
        ends = zip(path.knots[:-1], path.knots[1:], strict=True)
        q = np.concatenate([path.evaluate(np.linspace(a, b, 2001), segment=np.full(2001, k))[0]
                            for k, (a, b) in enumerate(ends)])
        top = q.max(axis=0) + rng.uniform(-0.05, 0.3, 2)
        bottom = q.min(axis=0) - rng.uniform(-0.05, 0.3, 2)
        inside = _cubic_inside(path.coeffs, np.diff(path.knots), bottom, top)
        lim = PositionLimit(bottom, top)
        exact = lim.path_violation(path) is None
        if inside:
            answered += 1
            assert exact
    assert 30 < answered < 300
