import pytest
from conftest import PAPER_TOML

import toptour
from toptour import ProblemError
from toptour.io.problem_file import load_problem, loads_problem

BASE = PAPER_TOML


def test_paper_file_matches_library_example():
    pf = load_problem("examples/paper.toml")
    lib = toptour.paper_example()
    assert (pf.problem.points == lib.points).all()
    r1 = pf.problem.evaluate(range(11), n_grid=60)
    r2 = lib.evaluate(range(11), n_grid=60)
    assert r1.duration == pytest.approx(r2.duration, rel=1e-9)
    assert pf.inner["n_grid"] == 200 and pf.search["method"] == "ga"


def test_problem_key_changes_with_the_problem():
    a = loads_problem(BASE).problem_key()
    assert a == loads_problem(BASE).problem_key()
    assert a != loads_problem(BASE.replace("140.0", "150.0")).problem_key()
    assert a != loads_problem(BASE + "[inner]\nn_grid = 100\n").problem_key()


def test_joint_space_points():
    text = """
[robot]
type = "planar_two_link"
[points]
space = "joint"
joints = [[0.1, 1.0], [0.5, 1.2], [0.9, 0.8]]
[limits]
torque = 140.0
"""
    pf = loads_problem(text)
    assert pf.problem.points.shape == (3, 2)
    assert pf.problem.evaluate([0, 1, 2], n_grid=40).status == "optimal"


@pytest.mark.parametrize("text, match", [
    ("[robot\n", "not valid TOML"),
    (BASE + "[colour]\nx = 1\n", r"\[colour\]: unknown table"),
    (BASE.replace('type = "planar_two_link"', 'type = "planar_two_link"\nwheels = 4'),
     r"\[robot\] wheels: unknown key"),
    (BASE.replace("torque = 140.0", 'torque = "strong"'), r"\[limits\] torque: expected"),
    (BASE.replace('space = "cartesian"\n', ""), r"\[points\] space: missing required key"),
    (BASE.replace("[robot]\ntype = \"planar_two_link\"\n", ""), r"\[robot\]: missing table"),
    (BASE.replace('preset = "paper"', "coordinates = [[5.0, 0.0], [1.0, 0.0]]"),
     r"points\[0\].*unreachable"),
    (BASE.replace("torque = 140.0", "torque = [[1, 2, 3]]"), r"torque_limit"),
    (BASE.replace('preset = "paper"', 'preset = "moon"'), r"unknown preset"),
    (BASE + "[speeds]\nboundary = [0.0]\n", r"\[speeds\] boundary"),
    (BASE.replace('type = "planar_two_link"', 'type = "scara"'), r"unknown robot type"),
    (BASE.replace("torque = 140.0", "torque = true"), r"\[limits\] torque: expected"),
])
def test_bad_files_name_the_key(text, match):
    with pytest.raises(ProblemError, match=match):
        loads_problem(text, source="bad.toml")


def test_missing_file():
    with pytest.raises(ProblemError, match="no such file"):
        load_problem("does/not/exist.toml")


def test_six_axis_file_matches_library_example():
    pytest.importorskip("pinocchio")
    pf = load_problem("examples/six_axis.toml")
    lib = toptour.six_axis_example()
    assert abs(pf.problem.points - lib.points).max() < 1e-9
    assert pf.problem.limits.tool_speed == lib.limits.tool_speed
    r1 = pf.problem.evaluate(range(10), n_grid=60)
    r2 = lib.evaluate(range(10), n_grid=60)
    assert r1.duration == pytest.approx(r2.duration, rel=1e-9)


def test_both_elbows_give_configurations():
    pf = loads_problem(BASE.replace('preset = "paper"', 'preset = "paper"\nelbow = "both"'))
    assert pf.problem.configurations is not None
    assert all(c.shape == (2, 2) for c in pf.problem.configurations)
    assert (pf.problem.points == toptour.paper_example().points).all()
    with pytest.raises(ProblemError, match=r"\[points\] orientation"):
        loads_problem(BASE.replace('preset = "paper"',
                                   'preset = "paper"\norientation = [[1.0]]'))
