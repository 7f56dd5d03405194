"""The executor: workers that die with their parent, and scripts that need no main guard."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import toptour
from toptour.parallel import Executor


def children(pid: int) -> set[int]:
    """PIDs of every descendant of ``pid`` (from /proc)."""
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = (task / "children").read_text().split()
            except OSError:
                continue
            for k in map(int, kids):
                if k not in out:
                    out.add(k)
                    todo.append(k)
    return out


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie waiting for its (dead) parent's reaper counts as gone
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_workers_exit_when_the_parent_is_killed(tmp_path):
    script = tmp_path / "long.py"
    script.write_text(textwrap.dedent("""
        import toptour
        prob = toptour.paper_example()
        print("started", flush=True)
        toptour.search(prob, method="ga", workers=2, pop_size=40, max_gen=10000, progress=False)
    """))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout.readline().strip() == "started"
        deadline = time.time() + 60
        kids: set[int] = set()
        while time.time() < deadline and len(kids) < 2:
            time.sleep(0.5)
            kids = children(proc.pid)
        assert len(kids) >= 2, "the pool did not start"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.time() + 10
        while time.time() < deadline and any(alive(k) for k in kids):
            time.sleep(0.2)
        left = [k for k in kids if alive(k)]
        assert not left, f"processes still alive 10 s after kill -9 of their parent: {left}"
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_script_without_a_main_guard_runs_as_pasted(tmp_path):
    """The README's snippet pasted into a plain script: the workers must not re-run it."""
    script = tmp_path / "snippet.py"
    script.write_text(textwrap.dedent("""
        import toptour

        print("top level ran", flush=True)
        prob = toptour.paper_example()
        best = toptour.search(prob, method="ga", workers=2, pop_size=8, max_gen=3, n_grid=60,
                              progress=False)
        print(best.status, best.order)
    """))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("top level ran") == 1
    assert "feasible" in out.stdout


def square(state, x):
    return state * x * x


def test_map_and_stream_agree_with_serial():
    items = list(range(23))
    serial = Executor(3, workers=1).map(square, items)
    assert serial == [3 * x * x for x in items]
    with Executor(3, workers=2) as ex:
        assert ex.map(square, items) == serial
        streamed = dict(ex.stream(square, iter(items), max_pending=3))
    assert [streamed[i] for i in range(len(items))] == serial


def test_worker_count_is_bounded():
    with pytest.raises(toptour.ProblemError, match="workers: 10000 is more than"):
        Executor(None, workers=10000)
