"""URDF robots through pinocchio, numerical IK and the six-axis example."""

from __future__ import annotations

import pickle
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA_DIR

import toptour
from toptour import PlanarTwoLink, ProblemError, SolverError, TraversalProblem, UrdfRobot
from toptour.examples import (
    SIX_AXIS_ORIENTATION,
    SIX_AXIS_REFERENCE,
    six_axis_configurations,
    six_axis_example,
    six_axis_robot,
    six_axis_task_points,
    six_axis_urdf_path,
)
from toptour.model.ik import inverse_kinematics, select_configurations, task_configurations

pin = pytest.importorskip("pinocchio")

PLANAR_URDF = DATA_DIR / "planar_2r.urdf"


@pytest.fixture(scope="module")
def planar_urdf():
    return UrdfRobot.from_urdf(PLANAR_URDF, tool_frame="tool")


@pytest.fixture(scope="module")
def arm():
    return six_axis_robot()


@pytest.fixture(scope="module")
def six_axis():
    return six_axis_example()


def random_states(rng, K, n, scale=3.0):
    return rng.uniform(-scale, scale, (3, K, n))


# -- the planar 2R URDF against the closed-form PlanarTwoLink ---------------------------------
def test_planar_urdf_inverse_dynamics_equals_textbook(planar_urdf):
    ref = PlanarTwoLink(model="textbook")
    q, qd, qdd = random_states(np.random.default_rng(0), 200, 2)
    np.testing.assert_allclose(planar_urdf.inverse_dynamics(q, qd, qdd),
                               ref.inverse_dynamics(q, qd, qdd), rtol=0, atol=1e-10)
    # single rows keep the single-row shape
    np.testing.assert_allclose(planar_urdf.inverse_dynamics(q[0], qd[0], qdd[0]),
                               ref.inverse_dynamics(q[0], qd[0], qdd[0]), atol=1e-10)
    np.testing.assert_allclose(planar_urdf.mass_matrix(q), ref.mass_matrix(q), atol=1e-12)


def test_planar_urdf_kinematics_is_the_xz_plane(planar_urdf):
    ref = PlanarTwoLink()
    q = np.random.default_rng(1).uniform(-3, 3, (50, 2))
    p = planar_urdf.forward_kinematics(q)
    np.testing.assert_allclose(p[:, [0, 2]], ref.forward_kinematics(q), atol=1e-14)
    np.testing.assert_allclose(p[:, 1], 0.0, atol=1e-14)
    np.testing.assert_allclose(planar_urdf.jacobian(q)[:, [0, 2]], ref.jacobian(q), atol=1e-14)


def test_planar_urdf_same_traversal_time_as_textbook(paper):
    robot = UrdfRobot.from_urdf(PLANAR_URDF.read_text(), tool_frame="tool")  # from the XML text
    # torque 140 N·m comes from the URDF; the paper has no joint speed limit
    prob = TraversalProblem(robot, paper.points, velocity_limit=np.inf)
    np.testing.assert_array_equal(prob.limits.torque[1], [140.0, 140.0])
    for order in ([4, 3, 7, 2, 9, 10, 8, 5, 0, 6, 1], list(range(11))):
        ours = prob.evaluate(order, n_grid=200)
        ref = paper.evaluate(order, n_grid=200)
        assert ours.status == ref.status == "optimal"
        assert ours.duration == pytest.approx(ref.duration, rel=1e-8)


def test_planar_position_ik_finds_both_elbows(planar_urdf):
    ref = PlanarTwoLink()
    for p in toptour.paper_task_points()[:4]:
        sols = inverse_kinematics(planar_urdf, [p[0], 0.0, p[1]], rng=np.random.default_rng(2))
        expected = np.array([ref.ik_branch(p, elbow=e) for e in (1, -1)])
        assert sols.shape == (2, 2)
        for e in expected:
            assert np.min(np.abs(sols - e).max(axis=1)) < 1e-8


