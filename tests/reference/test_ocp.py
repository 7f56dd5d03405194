"""The free-path OCP reference bound (toptour.reference): dynamics, transcription, bound."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import DATA_DIR, DoubleIntegrator

import toptour
from toptour import PlanarTwoLink, ProblemError, Robot, SolverError, TraversalProblem, UrdfRobot

casadi = pytest.importorskip("casadi")
from toptour.reference import (  # noqa: E402 - after the skip
    OcpResult,
    free_path_bound,
    free_path_ocp,
    symbolic_robot,
)
from toptour.reference.casadi_dynamics import (  # noqa: E402
    SymbolicRobot,
    casadi_module,
    register_symbolic,
)

PLANAR_URDF = DATA_DIR / "planar_2r.urdf"
#: the rest-to-rest order of the brief (Hermite path: 1.6679 s)
REST_ORDER = [1, 2, 6, 7, 0, 3, 5, 8, 10, 9, 4]
#: an order the Hermite path can time with the paper's 2 m/s at every interior point
KNOT_ORDER = [4, 3, 5, 9, 10, 8, 0, 7, 1, 2, 6]

#: a URDF exercising what the six-axis arm does not: a prismatic joint, a continuous joint, an
#: axis not along a frame axis, rotated placements, offset centres of mass, full inertias
MIXED_URDF = """<?xml version="1.0"?>
<robot name="mixed">
  <link name="base"/>
  <joint name="slide" type="prismatic">
    <parent link="base"/><child link="carriage"/>
    <origin xyz="0.1 0 0.2" rpy="0.3 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="2"/>
  </joint>
  <link name="carriage">
    <inertial><origin xyz="0.05 0.02 0" rpy="0 0 0"/><mass value="3.0"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0.002" izz="0.025"/></inertial>
  </link>
  <joint name="spin" type="continuous">
    <parent link="carriage"/><child link="arm"/>
    <origin xyz="0 0.1 0.05" rpy="0 0.4 0.2"/><axis xyz="0 0.6 0.8"/>
    <limit effort="50" velocity="5"/>
  </joint>
  <link name="arm">
    <inertial><origin xyz="0.2 0 0.01" rpy="0.1 0.2 0.3"/><mass value="1.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0.001" iyy="0.02" iyz="0" izz="0.015"/></inertial>
  </link>
  <joint name="tilt" type="revolute">
    <parent link="arm"/><child link="hand"/>
    <origin xyz="0.4 0 0" rpy="0 0 -0.5"/><axis xyz="1 1 0"/>
    <limit lower="-2" upper="2" effort="20" velocity="5"/>
  </joint>
  <link name="hand">
    <inertial><origin xyz="0.1 0.05 0" rpy="0 0 0"/><mass value="0.7"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.002"/></inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="hand"/><child link="tip"/><origin xyz="0.15 0 0.02" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
"""

def _states(rng, n, K=25):
    return (rng.uniform(-np.pi, np.pi, (K, n)), rng.uniform(-4, 4, (K, n)),
            rng.uniform(-30, 30, (K, n)))


def _check_symbolic(robot, rng):
    sym = symbolic_robot(robot)
    q, qd, qdd = _states(rng, robot.n_dof)
    tau = np.array(sym.inverse_dynamics.map(q.shape[0])(q.T, qd.T, qdd.T)).T
    p = np.array(sym.tool_position.map(q.shape[0])(q.T)).T
    v = np.array(sym.tool_velocity.map(q.shape[0])(q.T, qd.T)).T
    return sym, q, qd, qdd, tau, p, v


# -- symbolic dynamics == numeric dynamics ----------------------------------------------------
@pytest.mark.parametrize("model", ["textbook", "paper"])
def test_planar_symbolic_matches_numeric(model):
    robot = PlanarTwoLink(model=model)
    _, q, qd, qdd, tau, p, v = _check_symbolic(robot, np.random.default_rng(1))
    ref = robot.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(tau, ref, rtol=0, atol=1e-9 * (1 + np.abs(ref).max()))
    np.testing.assert_allclose(p, robot.forward_kinematics(q), atol=1e-12)
    np.testing.assert_allclose(v, robot.tool_velocity(q, qd), atol=1e-12)


def test_the_two_planar_models_differ_symbolically():
    """The paper's printed model is really a different function (the test above can fail)."""
    rng = np.random.default_rng(2)
    a = _check_symbolic(PlanarTwoLink(model="textbook"), rng)[4]
    b = _check_symbolic(PlanarTwoLink(model="paper"), np.random.default_rng(2))[4]
    assert np.abs(a - b).max() > 1.0


