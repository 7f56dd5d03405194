"""The validation suite: convex (every scheme), the paper's RBF method and toppra, side by side.

``run(quick=False, out_dir="validation")`` writes ``report.md``, ``results.json`` and
``figures/*.png``. Sections:

1. T, worst limit use on dense resampling, and wall-clock time per solve for every method on the
   paper example's identity order, random orders and the best order known, for both robot
   variants, both IK branches, with and without the paper's 2 m/s knot speeds (toppra only
   without knot speeds: it imposes the boundary speeds only);
2. the RBF delta x eps sweep, and what eps with w >= 0 does to the acceleration from rest;
3. convergence in N with a Richardson-extrapolated limit;
4. SLSQP (the analogue of the paper's fmincon) against CVXPY on the same RBF program;
5. the paper's numbers (1.3316 s, 6.087 m) under every plausible reading, on the best order
   found for each;
6. the paper's Fig. 3-7 equivalents for the best order known.

Every number in the report is computed by this run; the text around the tables states what the
numbers show, with the numbers filled in by the code.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

import toptour
from toptour._util import plain
from toptour.io import plot

from .cases import (
    FULL,
    QUICK,
    _problem,
    run_convergence,
    run_methods,
    run_readings,
    run_slsqp,
    run_startup,
    summarize,
)
from .figures import fig_convergence, fig_rbf_sweep, fig_startup
from .report import write_report


def run(quick: bool = False, out_dir="validation", seed: int = 2024, log=print) -> Path:
    """Run the suite and write ``report.md``, ``results.json`` and ``figures/`` to ``out_dir``."""
    setting = QUICK if quick else FULL
    out = Path(out_dir)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    n = toptour.paper_example().n_points
    orders = [list(map(int, rng.permutation(n))) for _ in range(setting.n_random)]
    log(f"[validation:{setting.name}] paper readings and best orders")
    readings = run_readings(setting, np.random.default_rng(seed + 1), log)
    best_orders = {(r["model"], r["elbow"], r["knot_speed"]): r["order"] for r in readings
                   if r["path"] == "hermite" and r["gravity"] and r["order"]}
    log(f"[validation:{setting.name}] methods")
    records = run_methods(setting, orders, best_orders, log)
    summary = summarize(records)
    log(f"[validation:{setting.name}] RBF start from rest")
    start = run_startup(setting)
    log(f"[validation:{setting.name}] convergence")
    conv = run_convergence(setting, log)
    log(f"[validation:{setting.name}] SLSQP")
    slsqp = run_slsqp(setting, log)
    figs = {"sweep": fig_rbf_sweep(summary, setting, figdir / "rbf_sweep.png"),
            "startup": fig_startup(start, figdir / "rbf_startup.png"),
            "convergence": fig_convergence(conv, figdir / "convergence.png")}
    # the paper's figures: its stated setting if any order is feasible there, else rest to rest
    pick = [r for r in readings if r["order"] and r["gravity"] and r["path"] == "hermite"]
    pick.sort(key=lambda r: (r["knot_speed"] is None, r["model"] != "textbook",
                             r["elbow"] != 1, r["T_convex"]))
    best = pick[0] if pick else None
    if best:
        prob = _problem(best["model"], best["elbow"], best["knot_speed"])
        res = prob.evaluate(best["order"], n_grid=setting.n_grid)
        res_rbf = prob.evaluate(best["order"], method="rbf", n_grid=setting.n_grid)
        # Fig. 4 is the paper's GA history: run it (seeded) on the same problem
        full = setting.name == "full"
        ga = toptour.search(prob, method="ga", seed=seed, n_grid=setting.n_grid,
                            pop_size=40 if full else 8, max_gen=100 if full else 4,
                            progress=False)
        gens = [h["generation"] for h in ga.history if h.get("best", math.inf) <= ga.duration
                * (1 + 1e-9)]
        best["ga"] = {"duration": ga.duration, "order": ga.order, "seed": seed,
                      "pop_size": 40 if full else 8, "max_gen": 100 if full else 4,
                      "first_generation_at_best": gens[0] if gens else None,
                      "n_distinct": ga.n_distinct, "wall_time": ga.wall_time}
        paths = plot.save_paper_figures(prob, best["order"], res, figdir, history=ga.history)
        for p in paths:
            figs[p.stem.split("_")[0]] = p
        if res_rbf.success:
            fig = plot.plot_tool_speed(res, label="convex/hull")
            plot.plot_tool_speed(res_rbf, ax=fig.axes[0], label="rbf (default delta, eps)")
            fig.axes[0].set_title(f"Tool speed: convex T = {res.duration:.4f} s, RBF T = "
                                  f"{res_rbf.duration:.4f} s")
            fig.savefig(figdir / "fig6_tool_speed.png")
            fig = plot.plot_torques(res_rbf)
            fig.axes[0].set_title("Joint torques, RBF profile (dashed: limits)")
            fig.savefig(figdir / "fig7_torques_rbf.png")
            figs["fig7_rbf"] = figdir / "fig7_torques_rbf.png"
    elapsed = time.perf_counter() - t0
    report = write_report(out, setting, records, summary, conv, slsqp, readings, start, figs,
                          best, elapsed)
    results = {"setting": asdict(setting), "seed": seed, "elapsed_s": elapsed,
               "summary": summary, "records": records,
               "convergence": {"ns": conv["ns"], "table": conv["table"],
                               "limits": conv["limits"]},
               "slsqp": slsqp,
               "readings": [{k: v for k, v in r.items() if k != "history"} for r in readings],
               "best": None if best is None else {k: v for k, v in best.items()
                                                 if k != "history"}}
    (out / "results.json").write_text(json.dumps(plain(results), separators=(",", ":")))
    log(f"[validation:{setting.name}] done in {elapsed:.0f} s")
    return report
