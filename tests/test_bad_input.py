"""The bad-input table: every misuse ends in a clear exception or a status, never a crash.

Each row: how to provoke it, and what must come out -- an exception type with a message that
names the offending field, or a result status (with a message naming the cause).
"""

import os
import stat

import numpy as np
import pytest
from conftest import PAPER_TOML

import toptour
from toptour import NoSolutionError, PlanarTwoLink, ProblemError, TraversalProblem
from toptour.cli import main as cli

ROBOT = PlanarTwoLink()
PTS = np.array([[0.1, 1.0], [0.6, 1.4], [1.1, 0.9], [1.4, 1.6]])


def problem(**kw):
    args = {"robot": ROBOT, "points": PTS, "torque_limit": 140.0}
    args.update(kw)
    return TraversalProblem(**args)


def evaluate(order=(0, 1, 2, 3), n_grid=40, **kw):
    return problem().evaluate(list(order), n_grid=n_grid, **kw)


def paper_file(tmp_path, text):
    f = tmp_path / f"p{len(list(tmp_path.glob('p*.toml')))}.toml"
    f.write_text(text)
    return str(f)


GOOD_TOML = PAPER_TOML

LIB = [
    # (id, callable, expected exception or status, message pattern)
    ("nan-point", lambda: problem(points=[[0, 1], [np.nan, 1]]), ProblemError,
     r"points\[1, 0\]: must be finite"),
    ("inf-point", lambda: problem(points=[[0, 1], [np.inf, 1]]), ProblemError,
     r"points\[1, 0\]: must be finite"),
    ("one-point", lambda: problem(points=[[0, 1]]), ProblemError, "at least 2 points"),
    ("wrong-columns", lambda: problem(points=np.zeros((3, 3))), ProblemError,
     r"points: expected shape \(n_c, 2\)"),
    ("1d-points", lambda: problem(points=[0.0, 1.0, 2.0]), ProblemError, "2-d array"),
    ("string-points", lambda: problem(points=[["a", "b"], ["c", "d"]]), ProblemError,
     r"points\[0\]\[0\]: expected numbers, got the string 'a'"),
    ("duplicate-points", lambda: problem(points=[[0, 1], [0.5, 1], [0, 1]]), ProblemError,
     r"points\[0\] and points\[2\] are the same point"),
    ("all-equal", lambda: problem(points=[[0.2, 1]] * 3), ProblemError, "are the same point"),
    ("unreachable", lambda: ROBOT.ik_branch([[0.5, 0.5], [3.0, 0.0]]), ProblemError,
     r"points\[1\].*unreachable.*3 m"),
    ("negative-torque", lambda: problem(torque_limit=-1.0), ProblemError,
     r"torque_limit\[0\]: a symmetric limit must be > 0"),
    ("zero-torque", lambda: problem(torque_limit=[140.0, 0.0]), ProblemError,
     r"torque_limit\[1\]"),
    ("inverted-torque", lambda: problem(torque_limit=[[10, -5], [-10, 5]]), ProblemError,
     r"torque_limit\[:, 0\]: lower limit 10.0 must be below upper limit -10.0"),
    ("nan-torque", lambda: problem(torque_limit=np.nan), ProblemError, "torque_limit"),
    ("negative-velocity", lambda: problem(velocity_limit=[-1.0, 1.0]), ProblemError,
     r"velocity_limit\[0\]"),
    ("zero-tool-speed", lambda: problem(tool_speed_limit=0.0), ProblemError,
     "tool_speed_limit: must be > 0"),
    ("bad-accel-shape", lambda: problem(acceleration_limit=[1, 2, 3]), ProblemError,
     "acceleration_limit: expected a scalar"),
    ("negative-boundary", lambda: problem(boundary_speed=(0.0, -1.0)), ProblemError,
     r"boundary_speed\[1\]: must be >= 0"),
    ("knot-shape", lambda: problem(knot_speed=[1.0, 2.0, 3.0]), ProblemError,
     r"knot_speed: expected a scalar or shape \(2,\)"),
    ("negative-knot", lambda: problem(knot_speed=[1.0, -2.0]), ProblemError,
     r"knot_speed\[1\]: must be >= 0"),
    ("not-a-robot", lambda: TraversalProblem(robot="ur5", points=PTS), ProblemError,
     "robot: expected a toptour Robot"),
    ("order-short", lambda: evaluate([0, 1, 2]), ProblemError, "expected 4 point indices"),
    ("order-repeat", lambda: evaluate([0, 1, 1, 2]), ProblemError, "permutation"),
    ("order-out-of-range", lambda: evaluate([1, 2, 3, 4]), ProblemError, "permutation"),
    ("order-float", lambda: evaluate([0, 1, 2, 2.5]), ProblemError, "integers"),
    ("grid-too-small", lambda: evaluate(n_grid=2), ProblemError,
     r"n_grid: 2 intervals are too few for 3 path segments"),
    ("grid-not-int", lambda: evaluate(n_grid=10.5), ProblemError, "n_grid: expected an integer"),
    ("unknown-method", lambda: evaluate(method="bobrow"), ProblemError,
     "method: unknown inner method 'bobrow'"),
    ("unknown-scheme", lambda: evaluate(scheme="spline"), ProblemError,
     "scheme: inner method '(ipm|clarabel)' supports .*got 'spline'"),
    ("unknown-backend", lambda: evaluate(backend="mosek"), ProblemError,
     "backend: unknown value"),
    ("toppra-knots", lambda: problem(knot_speed=1.0).evaluate(range(4), method="toppra"),
     ProblemError, "knot_speed: method='toppra' cannot impose"),
    ("bad-dt", lambda: evaluate().sample(0.0), ProblemError, "dt: must be a positive"),
    ("gravity-infeasible", lambda: problem(torque_limit=10.0).evaluate(range(4), n_grid=40),
     "infeasible", "infeasible"),
    ("knot-unreachable", lambda: problem(knot_speed=[50.0, 1.0]).evaluate(range(4), n_grid=40),
     "infeasible", r"knot_speed\[0\] \(at order\[1\]\) = 50 m/s cannot be met"),
    ("sample-infeasible",
     lambda: problem(torque_limit=10.0).evaluate(range(4), n_grid=40).sample(0.01),
     NoSolutionError, "status 'infeasible'"),
    # -- the defects found by trying toptour as users would ---------------------------------
    ("no-finite-limit", lambda: problem(torque_limit=np.inf), ProblemError,
     "limits: no finite torque, velocity, acceleration or tool speed limit"),
    ("string-torque", lambda: problem(torque_limit="140"), ProblemError,
     "torque_limit: expected numbers, got the string '140'"),
    ("ragged-torque", lambda: problem(torque_limit=[[-1, -2], [3]]), ProblemError,
     "torque_limit: expected numbers.*ragged"),
    ("one-way-velocity", lambda: problem(velocity_limit=[[0.5, -1], [1, 1]]), ProblemError,
     r"velocity_limit\[:, 0\]: a joint speed limit must allow both directions"),
    ("unknown-inner-option", lambda: evaluate(foo=1), ProblemError,
     "foo: not an option of inner method '(ipm|clarabel)'"),
    ("bool-order", lambda: evaluate(order=[False, True, 2, 3]), ProblemError,
     "order: indices must be integers, not booleans"),
    ("huge-grid", lambda: evaluate(n_grid=10**6), ProblemError,
     "n_grid: 1000000 intervals is more than toptour builds"),
    ("huge-sample", lambda: evaluate().sample(1e-9), ProblemError,
     r"dt: 1e-09 s over T = .* samples, more than"),
    ("gravity-at-rest", lambda: problem(torque_limit=10.0).evaluate(range(4), n_grid=40),
     "infeasible", "cannot stand still at boundary_speed|even standing still"),
    ("search-max-evaluations-0",
     lambda: toptour.search(problem(), method="exact", n_grid=30, workers=1,
                            max_evaluations=0), ProblemError, "max_evaluations: must be >= 1"),
    ("search-negative-time-limit",
     lambda: toptour.search(problem(), n_grid=30, workers=1, time_limit=-5), ProblemError,
     "time_limit: must be > 0"),
    ("search-negative-gap",
     lambda: toptour.search(problem(), method="exact", n_grid=30, workers=1, gap_tol=-1),
     ProblemError, "gap_tol: must be >= 0"),
    ("search-option-of-another-method",
     lambda: toptour.search(problem(), method="ga", n_grid=30, workers=1, chunk=3),
     ProblemError, "chunk: not an option of method 'ga'"),
    ("search-too-many-workers",
     lambda: toptour.search(problem(), n_grid=30, workers=1000), ProblemError,
     "workers: 1000 is more than 4 per core"),
]


