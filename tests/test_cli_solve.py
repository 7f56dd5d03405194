"""``toptour solve``, ``plot`` and ``validate`` end to end through a subprocess."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

import toptour
from toptour.io.problem_file import load_problem

SMALL = """
[robot]
type = "planar_two_link"
[points]
space = "cartesian"
coordinates = [[0.9, 0.9], [1.2, 0.3], [0.4, 1.3], [-0.3, 1.2], [1.3, 0.8], [0.7, 0.5],
               [0.2, 0.8]]
elbow = 1
[limits]
torque = 140.0
[inner]
n_grid = 42
[search]
method = "ga"
seed = 3
[search.options]
pop_size = 12
max_gen = 25
"""


def run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "toptour.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture
def small(tmp_path):
    f = tmp_path / "small.toml"
    f.write_text(SMALL)
    return f


def test_solve_writes_result_trajectory_figures(small, tmp_path):
    out = tmp_path / "out"
    res = run("solve", str(small), "--out", str(out), "--workers", "1", "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    for name in ("result.json", "trajectory.csv", "fig3_points.png", "fig4_history.png",
                 "fig5_path.png", "fig6_tool_speed.png", "fig7_torques.png"):
        assert (out / name).exists(), name
    # the JSON matches the library: same search, same seed
    pf = load_problem(small)
    lib = toptour.search(pf.problem, method="ga", seed=3, n_grid=42, workers=1, pop_size=12,
                         max_gen=25)
    assert summary["order"] == lib.order and summary["status"] == lib.status
    assert summary["duration"] == pytest.approx(lib.duration, rel=1e-12)
    # the trajectory file is the best order's motion at 1 kHz, ending at T
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].startswith("t,s,q1,q2,qd1,qd2,qdd1,qdd2,tau1,tau2,tool_speed")
    t = np.array([float(line.split(",")[0]) for line in lines[1:]])
    assert t[0] == 0.0 and t[-1] == pytest.approx(lib.duration, abs=1e-7)
    np.testing.assert_allclose(np.diff(t[:-1]), 0.001, atol=1e-8)
    tau = np.array([[float(x) for x in line.split(",")[8:10]] for line in lines[1:]])
    assert np.abs(tau).max() <= 140.0 * 1.005
    # plot re-draws the figures from result.json alone
    again = run("plot", str(out / "result.json"), "--out", str(tmp_path / "replot"))
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "replot" / "fig7_torques.png").read_bytes()[:4] == b"\x89PNG"


def test_solve_exact_is_proven(small, tmp_path):
    res = run("solve", str(small), "--method", "exact", "--out", str(tmp_path), "--workers",
              "1", "--no-figures")
    assert res.returncode == 0, res.stderr
    assert "proven optimal" in res.stdout


def rows(store):
    try:
        db = sqlite3.connect(store, timeout=5)
        out = [k for (k,) in db.execute("SELECT order_key FROM results")]
        db.close()
        return out
    except sqlite3.Error:
        return []


def test_solve_killed_then_resumed_from_store(small, tmp_path):
    store = tmp_path / "s.sqlite"
    args = [sys.executable, "-m", "toptour.cli", "solve", str(small), "--out",
            str(tmp_path / "a"), "--workers", "1", "--store", str(store), "--quiet",
            "--no-figures"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 120
    while len(rows(store)) < 30 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = len(rows(store))
    assert partial >= 30
    resumed = run("solve", str(small), "--out", str(tmp_path / "b"), "--workers", "1",
                  "--store", str(store), "--json", "--no-figures")
    assert resumed.returncode == 0, resumed.stderr
    keys = rows(store)
    assert len(keys) == len(set(keys)), "an evaluation was stored twice"
    clean = run("solve", str(small), "--out", str(tmp_path / "c"), "--workers", "1",
                "--store", str(tmp_path / "clean.sqlite"), "--json", "--no-figures")
    a, b = json.loads(resumed.stdout), json.loads(clean.stdout)
    assert a["order"] == b["order"] and a["duration"] == b["duration"]
    assert len(keys) == len(rows(tmp_path / "clean.sqlite")) == b["n_distinct"]
    assert a["n_distinct"] <= b["n_distinct"] - partial  # the stored ones were not re-solved


def test_solve_bad_option_is_exit_2(small, tmp_path):
    small.write_text(SMALL.replace("max_gen = 25", "max_gen = 25\nwings = 2"))
    res = run("solve", str(small), "--out", str(tmp_path))
    assert res.returncode == 2 and "wings" in res.stderr and "Traceback" not in res.stderr


def test_solve_infeasible_problem_exit_1(small, tmp_path):
    small.write_text(SMALL.replace("torque = 140.0", "torque = 15.0"))
    res = run("solve", str(small), "--method", "exact", "--out", str(tmp_path), "--workers", "1")
    assert res.returncode == 1, res.stderr
    assert "no feasible order" in res.stdout
    assert json.loads((tmp_path / "result.json").read_text())["search"]["status"] == "infeasible"


def test_validate_quick(tmp_path):
    res = run("validate", "--quick", "--out", str(tmp_path), "--quiet")
    assert res.returncode == 0, res.stderr
    assert "## 1. Headline" in (tmp_path / "report.md").read_text()
