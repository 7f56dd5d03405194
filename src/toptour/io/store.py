"""A resumable result store: one SQLite file, one row per (problem, order).

Rows are keyed by a hash of the problem and inner settings (:meth:`ProblemFile.problem_key`)
and the order, written as they arrive (WAL journal, one commit per result), so a batch that is
interrupted -- Ctrl-C or ``kill -9`` -- loses at most the evaluations in flight, and a rerun
evaluates only what is missing. A file that is not a toptour store is refused with a clear
error; so is a damaged one.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import sqlite3
import time
from pathlib import Path

import numpy as np

from ..errors import ProblemError
from ..topp.result import STATUSES, USABLE

#: ``PRAGMA application_id`` of a toptour store ("topt")
APPLICATION_ID = 0x746F7074
SCHEMA_VERSION = 2

_COLUMNS = ("order_json", "status", "duration", "message", "method", "scheme", "n_grid",
            "iterations", "solve_time", "worst_limit_use", "created")


def problem_fingerprint(problem, inner) -> str:
    """A hash of everything that decides an order's inner result: the robot's own description
    (a URDF's content, not its file name), the joint points and configurations, every limit
    (as floats: ``140`` and ``140.0`` are one problem), the speeds, the path kind and the
    inner settings."""
    conf = None if problem.configurations is None else [c.tolist() for c in
                                                        problem.configurations]
    ks = problem.knot_speed
    blob = {"robot": problem.robot.describe(), "points": problem.points.tolist(),
            "configurations": conf, "limits": problem.limits.describe(),
            "boundary_speed": [float(v) for v in problem.boundary_speed],
            "knot_speed": None if ks is None else np.asarray(ks, float).ravel().tolist(),
            "path": problem.path, "inner": inner.describe()}
    text = json.dumps(blob, sort_keys=True, default=str).encode()
    return hashlib.sha256(text).hexdigest()[:32]


def order_key(order) -> str:
    """The store's key of an order: its 0-based indices joined by commas."""
    return ",".join(str(int(i)) for i in order)


def _guarded(method):
    """Turn SQLite's errors during use into a ProblemError naming the file."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except sqlite3.DatabaseError as exc:
            raise ProblemError(f"store: {self.path}: {exc} (damaged or not a toptour "
                               "store?)") from None

    return wrapper


class ResultStore:
    """SQLite store of inner results.

    Parameters
    ----------
    path : str or Path
        The database file; created if missing.
    """

    def __init__(self, path):
        self.path = Path(path)
        exists = self.path.exists() and self.path.stat().st_size > 0
        if self.path.exists() and self.path.is_dir():
            raise ProblemError(f"store: {self.path} is a directory, not a database file")
        try:
            self._db = sqlite3.connect(str(self.path), timeout=30.0)
        except sqlite3.Error as exc:
            raise ProblemError(f"store: cannot open {self.path}: {exc}") from None
        try:
            self._check_or_init(exists)
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise ProblemError(
                f"store: {self.path} is not a toptour result store ({exc})") from None

    def _check_or_init(self, exists: bool) -> None:
        db = self._db
        app = db.execute("PRAGMA application_id").fetchone()[0]
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if exists and (app != APPLICATION_ID or "results" not in tables):
            if app == 0 and not tables:
                pass  # an empty SQLite file: adopt it
            else:
                raise ProblemError(
                    f"store: {self.path} is not a toptour result store "
                    f"(application_id {app:#x}, tables {sorted(tables)})")
        if exists:
            ok = db.execute("PRAGMA quick_check").fetchone()[0]
            if ok != "ok":
                raise ProblemError(f"store: {self.path} is damaged: {ok}")
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=NORMAL")
        db.execute(f"PRAGMA application_id={APPLICATION_ID}")
        db.execute(
            "CREATE TABLE IF NOT EXISTS results ("
            " problem TEXT NOT NULL, order_key TEXT NOT NULL, order_json TEXT NOT NULL,"
            " status TEXT NOT NULL, duration REAL, message TEXT, method TEXT, scheme TEXT,"
            " n_grid INTEGER, iterations INTEGER, solve_time REAL, worst_limit_use REAL,"
            " created REAL,"
            " PRIMARY KEY (problem, order_key))")
        cols = {r[1] for r in db.execute("PRAGMA table_info(results)")}
        if "worst_limit_use" not in cols:  # a version-1 store: add the certificate's column
            db.execute("ALTER TABLE results ADD COLUMN worst_limit_use REAL")
        db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
        db.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)",
                   (str(SCHEMA_VERSION),))
        db.commit()

    # -- reading -----------------------------------------------------------------------------
    @_guarded
    def get_many(self, problem: str, orders) -> dict[str, dict]:
        """Stored rows for ``orders`` (those present), keyed by :func:`order_key`."""
        keys = [order_key(o) for o in orders]
        out: dict[str, dict] = {}
        for i in range(0, len(keys), 500):
            chunk = keys[i:i + 500]
            marks = ",".join("?" * len(chunk))
            for row in self._db.execute(
                    f"SELECT order_key, {', '.join(_COLUMNS)} FROM results "
                    f"WHERE problem = ? AND order_key IN ({marks})", [problem, *chunk]):
                out[row[0]] = self._row(row[1:])
        return out

    def get(self, problem: str, order) -> dict | None:
        return self.get_many(problem, [order]).get(order_key(order))

    @_guarded
    def count(self, problem: str | None = None) -> int:
        if problem is None:
            return self._db.execute("SELECT COUNT(*) FROM results").fetchone()[0]
        return self._db.execute("SELECT COUNT(*) FROM results WHERE problem = ?",
                                (problem,)).fetchone()[0]

    @_guarded
    def rows(self, problem: str) -> list[dict]:
        """Every stored row of a problem, in insertion order."""
        cur = self._db.execute(f"SELECT {', '.join(_COLUMNS)} FROM results WHERE problem = ? "
                               "ORDER BY rowid", (problem,))
        return [self._row(r) for r in cur]

    def _row(self, values) -> dict:
        """A stored row, checked: a tampered or damaged row is refused, never trusted."""
        row = dict(zip(_COLUMNS, values, strict=True))
        try:
            row["order"] = json.loads(row.pop("order_json"))
            ok = isinstance(row["order"], list) and all(
                isinstance(i, int) and not isinstance(i, bool) for i in row["order"])
        except (TypeError, ValueError):
            ok = False
        dur = row["duration"]
        if dur is None:
            row["duration"] = dur = float("inf")
        if not ok or row["status"] not in STATUSES or isinstance(dur, (str, bytes)) or not (
                isinstance(dur, (int, float)) and dur > 0):
            raise ProblemError(
                f"store: {self.path}: a damaged row (status {row.get('status')!r}, duration "
                f"{dur!r}, order {values[0]!r}); delete the store or this row to go on")
        if row["status"] in USABLE and not math.isfinite(dur):
            raise ProblemError(f"store: {self.path}: a damaged row (status {row['status']!r} "
                               f"with no duration)")
        return row

    # -- writing -----------------------------------------------------------------------------
    @_guarded
    def put(self, problem: str, order, summary: dict) -> None:
        """Store one result (a :meth:`Parameterization.summary` dict) and commit it."""
        dur = summary.get("duration")
        dur = None if dur is None or dur == float("inf") else float(dur)
        self._db.execute(
            "INSERT OR IGNORE INTO results (problem, order_key, order_json, status, duration,"
            " message, method, scheme, n_grid, iterations, solve_time, worst_limit_use, created)"
            " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (problem, order_key(order), json.dumps([int(i) for i in order]), summary["status"],
             dur, summary.get("message", ""), summary.get("method"), summary.get("scheme"),
             summary.get("n_grid"), summary.get("iterations"), summary.get("solve_time"),
             summary.get("worst_limit_use"), time.time()))
        self._db.commit()

    def close(self) -> None:
        self._db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class StoreCache:
    """A search's evaluation cache backed by a :class:`ResultStore` (a mapping).

    Keys are the search's tour keys (tuples of ints), values ``(T, status, message)``; every
    new value is committed at once, so a search killed part way loses nothing it finished.

    Parameters
    ----------
    store : ResultStore
    problem : str
        The problem key (use a key distinct from batch evaluations' if the settings differ).
    """

    def __init__(self, store: ResultStore, problem: str):
        self.store = store
        self.problem = problem
        self._mem = {tuple(r["order"]): (float(r["duration"]), r["status"], r["message"] or "")
                     for r in store.rows(problem)}
        self.loaded = len(self._mem)

    def __contains__(self, key) -> bool:
        return tuple(key) in self._mem

    def __getitem__(self, key):
        return self._mem[tuple(key)]

    def get(self, key, default=None):
        return self._mem.get(tuple(key), default)

    def __setitem__(self, key, value) -> None:
        key = tuple(int(i) for i in key)
        if key in self._mem:
            return
        duration, status, message = value
        self._mem[key] = (float(duration), status, message)
        self.store.put(self.problem, key, {"status": status, "duration": float(duration),
                                           "message": message})

    def __len__(self) -> int:
        return len(self._mem)