def test_continuous_joint_matches_revolute(planar_urdf):
    """A continuous joint (pinocchio stores cos, sin) behaves as the revolute one."""
    text = PLANAR_URDF.read_text()
    i = text.index('<joint name="joint2" type="revolute">')
    text = text[:i] + text[i:].replace('type="revolute"', 'type="continuous"', 1)
    robot = UrdfRobot.from_urdf(text, tool_frame="tool")
    assert robot.model.nq == 3 and robot.continuous.tolist() == [False, True]
    assert robot.position_lower[1] == -np.inf and robot.position_upper[1] == np.inf
    q, qd, qdd = random_states(np.random.default_rng(3), 40, 2)
    np.testing.assert_allclose(robot.inverse_dynamics(q, qd, qdd),
                               planar_urdf.inverse_dynamics(q, qd, qdd), atol=1e-10)
    np.testing.assert_allclose(robot.forward_kinematics(q), planar_urdf.forward_kinematics(q),
                               atol=1e-14)


# -- the six-axis arm: kinematics, dynamics, limits, pickling ---------------------------------
def test_kinematics_match_pinocchio(arm):
    q = np.random.default_rng(4).uniform(-np.pi, np.pi, (30, 6))
    R, p = arm.tool_pose(q)
    J = arm.tool_jacobian(q)
    model, data = arm.model, arm.data
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q[k])
        M = data.oMf[arm.tool_frame_id]
        Jref = pin.computeFrameJacobian(model, data, q[k], arm.tool_frame_id,
                                        pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(p[k], M.translation, atol=1e-13)
        np.testing.assert_allclose(R[k], M.rotation, atol=1e-13)
        np.testing.assert_allclose(J[k], Jref, atol=1e-13)
    np.testing.assert_array_equal(arm.jacobian(q), J[:, :3])


def test_compiled_jacobian_equals_the_numpy_chain(arm, monkeypatch):
    """The compiled serial-chain Jacobian (model/_chain.py) against the numpy one, at many
    configurations, on the arm and on a model with locked joints."""
    pytest.importorskip("numba")
    q = np.random.default_rng(8).uniform(-np.pi, np.pi, (200, 6))
    locked = UrdfRobot.from_urdf(six_axis_urdf_path(), tool_frame=arm.tool_frame,
                                 locked_joints={arm.model.names[4]: 0.3})
    for robot, qq in ((arm, q), (locked, q[:, :5])):
        assert robot._serial
        J = robot.tool_jacobian(qq)
        monkeypatch.setattr(robot, "_serial", False)
        ref = robot.tool_jacobian(qq)
        monkeypatch.setattr(robot, "_serial", True)
        np.testing.assert_allclose(J, ref, rtol=0, atol=1e-13)
        assert np.abs(ref).max() > 0.1
        qd = np.random.default_rng(9).normal(size=qq.shape)
        np.testing.assert_allclose(robot.tool_velocity(qq, qd),
                                   np.einsum("kdn,kn->kd", ref[:, :3], qd), rtol=0, atol=1e-13)


def test_path_dynamics_identity(arm):
    """tau = m b + c a + g equals RNEA of the motion along the path; m = M q'."""
    rng = np.random.default_rng(5)
    q, dq, ddq = random_states(rng, 60, 6, scale=2.0)
    m, c, g = arm.path_dynamics(q, dq, ddq)
    a = rng.uniform(0.1, 4.0, 60)
    b = rng.uniform(-3.0, 3.0, 60)
    sdot = np.sqrt(a)[:, None]
    tau = arm.inverse_dynamics(q, dq * sdot, dq * b[:, None] + ddq * a[:, None])
    np.testing.assert_allclose(m * b[:, None] + c * a[:, None] + g, tau, atol=1e-9)
    np.testing.assert_allclose(m, np.einsum("kij,kj->ki", arm.mass_matrix(q), dq), atol=1e-9)
    # one-configuration loop of pinocchio.rnea as the reference for the batched pass
    ref = np.array([pin.rnea(arm.model, arm.data, q[k], dq[k], ddq[k]) for k in range(60)])
    np.testing.assert_allclose(arm.inverse_dynamics(q, dq, ddq), ref, atol=1e-12)


def test_gravity_override(arm):
    free = six_axis_robot(gravity=[0.0, 0.0, 0.0])
    q = np.random.default_rng(6).uniform(-3, 3, (10, 6))
    zero = np.zeros_like(q)
    np.testing.assert_allclose(free.inverse_dynamics(q, zero, zero), 0.0, atol=1e-14)
    assert np.abs(arm.inverse_dynamics(q, zero, zero)).max() > 1.0


def test_limits_read_from_urdf_and_overridable(arm):
    root = ET.fromstring(Path(six_axis_urdf_path()).read_text())
    lims = [j.find("limit") for j in root.iter("joint") if j.get("type") == "revolute"]
    np.testing.assert_array_equal(arm.effort_limit, [float(x.get("effort")) for x in lims])
    np.testing.assert_array_equal(arm.velocity_limit, [float(x.get("velocity")) for x in lims])
    np.testing.assert_array_equal(arm.position_lower, [float(x.get("lower")) for x in lims])
    np.testing.assert_array_equal(arm.position_upper, [float(x.get("upper")) for x in lims])
    prob = TraversalProblem(arm, six_axis_example(robot=arm).points)
    np.testing.assert_array_equal(prob.limits.torque[1], arm.effort_limit)
    np.testing.assert_array_equal(prob.limits.velocity[1], arm.velocity_limit)
    np.testing.assert_array_equal(prob.limits.velocity[0], -arm.velocity_limit)
    over = TraversalProblem(arm, prob.points, torque_limit=50.0, velocity_limit=np.inf)
    np.testing.assert_array_equal(over.limits.torque[1], np.full(6, 50.0))
    assert "velocity" not in over.timing(range(10)).discretize(20).families
    slow = six_axis_robot(velocity_limit=1.0)
    np.testing.assert_array_equal(slow.velocity_limit, np.ones(6))


def test_points_outside_joint_limits_are_rejected(arm):
    points = np.zeros((3, 6))
    points[1, 2] = 1.0
    points[2, 2] = 3.5  # the elbow's limit is pi
    with pytest.raises(ProblemError, match=r"points\[2, 2\].*position_upper\[2\]"):
        TraversalProblem(arm, points)


def test_pickle_round_trip(arm):
    clone = pickle.loads(pickle.dumps(arm))
    q, qd, qdd = random_states(np.random.default_rng(7), 20, 6)
    np.testing.assert_array_equal(clone.inverse_dynamics(q, qd, qdd),
                                  arm.inverse_dynamics(q, qd, qdd))
    assert clone.tool_frame == arm.tool_frame
    np.testing.assert_array_equal(clone.effort_limit, arm.effort_limit)


# -- errors ----------------------------------------------------------------------------------
def test_missing_tool_frame_names_it_and_the_links():
    with pytest.raises(ProblemError, match=r"tool_frame.*'flange'.*'link2'"):
        UrdfRobot.from_urdf(PLANAR_URDF, tool_frame="flange")


def test_missing_file_and_bad_xml():
    with pytest.raises(ProblemError, match="no such file"):
        UrdfRobot.from_urdf("/nonexistent/arm.urdf")
    with pytest.raises(ProblemError, match="could not parse"):
        UrdfRobot.from_urdf("<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
                        "</joint></robot>")


def test_unreachable_point_is_named(arm):
    P = six_axis_task_points().copy()
    P[3] = [1.5, 0.0, 0.1]
    with pytest.raises(ProblemError, match=r"positions\[3\] = \[1.5, 0.0, 0.1\] is unreachable"):
        task_configurations(arm, P, SIX_AXIS_ORIENTATION, n_seeds=8)


def test_missing_pinocchio_gives_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "pinocchio", None)  # makes `import pinocchio` fail
    with pytest.raises(SolverError, match=r"toptour\[urdf\]"):
        UrdfRobot.from_urdf(PLANAR_URDF)


