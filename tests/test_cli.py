"""The command line, end to end through a subprocess."""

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

PAPER = "examples/paper.toml"
#: the example's own path (the file optimises the shape; these tests are about batches)
PLAIN = ("--shape", "none")


def run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "toptour.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def orders_csv(tmp_path_factory):
    rng = np.random.default_rng(3)
    orders = [list(range(11))] + [rng.permutation(11).tolist() for _ in range(5)]
    path = tmp_path_factory.mktemp("orders") / "orders.csv"
    path.write_text("\n".join(",".join(map(str, o)) for o in orders) + "\n")
    return path, orders


def test_evaluate_json_matches_library(orders_csv, tmp_path):
    path, orders = orders_csv
    res = run("evaluate", PAPER, *PLAIN, "--orders", str(path), "--n-grid", "60", "--workers", "2",
              "--json", "--out", str(tmp_path / "out.csv"))
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)
    assert [r["order"] for r in rows] == orders
    prob = toptour.paper_example()
    for r in rows[:3]:
        lib = prob.evaluate(r["order"], n_grid=60)
        assert r["status"] == lib.status
        assert r["duration"] == pytest.approx(lib.duration, rel=1e-7)
    csv_lines = (tmp_path / "out.csv").read_text().splitlines()
    assert len(csv_lines) == len(orders) + 1 and csv_lines[0].startswith("order,status")


def test_orders_json_file_and_store_resume(orders_csv, tmp_path):
    """A rerun takes every order from the store, with the stored values; a damaged row is
    refused, not trusted."""
    _, orders = orders_csv
    jpath = tmp_path / "orders.json"
    jpath.write_text(json.dumps(orders[:3]))
    store = tmp_path / "r.sqlite"
    args = ("evaluate", PAPER, *PLAIN, "--orders", str(jpath), "--n-grid", "50", "--workers", "1",
            "--store", str(store))
    first = run(*args, "--json")
    assert first.returncode == 0, first.stderr
    again = run(*args, "--json")
    assert again.returncode == 0
    assert json.loads(again.stdout) == json.loads(first.stdout)
    fresh = run(*args[:-2], "--json")  # no store: solved again, the same values
    for a, b in zip(json.loads(fresh.stdout), json.loads(first.stdout), strict=True):
        assert a["order"] == b["order"] and a["status"] == b["status"]
        assert a["duration"] == pytest.approx(b["duration"], rel=1e-9)
    text = run(*args)
    assert "3 from the store" in text.stdout
    db = sqlite3.connect(store)
    db.execute("UPDATE results SET duration = 'abc' WHERE rowid = 1")
    db.commit()
    db.close()
    damaged = run(*args)
    assert damaged.returncode == 2 and "damaged row" in damaged.stderr


def count_rows(store):
    if not store.exists():
        return 0
    try:
        db = sqlite3.connect(store, timeout=5)
        n = db.execute("SELECT COUNT(*) FROM results").fetchone()[0]
        db.close()
        return n
    except sqlite3.Error:
        return 0


def test_sigkill_then_resume(tmp_path):
    """kill -9 part way, rerun: exactly one row per order, same values as uninterrupted."""
    rng = np.random.default_rng(11)
    orders = [rng.permutation(11).tolist() for _ in range(40)]
    opath = tmp_path / "orders.csv"
    opath.write_text("\n".join(",".join(map(str, o)) for o in orders))
    store = tmp_path / "killed.sqlite"
    args = [sys.executable, "-m", "toptour.cli", "evaluate", PAPER, *PLAIN, "--orders", str(opath),
            "--n-grid", "50", "--workers", "1", "--store", str(store), "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 120
    while count_rows(store) < 5 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = count_rows(store)
    assert 0 < partial < len(orders), "the kill should land part way through the batch"
    res = run("evaluate", PAPER, *PLAIN, "--orders", str(opath), "--n-grid", "50", "--workers", "2",
              "--store", str(store), "--json")
    assert res.returncode == 0, res.stderr
    resumed = {tuple(r["order"]): r for r in json.loads(res.stdout)}
    db = sqlite3.connect(store)
    keys = [k for (k,) in db.execute("SELECT order_key FROM results")]
    db.close()
    assert len(keys) == len(set(keys)) == len(orders)
    clean = tmp_path / "clean.sqlite"
    ref = run("evaluate", PAPER, *PLAIN, "--orders", str(opath), "--n-grid", "50", "--workers", "2",
              "--store", str(clean), "--json")
    for r in json.loads(ref.stdout):
        got = resumed[tuple(r["order"])]
        assert got["status"] == r["status"]
        assert got["duration"] == pytest.approx(r["duration"], rel=1e-9)


BAD_FILES = {
    "unknown_key": "[robot]\ntype = 'planar_two_link'\ncolour = 'red'\n"
                   "[points]\nspace = 'cartesian'\npreset = 'paper'\n",
    "wrong_type": "[robot]\ntype = 'planar_two_link'\n[points]\nspace = 'cartesian'\n"
                  "preset = 'paper'\n[limits]\ntorque = 'big'\n",
    "missing": "[robot]\ntype = 'planar_two_link'\n",
    "malformed": "[robot\ntype = 1\n",
    "bad_shape": "[robot]\ntype = 'planar_two_link'\n[points]\nspace = 'joint'\n"
                 "joints = [[1.0, 2.0, 3.0], [0.0, 1.0, 2.0]]\n[limits]\ntorque = 100.0\n",
}


@pytest.mark.parametrize("kind", sorted(BAD_FILES))
def test_bad_problem_file_one_line_exit_2(kind, tmp_path, orders_csv):
    f = tmp_path / f"{kind}.toml"
    f.write_text(BAD_FILES[kind])
    res = run("evaluate", str(f), "--orders", str(orders_csv[0]))
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert str(f) in lines[0]


@pytest.mark.parametrize("content, match", [
    ("0,1,2\n", "expected 11 point indices"),
    ("0,1,2,3,4,5,6,7,8,9,9\n", "permutation"),
    ("a,b,c\n", "integers"),
])
def test_bad_orders_file(tmp_path, content, match):
    f = tmp_path / "o.csv"
    f.write_text(content)
    res = run("evaluate", PAPER, "--orders", str(f))
    assert res.returncode == 2 and match in res.stderr and "Traceback" not in res.stderr


def test_usage_error_is_exit_2():
    res = run("evaluate", PAPER)
    assert res.returncode == 2 and "--orders" in res.stderr


def test_dask_local_cluster_equals_local_run():
    distributed = pytest.importorskip("distributed")
    from toptour.tour.batch import evaluate_orders

    pf = load_problem(PAPER)
    inner = toptour.InnerSettings.create("convex", 50)
    rng = np.random.default_rng(5)
    orders = [rng.permutation(11).tolist() for _ in range(6)]
    local = dict(evaluate_orders(pf.problem, orders, inner, workers=1))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        remote = dict(evaluate_orders(pf.problem, orders, inner,
                                      scheduler=cluster.scheduler_address))
    assert set(remote) == set(local)
    for i in local:
        assert remote[i]["status"] == local[i]["status"]
        assert remote[i]["duration"] == pytest.approx(local[i]["duration"], rel=1e-9)
