"""Locked joints, the tool frame and redundant IK: on the test URDF and, when the optional extra
``[robots]`` (PyPI ``example-robot-data``) is installed, on the Panda, UR5 and Kinova Jaco2."""

from __future__ import annotations

from importlib import metadata

import numpy as np
import pytest
from conftest import DATA_DIR

pin = pytest.importorskip("pinocchio")

import toptour  # noqa: E402
from toptour.model.ik import inverse_kinematics  # noqa: E402
from toptour.model.urdf import UrdfRobot, example_robot_urdf  # noqa: E402

PLANAR_URDF = DATA_DIR / "planar_2r.urdf"

try:
    metadata.distribution("example-robot-data")
    HAVE_ERD = True
except metadata.PackageNotFoundError:
    HAVE_ERD = False
needs_erd = pytest.mark.skipif(not HAVE_ERD, reason="example-robot-data not installed "
                               "(pip install '.[robots]')")
FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}


def _full_vs_reduced(full, reduced, locked, rng, K=20):
    """Inverse dynamics of the reduced robot against the full model with the locked joints
    held at their values (zero speed and acceleration)."""
    keep = [i for i, name in enumerate(full.joint_names) if name not in locked]
    fixed = {full.joint_names.index(n): v for n, v in locked.items()}
    q = rng.uniform(-1, 1, size=(K, reduced.n_dof))
    qd = rng.uniform(-1, 1, size=(K, reduced.n_dof))
    qdd = rng.uniform(-1, 1, size=(K, reduced.n_dof))
    Q, Qd, Qdd = (np.zeros((K, full.n_dof)) for _ in range(3))
    Q[:, keep], Qd[:, keep], Qdd[:, keep] = q, qd, qdd
    for j, v in fixed.items():
        Q[:, j] = v
    tau_full = full.inverse_dynamics(Q, Qd, Qdd)[:, keep]
    np.testing.assert_allclose(reduced.inverse_dynamics(q, qd, qdd), tau_full, atol=1e-9)
    np.testing.assert_allclose(reduced.forward_kinematics(q), full.forward_kinematics(Q),
                               atol=1e-12)


def test_locked_joint_dynamics_equal_the_full_model_held_there():
    full = UrdfRobot.from_urdf(PLANAR_URDF)
    locked = {"joint2": 0.7}
    reduced = UrdfRobot.from_urdf(PLANAR_URDF, locked_joints=locked)
    assert reduced.n_dof == 1 and reduced.joint_names == ("joint1",)
    assert reduced.locked_joints == locked
    _full_vs_reduced(full, reduced, locked, np.random.default_rng(0))
    assert reduced.describe()["locked_joints"] == locked
    assert reduced.describe() != full.describe()


def test_locked_joints_errors():
    with pytest.raises(toptour.ProblemError, match=r"locked_joints: .*no joint 'elbow'.*"
                                                   r"\['joint1', 'joint2'\]"):
        UrdfRobot.from_urdf(PLANAR_URDF, locked_joints={"elbow": 0.0})
    with pytest.raises(toptour.ProblemError, match=r"locked_joints\['joint2'\] = 9.0 is outside"):
        UrdfRobot.from_urdf(PLANAR_URDF, locked_joints={"joint2": 9.0})
    with pytest.raises(toptour.ProblemError, match="locks every joint"):
        UrdfRobot.from_urdf(PLANAR_URDF, locked_joints={"joint1": 0.0, "joint2": 0.0})


def test_locked_joints_in_a_problem_file(tmp_path):
    from toptour.io.problem_file import loads_problem

    text = f"""[robot]
type = "urdf"
file = "{PLANAR_URDF}"
locked_joints = {{ joint2 = 0.5 }}
[points]
space = "joint"
joints = [[0.0], [0.5], [1.0]]
"""
    pf = loads_problem(text)
    assert pf.problem.robot.n_dof == 1
    with pytest.raises(toptour.ProblemError, match=r"\[robot\].*no joint 'nope'"):
        loads_problem(text.replace("joint2 = 0.5", "nope = 0.5"))