@pytest.mark.parametrize("which", ["six_axis", "planar_2r", "mixed"])
def test_urdf_rnea_matches_pinocchio(which):
    pin = pytest.importorskip("pinocchio")
    if which == "six_axis":
        robot = toptour.examples.six_axis_robot()
    elif which == "planar_2r":
        robot = UrdfRobot.from_urdf(PLANAR_URDF, tool_frame="tool")
    else:
        robot = UrdfRobot.from_urdf(MIXED_URDF, tool_frame="tip", gravity=[0.5, -1.0, -9.0])
    _, q, qd, qdd, tau, p, v = _check_symbolic(robot, np.random.default_rng(3))
    qp = robot.to_pinocchio(q).T  # (K, nq): cos, sin for continuous joints
    ref = np.array([pin.rnea(robot.model, robot.data, qp[k], qd[k], qdd[k])
                    for k in range(q.shape[0])])
    np.testing.assert_allclose(tau, ref, rtol=0, atol=1e-9 * (1 + np.abs(ref).max()))
    np.testing.assert_allclose(p, robot.forward_kinematics(q), atol=1e-12)
    np.testing.assert_allclose(v, robot.tool_velocity(q, qd), atol=1e-11)


def test_unknown_robot_type_is_named():
    class Dummy(Robot):
        n_dof = 1

        def inverse_dynamics(self, q, qd, qdd):
            return qdd

        def forward_kinematics(self, q):
            return q

        def jacobian(self, q):
            return np.ones((1, 1, 1))

    with pytest.raises(ProblemError, match="Dummy"):
        symbolic_robot(Dummy())


# -- the paper example: passes the points, keeps the limits, beats the Hermite path -----------
@pytest.fixture(scope="module")
def paper():
    return toptour.paper_example()


@pytest.fixture(scope="module")
def rest(paper):
    return free_path_ocp(paper, REST_ORDER, 20)


@pytest.fixture(scope="module")
def knot():
    prob = toptour.paper_example(knot_speed=2.0)
    return free_path_bound(prob, KNOT_ORDER, (10, 20))


def _reintegrate_dense(res: OcpResult, n_dense: int = 9):
    """q, qd, qdd on a dense grid, integrated here from q(0), qd(0) and the controls."""
    assert res.scheme == "constant"
    q, v = res.q[0].copy(), res.qd[0].copy()
    Q, V, A, knots_q = [], [], [], [q.copy()]
    u_ = np.linspace(0.0, 1.0, n_dense)
    for k in range(res.t.size - 1):
        h = res.t[k + 1] - res.t[k]
        a = res.controls[k]
        s = u_[:, None] * h
        Q.append(q + v * s + 0.5 * a * s**2)
        V.append(v + a * s)
        A.append(np.broadcast_to(a, (n_dense, a.size)))
        q, v = q + v * h + 0.5 * a * h**2, v + a * h
        if (k + 1) % res.n_per_phase == 0:
            knots_q.append(q.copy())
    return np.vstack(Q), np.vstack(V), np.vstack(A), np.array(knots_q)


def _check_trajectory(res: OcpResult, prob: TraversalProblem, tol_ratio=1.005):
    assert res.success, res.ipopt_status
    assert res.q.shape == res.qd.shape == res.qdd.shape == res.tau.shape
    assert res.t.shape == (res.q.shape[0],) and res.t[-1] == pytest.approx(res.duration)
    assert np.all(np.diff(res.knot_times) > 0) and res.knot_times[0] == 0
    # every point, in the order, at its knot time; also after re-integration from the start
    np.testing.assert_allclose(res.q[::res.n_per_phase], res.points, rtol=0, atol=1e-12)
    Q, V, A, knots_q = _reintegrate_dense(res)
    np.testing.assert_allclose(knots_q, prob.points[res.order], rtol=0, atol=1e-8)
    # the robot's own numeric inverse dynamics on the re-integrated trajectory
    tau = prob.robot.inverse_dynamics(Q, V, A)
    lo, hi = prob.limits.torque
    assert np.all(tau <= hi * tol_ratio) and np.all(tau >= lo * tol_ratio)
    # the library's own dense check agrees with this one
    assert res.limit_ratios(9)["torque"] == pytest.approx(
        max(np.max(tau / hi), np.max(tau / lo)), rel=1e-6)
    return tau


def test_rest_to_rest_passes_points_and_keeps_limits(paper, rest):
    tau = _check_trajectory(rest, paper)
    np.testing.assert_allclose(rest.qd[[0, -1]], 0.0, atol=1e-12)  # rest to rest
    # time optimal: some torque is at its limit (the bound is not loose)
    assert np.max(np.abs(tau)) > 0.999 * 140.0


def test_rest_to_rest_is_faster_than_the_hermite_path(paper, rest):
    hermite = paper.evaluate(REST_ORDER, n_grid=200)
    assert hermite.duration == pytest.approx(1.6679, abs=1e-4)
    # the Hermite solution is a feasible point of the OCP: the optimum cannot be slower
    assert rest.duration < hermite.duration
    # and the free path is much faster here (measured: 1.187 s at M = 20)
    assert rest.duration < 0.8 * hermite.duration


