import sqlite3

import pytest

from toptour import ProblemError
from toptour.io.store import ResultStore


def summary(T, status="optimal"):
    return {"status": status, "duration": T, "message": status, "method": "convex",
            "scheme": "hull", "n_grid": 50, "iterations": 12, "solve_time": 0.001}


def test_roundtrip_and_resume(tmp_path):
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as st:
        st.put("p1", [0, 1, 2], summary(1.5))
        st.put("p1", [2, 1, 0], summary(float("inf"), "infeasible"))
        st.put("p2", [0, 1, 2], summary(9.0))
        st.put("p1", [0, 1, 2], summary(7.0))  # a duplicate is ignored, not a second row
    with ResultStore(path) as st:
        got = st.get_many("p1", [[0, 1, 2], [2, 1, 0], [1, 0, 2]])
        assert set(got) == {"0,1,2", "2,1,0"}
        assert got["0,1,2"]["duration"] == 1.5
        assert got["2,1,0"]["duration"] == float("inf")
        assert got["2,1,0"]["status"] == "infeasible"
        assert st.count("p1") == 2 and st.count() == 3


def test_not_a_store(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_text("this is not sqlite")
    with pytest.raises(ProblemError, match="not a toptour result store"):
        ResultStore(junk)
    other = tmp_path / "other.sqlite"
    db = sqlite3.connect(other)
    db.execute("CREATE TABLE people (name TEXT)")
    db.commit()
    db.close()
    with pytest.raises(ProblemError, match="not a toptour result store"):
        ResultStore(other)
    with pytest.raises(ProblemError, match="directory"):
        ResultStore(tmp_path)


def test_truncated_store_is_reported(tmp_path):
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as st:
        for i in range(300):
            st.put("p", [i, i + 1], summary(float(i)))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])  # a partial copy of the file
    (tmp_path / "r.sqlite-wal").unlink(missing_ok=True)
    with pytest.raises(ProblemError, match="store"):
        with ResultStore(path) as st:
            st.get_many("p", [[i, i + 1] for i in range(300)])
