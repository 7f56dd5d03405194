"""The validation command, end to end on its reduced setting (the full setting is not a test)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import toptour
from toptour import plot

ROOT = Path(__file__).resolve().parents[1]


def test_validation_quick_end_to_end(tmp_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT / "src"), str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    done = subprocess.run([sys.executable, "-m", "validation", "--quick", "--out", str(tmp_path)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    report = (tmp_path / "report.md").read_text()
    for section in ("## 1. Headline", "## 2. The RBF method", "## 3. Convergence",
                    "## 4. SLSQP", "## 5. The paper's numbers", "## 6. The paper's Fig. 3-7"):
        assert section in report
    # every figure the report links exists and is a PNG
    links = [line.split("](")[1].rstrip(")") for line in report.splitlines()
             if line.startswith("![")]
    assert len(links) >= 6
    for link in links:
        data = (tmp_path / link).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
    res = json.loads((tmp_path / "results.json").read_text())
    summary = res["summary"]
    for key in ("convex/hull", "toppra/interpolation"):
        assert key in summary
    assert any(k.startswith("rbf") for k in summary)
    # the numbers in the report come from the records: the reference ratio is 1 by definition
    assert summary["convex/hull"]["ratio_median"] == 1.0
    # recompute one record independently: convex/hull on the identity order of the first variant
    rec = next(r for r in res["records"] if r["method"] == "convex/hull"
               and r["order_label"] == "identity" and r["knot_speed"] is None)
    prob = toptour.paper_example(model=rec["model"], elbow=rec["elbow"])
    again = prob.evaluate(rec["order"], n_grid=res["setting"]["n_grid"])
    assert abs(again.duration - rec["T"]) <= 1e-6 * rec["T"]


def test_plot_functions_return_figures(paper):
    order = list(range(11))
    r = paper.evaluate(order, n_grid=60)
    for fig in (plot.plot_points_and_path(paper), plot.plot_points_and_path(paper, order, r),
                plot.plot_tool_speed(r, dt=0.01), plot.plot_torques(r, dt=0.01),
                plot.plot_history([{"generation": g, "evaluations": 40 * g, "best": b}
                                   for g, b in enumerate([4.0, 3.5, 3.5, 3.2])])):
        assert fig.axes, fig
    # the torque figure draws the limits: horizontal lines at -140 and +140
    ax = plot.plot_torques(r, dt=0.01).axes[0]
    levels = {round(float(np.mean(line.get_ydata())), 6) for line in ax.get_lines()
              if np.ptp(line.get_ydata()) == 0 and len(line.get_ydata()) == 2}
    assert {-140.0, 140.0} <= levels
