import sqlite3

import pytest
from conftest import DATA_DIR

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


@pytest.mark.parametrize("column, value", [("duration", "abc"), ("duration", -5.0),
                                           ("status", "great"), ("order_json", "not json")])
def test_tampered_rows_are_refused(tmp_path, column, value):
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as st:
        st.put("p", [0, 1, 2], summary(1.5))
    db = sqlite3.connect(path)
    db.execute(f"UPDATE results SET {column} = ?", (value,))
    db.commit()
    db.close()
    with ResultStore(path) as st, pytest.raises(ProblemError, match="damaged row"):
        st.get_many("p", [[0, 1, 2]])


def test_store_key_follows_the_urdf_content_not_its_name(tmp_path):
    """Editing the URDF a problem file names (a heavier link) must not reuse old rows."""
    pytest.importorskip("pinocchio")

    from toptour.io.problem_file import load_problem

    urdf = tmp_path / "arm.urdf"
    text = (DATA_DIR / "planar_2r.urdf").read_text()
    urdf.write_text(text)
    problem = tmp_path / "p.toml"
    problem.write_text('[robot]\ntype = "urdf"\nfile = "arm.urdf"\ntool_frame = "tool"\n'
                       '[points]\nspace = "joint"\njoints = [[0.1, 1.0], [0.6, 1.4], '
                       '[1.1, 0.9]]\n[limits]\ntorque = 140\n')
    before = load_problem(problem)
    heavier = text.replace('<mass value="2.5"/>', '<mass value="7.5"/>')
    assert heavier != text, "the test URDF's second link weighs 2.5 kg"
    urdf.write_text(heavier)
    after = load_problem(problem)
    assert after.problem_key() != before.problem_key()
    T0 = before.problem.evaluate([0, 1, 2], n_grid=30).duration
    T1 = after.problem.evaluate([0, 1, 2], n_grid=30).duration
    assert T1 != pytest.approx(T0, rel=1e-6)  # the edit matters, so stale rows would be wrong
    # a number written 140 or 140.0 is one problem
    problem.write_text(problem.read_text().replace("torque = 140", "torque = 140.0"))
    assert load_problem(problem).problem_key() == after.problem_key()
