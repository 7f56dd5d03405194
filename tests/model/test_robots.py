import numpy as np
import pytest

from toptour import PlanarTwoLink, ProblemError


def lagrangian_id(robot: PlanarTwoLink, q, qd, qdd, h=1e-5):
    """Inverse dynamics from the Lagrangian of two point masses.

    M(q) = sum_i m_i J_i^T J_i from the point masses' position Jacobians, the Coriolis vector
    from Christoffel symbols of central-difference dM/dq, G = dV/dq by central differences of
    the potential V = g * sum_i m_i y_i. Independent of the closed-form equations.
    """
    l1, l2, m1, m2, g = robot.l1, robot.l2, robot.m1, robot.m2, robot.g

    def jacobians(q):
        s1, c1 = np.sin(q[0]), np.cos(q[0])
        s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
        J1 = np.array([[-l1 * s1, 0.0], [l1 * c1, 0.0]])
        J2 = J1 + np.array([[-l2 * s12, -l2 * s12], [l2 * c12, l2 * c12]])
        return J1, J2

    def mass(q):
        J1, J2 = jacobians(q)
        return m1 * J1.T @ J1 + m2 * J2.T @ J2

    def potential(q):
        y1 = l1 * np.sin(q[0])
        y2 = y1 + l2 * np.sin(q[0] + q[1])
        return g * (m1 * y1 + m2 * y2)

    M = mass(q)
    dM = np.stack([(mass(q + h * e) - mass(q - h * e)) / (2 * h) for e in np.eye(2)])  # dM/dq_k
    # Coriolis: c_i = sum_jk (dM_ij/dq_k - 0.5 dM_jk/dq_i) qd_j qd_k
    cor = np.array([
        sum((dM[k, i, j] - 0.5 * dM[i, j, k]) * qd[j] * qd[k]
            for j in range(2) for k in range(2)) for i in range(2)])
    G = np.array([(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in np.eye(2)])
    return M @ qdd + cor + G


def test_textbook_dynamics_match_lagrangian():
    robot = PlanarTwoLink()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-3, 3, (3, 2))
        np.testing.assert_allclose(robot.inverse_dynamics(q, qd, qdd),
                                   lagrangian_id(robot, q, qd, qdd), rtol=1e-6, atol=1e-5)


def test_textbook_dynamics_match_pinocchio_rnea():
    pin = pytest.importorskip("pinocchio")
    robot = PlanarTwoLink(l1=1.0, l2=0.8, m1=1.5, m2=2.5)
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, -9.81, 0.0]), np.zeros(3))
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j1")
    model.appendBodyToJoint(j1, pin.Inertia.FromSphere(1.5, 0.0),
                            pin.SE3(np.eye(3), np.array([1.0, 0, 0])))
    j2 = model.addJoint(j1, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([1.0, 0, 0])), "j2")
    model.appendBodyToJoint(j2, pin.Inertia.FromSphere(2.5, 0.0),
                            pin.SE3(np.eye(3), np.array([0.8, 0, 0])))
    data = model.createData()
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-3, 3, (3, 2))
        np.testing.assert_allclose(robot.inverse_dynamics(q, qd, qdd),
                                   pin.rnea(model, data, q, qd, qdd), rtol=1e-10, atol=1e-9)


def test_paper_variant_differs_exactly_as_printed():
    tb, pp = PlanarTwoLink(model="textbook"), PlanarTwoLink(model="paper")
    rng = np.random.default_rng(2)
    q, qd, qdd = rng.uniform(-2, 2, (3, 5, 2))
    diff = pp.inverse_dynamics(q, qd, qdd) - tb.inverse_dynamics(q, qd, qdd)
    h = 2.5 * 1.0 * 0.8 * np.sin(q[:, 1])
    v1, v2 = qd[:, 0], qd[:, 1]
    # paper Coriolis [-h v1^2 - 2h v1 v2, h v2^2] minus textbook [-h(2 v1 v2 + v2^2), h v1^2]
    expect0 = (-h * v1**2 - 2 * h * v1 * v2) - (-h * (2 * v1 * v2 + v2**2))
    expect0 += 9.81 * 4.0 * 1.0 * (np.cos(q[:, 1]) - np.cos(q[:, 0]))  # gamma1: cos q2 vs cos q1
    expect1 = h * v2**2 - h * v1**2
    np.testing.assert_allclose(diff[:, 0], expect0, atol=1e-10)
    np.testing.assert_allclose(diff[:, 1], expect1, atol=1e-10)


@pytest.mark.parametrize("elbow", [1, -1])
def test_fk_of_ik_is_identity(elbow):
    robot = PlanarTwoLink()
    rng = np.random.default_rng(3)
    r = rng.uniform(0.25, 1.75, 50)
    th = rng.uniform(-np.pi, np.pi, 50)
    p = np.column_stack([r * np.cos(th), r * np.sin(th)])
    q = robot.ik_branch(p, elbow=elbow)
    np.testing.assert_allclose(robot.forward_kinematics(q), p, atol=1e-12)
    assert np.all(elbow * q[:, 1] >= 0)
    assert np.all((q[:, 0] > -np.pi) & (q[:, 0] <= np.pi))


def test_unreachable_point_names_index_and_distance():
    robot = PlanarTwoLink()
    with pytest.raises(ProblemError, match=r"points\[1\].*distance from the base is 2\.5"):
        robot.ik_branch([[1.0, 0.5], [2.5, 0.0]])
    with pytest.raises(ProblemError, match=r"points\[0\].*0\.1"):
        robot.ik_branch([0.1, 0.0])


def test_jacobian_matches_finite_differences():
    robot = PlanarTwoLink()
    rng = np.random.default_rng(4)
    q = rng.uniform(-3, 3, (10, 2))
    h = 1e-6
    fd = np.stack([(robot.forward_kinematics(q + h * e) - robot.forward_kinematics(q - h * e))
                   / (2 * h) for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(robot.jacobian(q), fd, atol=1e-8)


@pytest.mark.parametrize("model", ["textbook", "paper"])
def test_path_dynamics_reproduce_inverse_dynamics(model):
    robot = PlanarTwoLink(model=model)
    rng = np.random.default_rng(5)
    q, dq, ddq = rng.uniform(-2, 2, (3, 30, 2))
    a = rng.uniform(0, 3, (30, 1))
    b = rng.uniform(-3, 3, (30, 1))
    m, c, g = robot.path_dynamics(q, dq, ddq)
    tau = robot.inverse_dynamics(q, dq * np.sqrt(a), dq * b + ddq * a)
    np.testing.assert_allclose(m * b + c * a + g, tau, atol=1e-10)


@pytest.mark.parametrize("model", ["textbook", "paper"])
def test_closed_form_path_dynamics_equal_generic(model):
    from toptour.model.robot import Robot

    robot = PlanarTwoLink(model=model)
    rng = np.random.default_rng(6)
    q, dq, ddq = rng.uniform(-2, 2, (3, 25, 2))
    for mine, generic in zip(robot.path_dynamics(q, dq, ddq),
                             Robot.path_dynamics(robot, q, dq, ddq), strict=True):
        np.testing.assert_allclose(mine, generic, atol=1e-10)


def test_bad_robot_parameters():
    with pytest.raises(ProblemError, match="l1"):
        PlanarTwoLink(l1=-1.0)
    with pytest.raises(ProblemError, match="model"):
        PlanarTwoLink(model="feng")
    with pytest.raises(ProblemError, match="elbow"):
        PlanarTwoLink().ik_branch([1.0, 0.0], elbow=0)