@pytest.mark.parametrize("case", LIB, ids=[c[0] for c in LIB])
def test_library_bad_input(case):
    _, call, expect, pattern = case
    if isinstance(expect, str):
        result = call()
        assert result.status == expect
        assert not result.success and result.duration == float("inf")
        import re

        assert re.search(pattern, result.message), result.message
    else:
        with pytest.raises(expect, match=pattern):
            call()


def cli_cases(tmp_path):
    good = paper_file(tmp_path, GOOD_TOML)
    orders = tmp_path / "o.csv"
    orders.write_text("0,1,2,3,4,5,6,7,8,9,10\n")
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database")
    ro = tmp_path / "readonly"
    ro.mkdir()
    os.chmod(ro, stat.S_IRUSR | stat.S_IXUSR)
    not_a_dir = tmp_path / "a_file"
    not_a_dir.write_text("")
    bad_orders = tmp_path / "bad.csv"
    bad_orders.write_text("0,1,2,3,4,5,6,7,8,9,9\n")
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(GOOD_TOML.replace("140.0", "140.0 # caf\u00e9").encode("latin-1"))
    nul = tmp_path / "nul.toml"
    nul.write_bytes(GOOD_TOML.encode() + b"\x00\x01")
    binary_orders = tmp_path / "bin.csv"
    binary_orders.write_bytes(bytes(range(256)))
    nested = tmp_path / "nested.json"
    nested.write_text("[" * 100_000 + "]" * 100_000)
    bools = tmp_path / "bools.json"
    bools.write_text("[[false, true, 2, 3, 4, 5, 6, 7, 8, 9, 10]]")
    ragged = paper_file(tmp_path, GOOD_TOML.replace("torque = 140.0",
                                                    "torque = [[-1.0, -2.0], [3.0]]"))
    opts = paper_file(tmp_path, GOOD_TOML + '[search]\nmethod = "ga"\n[search.options]\n'
                                            'time_limit = "10"\n')
    no_limits = paper_file(tmp_path, GOOD_TOML.replace("[limits]\ntorque = 140.0\n", ""))
    return {
        "malformed-toml": (["evaluate", paper_file(tmp_path, "[robot\n"), "--orders",
                            str(orders)], "not valid TOML"),
        "unknown-key": (["evaluate", paper_file(tmp_path, GOOD_TOML + "colour = 1\n"),
                         "--orders", str(orders)], r"\[limits\] colour: unknown key"),
        "wrong-type": (["evaluate", paper_file(tmp_path, GOOD_TOML.replace("140.0", "'x'")),
                        "--orders", str(orders)], r"\[limits\] torque: expected"),
        "missing-table": (["evaluate", paper_file(tmp_path, "[limits]\ntorque = 1.0\n"),
                           "--orders", str(orders)], r"\[robot\]: missing table"),
        "no-such-file": (["evaluate", str(tmp_path / "none.toml"), "--orders", str(orders)],
                         "no such file"),
        "orders-not-permutation": (["evaluate", good, "--orders", str(bad_orders)],
                                   "permutation"),
        "store-not-toptour": (["evaluate", good, "--orders", str(orders), "--n-grid", "30",
                               "--store", str(junk)], "not a toptour result store"),
        "read-only-output": (["evaluate", good, "--orders", str(orders), "--n-grid", "30",
                              "--out", str(ro / "sub" / "r.csv")], "cannot write"),
        "output-under-a-file": (["evaluate", good, "--orders", str(orders), "--n-grid", "30",
                                 "--out", str(not_a_dir / "r.csv")], "cannot write"),
        "bad-workers": (["evaluate", good, "--orders", str(orders), "--workers", "0"],
                        r"workers: must be >= 1, got 0"),
        "latin1-problem": (["evaluate", str(latin1), "--orders", str(orders)],
                           "not UTF-8 text"),
        "nul-problem": (["evaluate", str(nul), "--orders", str(orders)], "NUL bytes"),
        "directory-problem": (["evaluate", str(tmp_path), "--orders", str(orders)],
                              "is a directory"),
        "binary-orders": (["evaluate", good, "--orders", str(binary_orders)],
                          "not UTF-8 text|NUL bytes"),
        "nested-orders": (["evaluate", good, "--orders", str(nested)], "nested too deeply"),
        "bool-orders": (["evaluate", good, "--orders", str(bools)], "not booleans"),
        "bad-scheduler": (["evaluate", good, "--orders", str(orders), "--scheduler",
                           "not-an-address"], "scheduler: cannot connect"),
        "ragged-torque-file": (["evaluate", ragged, "--orders", str(orders)], "ragged"),
        "string-search-option": (["solve", opts, "--out", str(tmp_path / "o"), "--quiet"],
                                 r"\[search.options\] time_limit: expected a number"),
        "no-limits-file": (["evaluate", no_limits, "--orders", str(orders)],
                           "no finite torque"),
    }


CLI_IDS = ["malformed-toml", "unknown-key", "wrong-type", "missing-table", "no-such-file",
           "orders-not-permutation", "store-not-toptour", "read-only-output",
           "output-under-a-file", "bad-workers", "latin1-problem", "nul-problem",
           "directory-problem", "binary-orders", "nested-orders", "bool-orders",
           "bad-scheduler", "ragged-torque-file", "string-search-option", "no-limits-file"]


@pytest.mark.parametrize("case", CLI_IDS)
def test_cli_bad_input(case, tmp_path, capsys):
    if case == "read-only-output" and os.geteuid() == 0:
        pytest.skip("root ignores directory permissions")
    argv, pattern = cli_cases(tmp_path)[case]
    code = cli(argv + ["--quiet"] if argv[0] == "evaluate" and "--quiet" not in argv else argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "Traceback" not in err[0]
    import re

    assert re.search(pattern, err[0]), err[0]


def test_table_has_at_least_30_cases():
    assert len(LIB) + len(CLI_IDS) >= 30