def test_import_toptour_without_pinocchio():
    code = ("import sys; sys.modules['pinocchio'] = None; import toptour; "
            "p = toptour.paper_example(); print(p.evaluate(range(11), n_grid=50).status)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "optimal"


def test_default_tool_frame_is_the_last_link():
    assert UrdfRobot.from_urdf(PLANAR_URDF).tool_frame == "tool"


# -- IK on the six-axis arm ------------------------------------------------------------------
def test_ik_solutions_reach_the_pose_within_limits(arm):
    configs = six_axis_configurations(arm)
    P = six_axis_task_points()
    model, data = arm.model, arm.data
    for i, C in enumerate(configs):
        assert C.ndim == 2 and C.shape[1] == 6 and C.shape[0] >= 1
        assert np.all(C >= arm.position_lower) and np.all(C <= arm.position_upper)
        # distinct: no two solutions are the same configuration
        gaps = np.abs(C[:, None] - C[None]).max(axis=2) + np.eye(len(C)) * 1e9
        assert gaps.min() > 1e-6
        for q in C:  # FK by pinocchio itself, independent of the numpy kinematics
            pin.framesForwardKinematics(model, data, q)
            M = data.oMf[arm.tool_frame_id]
            np.testing.assert_allclose(M.translation, P[i], atol=1e-9)
            np.testing.assert_allclose(M.rotation, SIX_AXIS_ORIENTATION, atol=1e-9)
        # sorted by distance to the reference posture
        d = np.linalg.norm(C - SIX_AXIS_REFERENCE, axis=1)
        assert np.all(np.diff(d) >= 0)


def test_ik_finds_all_eight_branches(arm):
    """A UR-type arm (three parallel axes, offset wrist) has 8 IK branches for a generic pose;
    with +-2 pi limits (elbow +-pi) all of them are within the limits."""
    sols = inverse_kinematics(arm, six_axis_task_points()[5], SIX_AXIS_ORIENTATION,
                              n_seeds=64, rng=np.random.default_rng(8))
    assert sols.shape == (8, 6)


def test_position_only_ik_on_a_redundant_task(arm):
    """Three coordinates for six joints: every converged seed is a solution."""
    p = six_axis_task_points()[0]
    sols = inverse_kinematics(arm, p, n_seeds=6, rng=np.random.default_rng(9))
    assert sols.shape[0] >= 2
    np.testing.assert_allclose(arm.forward_kinematics(sols), np.tile(p, (len(sols), 1)),
                               atol=1e-9)


def test_select_configurations_closest_to_reference():
    C = [np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([[2.0, 2.0], [0.9, 1.1]])]
    np.testing.assert_array_equal(select_configurations(C, [1.0, 1.0]), [[1, 1], [0.9, 1.1]])
    np.testing.assert_array_equal(select_configurations(C), [[0, 0], [2, 2]])


# -- the six-axis example: convex vs toppra --------------------------------------------------
def test_six_axis_convex_agrees_with_toppra(six_axis):
    rng = np.random.default_rng(10)
    orders = [np.arange(10)] + [rng.permutation(10) for _ in range(3)]
    for order in orders:
        ours = six_axis.evaluate(order, method="convex", n_grid=200, scheme="interpolation")
        ref = six_axis.evaluate(order, method="toppra", n_grid=200, scheme="interpolation")
        assert ours.status == "optimal" and ref.status == "feasible"
        # the convex optimum of the same discretized problem can only be faster
        assert ours.duration <= ref.duration * (1 + 1e-6)
        assert ours.duration == pytest.approx(ref.duration, rel=6e-3)


def test_six_axis_default_scheme_respects_the_limits(six_axis):
    res = six_axis.evaluate(np.arange(10), n_grid=200)
    assert res.status == "optimal"
    ratios = res.limit_ratios()
    assert set(ratios) >= {"torque", "velocity", "tool_speed"}
    assert ratios["worst"] < 1.0 + 1e-3
    traj = res.sample(0.002)
    assert traj.tool_speed.max() <= six_axis.tool_speed_limit * (1 + 1e-3)
    assert np.all(np.abs(traj.qd) <= six_axis.robot.velocity_limit * (1 + 1e-3))


def test_wrap_into_limits_keeps_the_angle_and_picks_the_nearest(arm):
    from toptour.model.ik import wrap_into_limits

    rng = np.random.default_rng(11)
    q = rng.uniform(-9.0, 9.0, (200, 6))
    center = rng.uniform(-3.0, 3.0, 6)
    out, inside = wrap_into_limits(q, arm, center)
    assert inside.all()
    turns = (out - q) / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-12)  # same angles
    lo, hi = arm.position_lower, arm.position_upper
    for shift in (-2 * np.pi, 2 * np.pi):  # no other valid representative is nearer
        alt = out + shift
        valid = (alt >= lo) & (alt <= hi)
        assert np.all(np.abs(alt - center)[valid] >= np.abs(out - center)[valid] - 1e-12)