def test_knot_speeds_are_kept(knot):
    prob = toptour.paper_example(knot_speed=2.0)
    for res in knot["results"]:
        _check_trajectory(res, prob)
        speed = res.tool_speed_at_knots()
        np.testing.assert_allclose(speed[1:-1], 2.0, rtol=1e-7)
        np.testing.assert_allclose(speed[[0, -1]], 0.0, atol=1e-12)
    assert knot["hermite"] is not None and knot["duration"] < knot["hermite"]


def test_bound_error_estimate_and_refinement(knot):
    T10, T20 = knot["durations"]
    assert knot["status"] == ["optimal", "optimal"]
    assert T20 < T10  # finer is faster (first order, from above: measured)
    assert knot["error_estimate"] == pytest.approx(T10 - T20)  # nominal order 1, ratio 2
    assert knot["extrapolated"] == pytest.approx(2 * T20 - T10)
    assert knot["results"][1].warm_start == "ocp M=10"


def test_sample_at_reproduces_the_nodes(rest, paper):
    tr = rest.sample_at(rest.t[:-1])
    np.testing.assert_allclose(tr.q, rest.q[:-1], atol=1e-14)
    np.testing.assert_allclose(tr.tau, rest.tau[:-1], atol=1e-9)
    np.testing.assert_allclose(tr.tool_speed,
                               np.linalg.norm(paper.robot.tool_velocity(rest.q[:-1],
                                                                        rest.qd[:-1]), axis=1))


def test_cold_start_finds_the_same_optimum(paper):
    warm = free_path_ocp(paper, REST_ORDER, 10)
    cold = free_path_ocp(paper, REST_ORDER, 10, warm_start="linear")
    assert warm.success and cold.success and cold.warm_start == "linear"
    assert cold.duration == pytest.approx(warm.duration, rel=1e-6)


def test_linear_scheme(paper, rest):
    res = free_path_ocp(paper, REST_ORDER, 20, scheme="linear")
    assert res.success and res.scheme == "linear"
    qi, _ = res.integrate()
    np.testing.assert_allclose(qi[::20], paper.points[REST_ORDER], atol=1e-8)
    assert res.limit_ratios(17)["torque"] < 1.01  # measured 1.0074 at M = 20
    # second order: closer to the fine-grid value than the first-order scheme at equal M
    fine = free_path_ocp(paper, REST_ORDER, 40, scheme="linear", warm_start=res)
    assert abs(res.duration - fine.duration) < 0.25 * abs(rest.duration - fine.duration)


def test_structured_derivatives_equal_casadis():
    prob = toptour.paper_example(knot_speed=1.0)
    prob = TraversalProblem(prob.robot, prob.points[[4, 3, 5, 9, 10]], torque_limit=140.0,
                            tool_speed_limit=3.0, knot_speed=1.0)
    a = free_path_ocp(prob, range(5), 6, derivatives="structured")
    b = free_path_ocp(prob, range(5), 6, derivatives="casadi")
    assert a.success and b.success and a.iterations == b.iterations
    assert a.duration == pytest.approx(b.duration, rel=1e-10)
    assert a.limit_ratios()["tool_speed"] < 1.005  # bounded at 3 points per interval


def test_urdf_arm_gives_the_planar_arms_time(paper):
    """Two independent dynamics (closed form, RNEA from URDF) in the same program."""
    pytest.importorskip("pinocchio")
    urdf = UrdfRobot.from_urdf(PLANAR_URDF, tool_frame="tool")
    pts = paper.points[[1, 2, 6, 7, 0]]
    a = free_path_ocp(TraversalProblem(urdf, pts, velocity_limit=np.inf), range(5), 8)
    b = free_path_ocp(TraversalProblem(paper.robot, pts, torque_limit=140.0), range(5), 8)
    assert a.success and b.success
    assert a.duration == pytest.approx(b.duration, rel=1e-7)


# -- analytic answers: one joint, tau = m qdd, |tau| <= F -------------------------------------
def _double_integrator_symbolic(robot) -> SymbolicRobot:
    """tau = m qdd, tool = q (the test robot's own model, written here)."""
    ca = casadi_module()
    n = robot.n_dof
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    return SymbolicRobot(
        n_dof=n, inverse_dynamics=ca.Function("id", [q, qd, qdd], [robot.mass * qdd]),
        tool_position=ca.Function("p", [q], [q]), tool_velocity=ca.Function("v", [q, qd], [qd]))