@needs_erd
def test_panda_fingers_locked():
    full = UrdfRobot.from_urdf(example_robot_urdf("panda"), "panda_hand_tcp")
    assert full.n_dof == 9
    panda = UrdfRobot.from_urdf(example_robot_urdf("panda"), "panda_hand_tcp",
                                locked_joints=FINGERS)
    assert panda.n_dof == 7
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    _full_vs_reduced(full, panda, FINGERS, np.random.default_rng(1))


@needs_erd
@pytest.mark.parametrize("name, frames", [
    ("kinova", ["j2s6s200_end_effector", "j2s6s200_link_finger_tip_1",
                "j2s6s200_link_finger_tip_2"]),
    ("ur5", ["ee_link", "tool0"]),
    ("panda", ["panda_leftfinger", "panda_rightfinger", "panda_hand_tcp"])])
def test_no_silent_tool_frame(name, frames):
    with pytest.raises(toptour.ProblemError, match="tool_frame: not given") as err:
        UrdfRobot.from_urdf(example_robot_urdf(name))
    for f in frames:
        assert repr(f) in str(err.value)


def test_single_leaf_is_the_tool():
    assert UrdfRobot.from_urdf(PLANAR_URDF).tool_frame == "tool"


@needs_erd
def test_redundant_ik_is_deterministic_and_closest():
    """7 joints, a full pose: the configuration no longer depends on the random seeds, and no
    point of the sampled self-motion is closer to the reference posture."""
    panda = UrdfRobot.from_urdf(example_robot_urdf("panda"), "panda_hand_tcp",
                                locked_joints=FINGERS)
    R = np.diag([1.0, -1.0, -1.0])
    p = np.array([0.45, -0.15, 0.25])
    ref = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    firsts = [inverse_kinematics(panda, p, R, reference=ref, n_seeds=12,
                                 rng=np.random.default_rng(s))[0] for s in range(3)]
    for q in firsts[1:]:
        np.testing.assert_allclose(q, firsts[0], atol=1e-7)
    sols = inverse_kinematics(panda, p, R, reference=ref, n_seeds=12, self_motion=4,
                              self_motion_step=0.1)
    Rq, pq = panda.tool_pose(sols)
    np.testing.assert_allclose(pq, np.tile(p, (len(sols), 1)), atol=1e-9)
    np.testing.assert_allclose(Rq, np.broadcast_to(R, Rq.shape), atol=1e-9)
    d = np.linalg.norm(sols - ref, axis=1)
    assert np.argmin(d) == 0 and len(sols) >= 5
    np.testing.assert_allclose(sols[0], firsts[0], atol=1e-7)


@needs_erd
@pytest.mark.parametrize("name, tool, locked", [
    ("ur5", "tool0", None), ("panda", "panda_hand_tcp", FINGERS),
    ("kinova", "j2s6s200_end_effector", None)])
def test_compiled_path_dynamics_on_real_arms(name, tool, locked):
    """The compiled RNEA (every joint of these arms is on one chain) against pinocchio's: the
    Jaco2's continuous joints, the Panda with its fingers locked."""
    pytest.importorskip("numba")
    robot = UrdfRobot.from_urdf(example_robot_urdf(name), tool, locked_joints=locked)
    assert robot._bodies is not None
    rng = np.random.default_rng(3)
    q, dq, ddq = rng.uniform(-2, 2, (3, 30, robot.n_dof))
    got = robot.path_dynamics(q, dq, ddq)
    robot._bodies = None  # pinocchio's batched RNEA
    ref = robot.path_dynamics(q, dq, ddq)
    for x, r in zip(got, ref, strict=True):
        np.testing.assert_allclose(x, r, rtol=0, atol=1e-10 * (1 + np.abs(r).max()))
