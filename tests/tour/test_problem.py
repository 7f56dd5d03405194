import numpy as np
import pytest

import toptour
from toptour import ProblemError, TraversalProblem


def test_paper_example_points():
    prob = toptour.paper_example()
    s = 0.18 + 0.08 * np.arange(11)
    task = np.column_stack([np.sin(5 * np.pi * s) * np.cos(np.pi * s),
                            1.5 * np.sin(5 * np.pi * s) * np.sin(np.pi * s)])
    assert prob.points.shape == (11, 2)
    np.testing.assert_allclose(prob.robot.forward_kinematics(prob.points), task, atol=1e-12)
    assert np.all(prob.points[:, 1] >= 0)
    assert np.all(toptour.paper_example(elbow=-1).points[:, 1] <= 0)
    np.testing.assert_array_equal(prob.limits.torque[1], [140, 140])
    assert prob.limits.velocity is None


def test_tool_path_length_is_positive_and_order_dependent(paper):
    a = paper.timing(range(11)).tool_path_length()
    b = paper.timing([0, 5, 1, 6, 2, 7, 3, 8, 4, 9, 10]).tool_path_length()
    chord = np.linalg.norm(np.diff(paper.task_points, axis=0), axis=1).sum()
    assert a >= chord * 0.999  # a path through the points is no shorter than the polyline
    assert b != pytest.approx(a)


@pytest.mark.parametrize("order, match", [
    ([0, 1, 2], "expected 11 point indices"),
    (list(range(10)) + [10.5], "integers"),
    (list(range(10)) + [0], "permutation"),
    (list(range(1, 12)), "permutation"),
    ("abc", "point indices"),
])
def test_bad_orders(paper, order, match):
    with pytest.raises(ProblemError, match=match):
        paper.evaluate(order)


def test_bad_problem_input():
    robot = toptour.PlanarTwoLink()
    with pytest.raises(ProblemError, match="points"):
        TraversalProblem(robot, np.zeros((3, 3)), torque_limit=1.0)
    with pytest.raises(ProblemError, match=r"points\[0\] and points\[2\] are the same"):
        TraversalProblem(robot, [[0, 1], [1, 1], [0, 1]], torque_limit=100)
    with pytest.raises(ProblemError, match=r"knot_speed"):
        TraversalProblem(robot, [[0, 1], [1, 1], [0, 2]], torque_limit=100, knot_speed=[1, 2])
    with pytest.raises(ProblemError, match=r"boundary_speed\[1\]"):
        TraversalProblem(robot, [[0, 1], [1, 1]], torque_limit=100, boundary_speed=(0, -1))
    with pytest.raises(ProblemError, match="path"):
        TraversalProblem(robot, [[0, 1], [1, 1]], torque_limit=100, path="bezier")


def test_cubic_path_option(paper):
    cubic = toptour.paper_example(path="cubic")
    r = cubic.evaluate(range(11))
    assert r.status == "optimal" and np.isfinite(r.duration)