@pytest.fixture(scope="module")
def slider():
    """2 kg on one axis, |tau| <= 2 N: a = 1 m/s^2 (registered symbolic model)."""
    register_symbolic(DoubleIntegrator, _double_integrator_symbolic)
    return DoubleIntegrator(1, mass=2.0)


def test_registered_model_matches_numeric(slider):
    _, q, qd, qdd, tau, p, v = _check_symbolic(slider, np.random.default_rng(4))
    np.testing.assert_allclose(tau, slider.inverse_dynamics(q, qd, qdd), atol=1e-12)
    np.testing.assert_allclose(v, slider.tool_velocity(q, qd), atol=1e-12)


def test_point_to_point_is_bang_bang(slider):
    # a = F / m = 1 m/s^2, d = 2 m: T = 2 sqrt(d / a) = 2 sqrt(2)
    prob = TraversalProblem(slider, [[0.0], [2.0]], torque_limit=2.0)
    res = free_path_ocp(prob, [0, 1], 10)  # switch at mid-time: on a node for even M
    assert res.duration == pytest.approx(2 * np.sqrt(2.0), rel=1e-7)
    np.testing.assert_allclose(np.abs(res.tau), 2.0, rtol=1e-6)


def test_passing_a_point_on_the_way(slider):
    # d = 8, the middle point at d/8: reached at T/4; the switch at T/2 lies at 1/3 of phase 2
    prob = TraversalProblem(slider, [[0.0], [1.0], [8.0]], torque_limit=2.0)
    exact = 2 * np.sqrt(8.0)
    on_grid = free_path_ocp(prob, [0, 1, 2], 6)
    off_grid = free_path_ocp(prob, [0, 1, 2], 4)
    assert on_grid.duration == pytest.approx(exact, rel=1e-7)
    assert on_grid.knot_times[1] == pytest.approx(exact / 4, rel=1e-6)
    assert off_grid.duration > exact * (1 + 1e-4)  # a restriction: slower off the grid


def test_prescribed_knot_speed(slider):
    # v = 1 m/s at x = 3.5: accelerate 2 s to 2 m/s, brake 1 s; then 1 s up, 2 s down: T = 6 s
    prob = TraversalProblem(slider, [[0.0], [3.5], [7.0]], torque_limit=2.0, knot_speed=1.0)
    res = free_path_ocp(prob, [0, 1, 2], 6)
    assert res.duration == pytest.approx(6.0, rel=1e-7)
    assert res.qd[6, 0] == pytest.approx(1.0, rel=1e-7)
    # in one dimension the path is fixed, so toptour's time is the same optimum
    assert prob.evaluate([0, 1, 2], n_grid=400).duration == pytest.approx(6.0, rel=2e-3)


# -- bad input ---------------------------------------------------------------------------------
def test_bad_input_names_the_field(paper):
    cases = [
        (dict(order=[0, 1]), "order"),
        (dict(n_per_phase=0), "n_per_phase"),
        (dict(scheme="cubic"), "scheme"),
        (dict(warm_start="psychic"), "warm_start"),
        (dict(warm_start=3.0), "warm_start"),
        (dict(tol=-1.0), "tol"),
        (dict(n_check=1), "n_check"),
        (dict(derivatives="fd"), "derivatives"),
        (dict(configs=[5] * 11), "configs"),
    ]
    for kw, field in cases:
        args = dict(order=REST_ORDER, n_per_phase=4)
        args.update(kw)
        with pytest.raises(ProblemError, match=field):
            free_path_ocp(paper, args.pop("order"), args.pop("n_per_phase"), **args)
    with pytest.raises(ProblemError, match="prob"):
        free_path_ocp("paper", REST_ORDER)
    with pytest.raises(ProblemError, match="resolutions"):
        free_path_bound(paper, REST_ORDER, (20, 10))


def test_missing_casadi_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)  # makes `import casadi` fail
    with pytest.raises(SolverError, match="pip install"):
        casadi_module()
    with pytest.raises(SolverError, match="casadi"):
        free_path_ocp(toptour.paper_example(), REST_ORDER, 4)


def test_no_shape_beats_the_free_path_bound(paper):
    """Two independent computations checked against each other: the optimised shape (toptour's
    own path family and inner program) is never faster than the free-path optimum (CasADi +
    IPOPT) beyond the latter's discretization error; and the shape closes most of the gap the
    paper's path leaves."""
    bound = free_path_bound(paper, REST_ORDER, resolutions=(10, 20))
    T_ocp = bound["durations"][-1]
    err = abs(bound["error_estimate"])
    shaped = paper.evaluate(REST_ORDER, shape="optimize", shape_options={"max_iter": 15})
    assert shaped.status == "optimal"
    assert T_ocp - err <= shaped.duration
    hermite = paper.evaluate(REST_ORDER).duration
    assert shaped.duration - T_ocp < 0.5 * (hermite - T_ocp)