ONE_JOINT = """<robot name="pendulum">
  <link name="base"/>
  <link name="arm">
    <inertial><origin xyz="0.5 0 0"/><mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
</robot>"""


def test_one_joint_urdf_gives_column_arrays_and_solves():
    """pinocchio's batched RNEA returns a flat array for one joint; toptour's must be (K, 1)."""
    robot = UrdfRobot.from_urdf(ONE_JOINT, tool_frame="arm")
    q = np.linspace(-1, 1, 7)[:, None]
    tau = robot.inverse_dynamics(q, np.ones_like(q), np.ones_like(q))
    assert tau.shape == (7, 1)
    # gravity along -z, axis z: the torque is the inertia about the joint times qdd
    inertia = 0.01 + 2.0 * 0.5**2
    np.testing.assert_allclose(tau[:, 0], inertia * 1.0, rtol=1e-12)
    prob = TraversalProblem(robot, [[0.0], [1.0], [0.4]])
    r = prob.evaluate([0, 1, 2], n_grid=30)
    assert r.status == "optimal" and r.limit_ratios()["worst"] <= 1.005


def _pinocchio_path_dynamics(robot, q, dq, ddq):
    """Three pinocchio RNEA calls per configuration: g, M q' (+ g), M q'' + C q' (+ g)."""
    qp = robot.to_pinocchio(q).T
    out = []
    for k in range(q.shape[0]):
        g = pin.rnea(robot.model, robot.data, qp[k], np.zeros(robot.n_dof), np.zeros(robot.n_dof))
        m = pin.rnea(robot.model, robot.data, qp[k], np.zeros(robot.n_dof), dq[k]) - g
        c = pin.rnea(robot.model, robot.data, qp[k], dq[k], ddq[k]) - g
        out.append((m, c, g))
    return [np.array(x) for x in zip(*out, strict=True)]


def _prismatic_urdf():
    """The planar test arm with a prismatic second joint and rotational inertia on both links."""
    text = PLANAR_URDF.read_text()
    text = text.replace('<joint name="joint2" type="revolute">', '<joint name="joint2" '
                        'type="prismatic">').replace(
        'upper="6.283185307179586" effort="140" velocity="10"/>\n  </joint>\n  <link '
        'name="link2">', 'upper="0.5" effort="140" velocity="10"/>\n  </joint>\n  <link '
        'name="link2">')
    text = text.replace('<axis xyz="0 -1 0"/>\n    <limit lower="-6.283185307179586" '
                        'upper="0.5"', '<axis xyz="0.6 0 0.8"/>\n    <limit lower="-0.5" '
                        'upper="0.5"')
    text = text.replace('ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"',
                        'ixx="0.3" ixy="0.01" ixz="-0.02" iyy="0.2" iyz="0.03" izz="0.1"')
    assert 'type="prismatic"' in text and 'upper="0.5"' in text and 'ixx="0.3"' in text
    return text


def test_compiled_path_dynamics_equal_pinocchio(arm):
    """The compiled serial-chain RNEA (model/_chain.py, three passes on shared kinematics)
    against three pinocchio.rnea calls per configuration: the six-axis arm, the arm with a
    locked joint, with gravity changed and rotor inertia (armature) added, the planar URDF, and
    a prismatic joint with full rotational inertias."""
    pytest.importorskip("numba")
    rng = np.random.default_rng(11)
    locked = UrdfRobot.from_urdf(six_axis_urdf_path(), tool_frame=arm.tool_frame,
                                 locked_joints={arm.model.names[3]: -0.4})
    tilted = six_axis_robot(gravity=[1.0, -2.0, -9.0])
    tilted.model.armature[:] = rng.uniform(0.01, 0.2, 6)
    tilted._read_bodies()
    prismatic = UrdfRobot.from_urdf(_prismatic_urdf())
    assert not prismatic.revolute[1]
    for robot in (arm, locked, tilted, UrdfRobot.from_urdf(PLANAR_URDF), prismatic):
        assert robot._bodies is not None
        q, dq, ddq = random_states(rng, 40, robot.n_dof, scale=2.0)
        m, c, g = robot.path_dynamics(q, dq, ddq)
        ref = _pinocchio_path_dynamics(robot, q, dq, ddq)
        for x, r in zip((m, c, g), ref, strict=True):
            assert np.abs(r).max() > 0.1
            np.testing.assert_allclose(x, r, rtol=0, atol=1e-11 * (1 + np.abs(r).max()))
