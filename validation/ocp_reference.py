"""The free-path OCP reference bound against toptour's fixed-path times.

Run on demand (needs casadi; pinocchio for the six-axis arm)::

    python validation/ocp_reference.py [--quick] [--out DIR]

Writes ``ocp_reference.md``, ``ocp_reference.json`` and ``figures/ocp_*.png`` next to this file
(or in ``--out``). For each case: toptour's time on its Hermite path (uniform knots, N = 200),
on a chord-length Hermite path (knots proportional to the cumulative joint-space distance,
N = 200), and the free-path OCP (:func:`toptour.reference.free_path_bound`) refined from
M = 10 intervals per phase, each resolution warm-started from the previous one, with the
Richardson error estimate; also a cold start, and a comparison of the transcription schemes.
Every number in the report is computed here.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

import toptour
from toptour.model.path import HermitePath
from toptour.reference import free_path_bound, free_path_ocp
from toptour.topp.timing import TimingProblem

HERE = Path(__file__).resolve().parent
REST_ORDER = [1, 2, 6, 7, 0, 3, 5, 8, 10, 9, 4]
KNOT_ORDER = [4, 3, 5, 9, 10, 8, 0, 7, 1, 2, 6]
N_GRID = 200


def _floor(tr: dict) -> float:
    """The free-path floor of a case: the extrapolation at the observed order, else at the
    nominal order."""
    floor = tr["extrapolated_observed_order"]
    return floor if np.isfinite(floor) else tr["extrapolated"]


def chord_knots(points: np.ndarray) -> np.ndarray:
    """Knots proportional to the cumulative joint-space (Euclidean) distance, (n_c,)."""
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return d / d[-1]


def chord_time(prob, order) -> tuple[float, str]:
    pts = prob.points[order]
    timing = TimingProblem(path=HermitePath(pts, knots=chord_knots(pts)), robot=prob.robot,
                           limits=prob.limits, boundary_speed=prob.boundary_speed,
                           knot_speed=prob.knot_speed)
    res = toptour.solve(timing, n_grid=N_GRID)
    return (res.duration if res.success else float("inf")), res.status


def shaped(prob, order, budget: float | None) -> dict:
    """The optimised shape (toptour.optimize_shape, default family) within ``budget`` seconds,
    or converged (``None``: its default of at most 200 steps)."""
    t0 = time.perf_counter()
    opts = {} if budget is None else {"time_limit": budget}
    r = prob.evaluate(order, n_grid=N_GRID, shape="optimize", shape_options=opts)
    rep = r.extra.get("shape", {})
    return {"duration": r.duration if r.success else None, "status": str(r.status),
            "wall_time": time.perf_counter() - t0, "budget": budget,
            "worst_limit_use": r.limit_ratios()["worst"] if r.success else None,
            "iterations": rep.get("iterations"), "message": rep.get("message")}


def run_case(name, prob, order, resolutions, jit, log, budget: float = 2.0) -> dict:
    log(f"[{name}] order {list(order)}")
    t0 = time.perf_counter()
    hermite = prob.evaluate(order, n_grid=N_GRID)
    t_h = time.perf_counter() - t0
    T_chord, chord_status = chord_time(prob, order)
    log(f"  hermite {hermite.duration:.6f} s ({hermite.status}), chord {T_chord:.6f} s")
    shape_budget, shape_conv = shaped(prob, order, budget), shaped(prob, order, None)
    log(f"  shape {shape_budget['duration']} s in {shape_budget['wall_time']:.1f} s, "
        f"converged {shape_conv['duration']} s")
    bound = free_path_bound(prob, order, resolutions, jit=jit)
    finest = bound["results"][-1]
    ratios = finest.limit_ratios(17) if finest.success else {}
    # the brief's two resolutions: the two finest of the chain
    M1, M2 = bound["resolutions"][-2:]
    T1, T2 = bound["durations"][-2:]
    p_obs = bound["observed_order"]
    extra_obs = (T2 - (T1 - T2) / (2**p_obs - 1)) if np.isfinite(p_obs) and p_obs > 0 \
        else float("nan")
    speeds = finest.tool_speed_at_knots() if finest.success else np.full(len(order), np.nan)
    target = prob.timing(order).knot_speed
    knot_err = (float(np.max(np.abs(speeds[1:-1] - target))) if target is not None
                else None)
    # cold start at the second resolution of the chain, directly (no refinement)
    M_cold = bound["resolutions"][1]
    cold = free_path_ocp(prob, order, M_cold, warm_start="linear", jit=jit)
    warm_direct = free_path_ocp(prob, order, M_cold, warm_start=hermite, jit=jit)
    # the whole refinement chain from the cold start
    cold_chain = free_path_bound(prob, order, resolutions, warm_start="linear", jit=jit)
    log(f"  ocp {bound['durations']} ({bound['status']}), observed order {p_obs:.3f}; "
        f"cold chain {cold_chain['durations']}")
    out = {
        "name": name, "order": [int(i) for i in order],
        "hermite": {"duration": hermite.duration, "status": hermite.status,
                    "solve_time": t_h},
        "chord": {"duration": T_chord, "status": chord_status},
        "shape": shape_budget, "shape_converged": shape_conv,
        "ocp": {k: v for k, v in bound.items() if k != "results"},
        "ocp_finest": {"M": M2, "duration": T2, "limit_ratios": ratios,
                       "knot_speed_max_error": knot_err,
                       "knot_times": finest.knot_times.tolist(),
                       "n_variables": finest.extra["n_variables"],
                       "n_constraints": finest.extra["n_constraints"]},
        "two_resolutions": {"M": [M1, M2], "T": [T1, T2], "difference": T1 - T2,
                            "error_estimate": bound["error_estimate"],
                            "extrapolated": bound["extrapolated"],
                            "extrapolated_observed_order": extra_obs},
        "cold_start": {"M": M_cold, "duration": cold.duration if cold.success else None,
                       "status": cold.status, "iterations": cold.iterations,
                       "solve_time": cold.solve_time},
        "direct_warm_start": {"M": M_cold,
                              "duration": warm_direct.duration if warm_direct.success
                              else None,
                              "status": warm_direct.status,
                              "iterations": warm_direct.iterations,
                              "solve_time": warm_direct.solve_time},
        "cold_chain": {k: v for k, v in cold_chain.items() if k != "results"},
        "jit": jit,
    }
    out["_results"] = bound["results"]
    out["_hermite"] = hermite
    return out


def scheme_comparison(name, prob, order, resolutions, jit, log) -> list[dict]:
    rows = []
    for scheme, n_check in (("constant", 2), ("constant", 3), ("linear", 3)):
        ws = "hermite"
        for M in resolutions:
            r = free_path_ocp(prob, order, M, scheme=scheme, n_check=n_check, warm_start=ws,
                              jit=jit)
            lr = r.limit_ratios(17) if r.success else {}
            rows.append({"case": name, "scheme": scheme, "n_check": n_check, "M": M,
                         "status": r.status, "duration": r.duration,
                         "iterations": r.iterations, "solve_time": r.solve_time,
                         "limit_ratios": lr})
            log(f"  [{name}] {scheme}/{n_check} M={M}: {r.duration:.6f} ({r.status}), "
                f"{r.iterations} it, worst {lr.get('worst', float('nan')):.4f}")
            if r.success:
                ws = r
    return rows


# -- figures ------------------------------------------------------------------------------------
def figure_paper(case, prob, path: Path) -> None:
    from matplotlib.figure import Figure

    res = case["_results"][-1]
    her = case["_hermite"]
    fig = Figure(figsize=(11, 5.0), dpi=100, layout="constrained")
    ax_p, ax_t = fig.subplots(1, 2, width_ratios=[1, 1.4])
    th = np.linspace(0.0, her.duration, 1500)
    tr_h = her.sample_at(th)
    p_h = prob.robot.forward_kinematics(tr_h.q)
    to = np.linspace(0.0, res.duration, 1500)
    tr_o = res.sample_at(to)
    p_o = prob.robot.forward_kinematics(tr_o.q)
    ax_p.plot(p_h[:, 0], p_h[:, 1], color="C0", label=f"Hermite path, T = {her.duration:.4f} s")
    ax_p.plot(p_o[:, 0], p_o[:, 1], color="C3",
              label=f"free-path OCP (M = {res.n_per_phase}), T = {res.duration:.4f} s")
    task = prob.task_points
    ax_p.scatter(task[:, 0], task[:, 1], color="k", zorder=3, s=18)
    for pos, i in enumerate(case["order"]):
        ax_p.annotate(f"{pos}", task[i], textcoords="offset points", xytext=(4, 4),
                      fontsize=8)
    ax_p.set_aspect("equal")
    ax_p.set_xlabel("x (m)")
    ax_p.set_ylabel("y (m)")
    ax_p.set_title("tool paths (labels: position in the order)")
    ax_p.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    for j, ls in ((0, "-"), (1, "--")):
        ax_t.plot(th, tr_h.tau[:, j], color="C0", ls=ls, lw=1, label=f"Hermite, joint {j + 1}")
        ax_t.plot(to, tr_o.tau[:, j], color="C3", ls=ls, lw=1, label=f"OCP, joint {j + 1}")
    lo, hi = prob.limits.torque
    for v in (lo[0], hi[0]):
        ax_t.axhline(v, color="0.5", lw=0.8)
    for tk in res.knot_times:
        ax_t.axvline(tk, color="C3", lw=0.4, alpha=0.5)
    ax_t.set_xlabel("t (s)")
    ax_t.set_ylabel("torque (N·m)")
    ax_t.set_title("joint torques (OCP knot times marked)")
    ax_t.legend(fontsize=8, ncols=4, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    fig.savefig(path)


def figure_convergence(cases, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4.2), dpi=100, layout="constrained")
    ax = fig.subplots()
    for i, c in enumerate(cases):
        M = np.array(c["ocp"]["resolutions"], dtype=float)
        T = np.array(c["ocp"]["durations"])
        tr = c["two_resolutions"]
        ref = _floor(tr)
        ax.loglog(M, np.abs(T - ref), "o-", color=f"C{i}",
                  label=f"{c['name']} (p = {c['ocp']['observed_order']:.2f})")
    ax.set_xlabel("intervals per phase M")
    ax.set_ylabel("T(M) - T extrapolated with the observed order p (s)")
    ax.set_title("OCP discretization error (constant qdd, 3 check points)")
    ax.legend(fontsize=8)
    fig.savefig(path)


# -- report ---------------------------------------------------------------------------------
def _f(x, nd=4):
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    return f"{x:.{nd}f}"


def _t(d):
    """A toptour time, or its status when there is none."""
    T = d["duration"]
    return _f(T) if T is not None and np.isfinite(T) else d["status"]


def write_report(out_dir: Path, cases, schemes, meta) -> Path:
    lines = ["# Free-path OCP reference bound", "",
             f"Produced by `{meta['command']}` ({meta['date']}, casadi {meta['casadi']}, "
             f"{meta['wall_time']:.0f} s wall on {meta['cpus']} CPUs; wall times vary with "
             "the machine's load). Every number below is computed by that script.",
             "",
             "T: traversal time (s). Hermite: toptour on its path (uniform knots), N = 200; "
             "chord: the Hermite path on chord-length knots (proportional to cumulative "
             "joint-space distance), N = 200; OCP: the free-path minimum-time problem through "
             "the same points in the same order under the same limits "
             "(`toptour.reference.free_path_bound`, constant qdd per interval, torque and tool "
             "speed at 3 points per interval, IPOPT), refined M = "
             f"{meta['resolutions_paper']} (paper) / {meta['resolutions_six']} (six-axis) "
             "intervals per phase, each warm-started from the previous one, the first from "
             "toptour's Hermite solution. The error estimate is the first-order Richardson "
             "estimate (T(M) - T(2M)) of the finer T; 'extrap.' is 2 T(2M) - T(M), 'extrap. p' "
             "uses the order p observed on the three finest resolutions.", "",
             "## The optimised shape against the floor", "",
             "shape: `prob.evaluate(order, shape='optimize')` (`toptour.optimize_shape`, the "
             "default family: knots, tangent vectors and a degree-5 bubble per piece), within "
             "the time budget given (s, wall) and converged (at most 200 steps); floor: the "
             "OCP extrapolated with the observed order. The issue's targets: shape <= 1.02 x "
             "floor rest to rest, <= 1.03 x with the 2 m/s knot speeds; 2 s (2-DOF) and 20 s "
             "(six-axis) per order.", "",
             "| case | T Hermite | T chord | T shape (budget) | budget s / wall s | "
             "T shape (converged) | wall s | floor | shape / floor (budget) | "
             "shape / floor (converged) | worst limit use |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in cases:
        tr = c["two_resolutions"]
        floor = _floor(tr)
        sb, sc = c["shape"], c["shape_converged"]
        lines.append(
            f"| {c['name']} | {_t(c['hermite'])} | {_t(c['chord'])} | {_t(sb)} | "
            f"{_f(sb['budget'], 0)} / {_f(sb['wall_time'], 1)} | {_t(sc)} | "
            f"{_f(sc['wall_time'], 1)} | {_f(floor)} | "
            f"{_f(sb['duration'] / floor if sb['duration'] else None, 3)} | "
            f"{_f(sc['duration'] / floor if sc['duration'] else None, 3)} | "
            f"{_f(sc['worst_limit_use'], 4)} |")
    lines += ["", "## The free-path bound", "",
              "| case | T Hermite | T chord | M, 2M | T OCP(M) | T OCP(2M) | error est. | "
             "extrap. | p | extrap. p | Hermite / floor | IPOPT it. | solve s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in cases:
        tr = c["two_resolutions"]
        floor = _floor(tr)
        its = "/".join(str(i) for i in c["ocp"]["iterations"])
        st = "/".join(f"{s:.1f}" for s in c["ocp"]["solve_time"])
        lines.append(
            f"| {c['name']} | {_t(c['hermite'])} | {_t(c['chord'])} | "
            f"{tr['M'][0]}, {tr['M'][1]} | {_f(tr['T'][0])} | {_f(tr['T'][1])} | "
            f"{_f(tr['error_estimate'])} | {_f(tr['extrapolated'])} | "
            f"{_f(c['ocp']['observed_order'], 2)} | {_f(tr['extrapolated_observed_order'])} | "
            f"{_f(c['hermite']['duration'] / floor, 3)} | {its} | {st} |")
    lines += ["", "IPOPT iterations and solve times are per resolution of the chain "
              f"(M = {meta['resolutions_paper']} / {meta['resolutions_six']}); build times "
              "(symbolic derivatives, warm start" + (", C compilation once per robot" if
                                                      meta["jit_six"] else "") + ") in the "
              "JSON.", "", "## Every resolution", "",
              "| case | M | T OCP | status | iterations | solve s | build s |",
              "|---|---|---|---|---|---|---|"]
    for c in cases:
        o = c["ocp"]
        for M, T, s, it, st, bt in zip(o["resolutions"], o["durations"], o["status"],
                                       o["iterations"], o["solve_time"], o["build_time"],
                                       strict=True):
            lines.append(f"| {c['name']} | {M} | {_f(T, 6)} | {s} | {it} | {st:.2f} | "
                         f"{bt:.2f} |")
    lines += ["", "## Checks of the finest OCP solution", "",
              "Worst use of each limit on a dense resampling (17 points per interval) of the "
              "exact trajectory, torque from the robot's numeric inverse dynamics (1 = at the "
              "limit); prescribed knot speed error (m/s).", "",
              "| case | M | torque | joint speed | tool speed | knot speed error |",
              "|---|---|---|---|---|---|"]
    for c in cases:
        r = c["ocp_finest"]["limit_ratios"]
        lines.append(f"| {c['name']} | {c['ocp_finest']['M']} | {_f(r.get('torque'), 5)} | "
                     f"{_f(r.get('velocity'), 5)} | {_f(r.get('tool_speed'), 5)} | "
                     f"{_f(c['ocp_finest']['knot_speed_max_error'], 9)} |")
    lines += ["", "## Does IPOPT need the warm start?", "",
              "The second resolution of each chain solved directly (no refinement) from a cold "
              "start (straight joint segments at 1 rad/s, qdd = 0) and from toptour's Hermite "
              "solution, against the refined chain; and the whole chain refined from the cold "
              "start.", "",
              "| case | M | chain T | cold T | cold status | cold it. | Hermite-start T | "
              "Hermite-start status | it. | cold chain T (finest) | chain T (finest) |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in cases:
        cs, wd = c["cold_start"], c["direct_warm_start"]
        chain_T = c["ocp"]["durations"][1]
        lines.append(f"| {c['name']} | {cs['M']} | {_f(chain_T, 6)} | {_f(cs['duration'], 6)} "
                     f"| {cs['status']} | {cs['iterations']} | {_f(wd['duration'], 6)} | "
                     f"{wd['status']} | {wd['iterations']} | "
                     f"{_f(c['cold_chain']['duration'], 6)} | {_f(c['ocp']['duration'], 6)} |")
    lines += ["", "## Transcription schemes", "",
              "Each scheme refined over M from toptour's Hermite solution; worst limit use on "
              "the dense resampling.", "",
              "| case | scheme | check points | M | T | status | iterations | solve s | "
              "worst limit use |", "|---|---|---|---|---|---|---|---|---|"]
    for r in schemes:
        lines.append(f"| {r['case']} | {r['scheme']} | {r['n_check']} | {r['M']} | "
                     f"{_f(r['duration'], 6)} | {r['status']} | {r['iterations']} | "
                     f"{r['solve_time']:.2f} | {_f(r['limit_ratios'].get('worst'), 5)} |")
    lines += ["", "Figures: `figures/ocp_paper_rest.png`, `figures/ocp_paper_knot.png` (tool "
              "paths, Hermite against OCP, and torques against time), "
              "`figures/ocp_convergence.png`.", ""]
    path = out_dir / "ocp_reference.md"
    path.write_text("\n".join(lines))
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="paper example only, M = 10, 20")
    ap.add_argument("--out", type=Path, default=HERE)
    args = ap.parse_args(argv)
    import casadi

    t_start = time.perf_counter()
    log = print
    out_dir = args.out
    (out_dir / "figures").mkdir(parents=True, exist_ok=True)
    res_paper = (10, 20) if args.quick else (10, 20, 40, 80)
    res_six = (10, 20, 40)
    jit_six = shutil.which("gcc") is not None or shutil.which("cc") is not None
    paper_rest = toptour.paper_example()
    paper_knot = toptour.paper_example(knot_speed=2.0)
    cases = [run_case("paper, rest to rest", paper_rest, REST_ORDER, res_paper, False, log),
             run_case("paper, 2 m/s at knots", paper_knot, KNOT_ORDER, res_paper, False, log)]
    schemes = scheme_comparison("paper, rest to rest", paper_rest, REST_ORDER, (10, 20, 40),
                                False, log) if not args.quick else []
    local = None
    if not args.quick:
        six = toptour.six_axis_example()
        t0 = time.perf_counter()
        found = toptour.search(six, method="local", seed=0, workers=1, progress=False)
        local = {"order": found.order, "duration": found.duration,
                 "n_distinct": found.n_distinct, "wall_time": time.perf_counter() - t0}
        log(f"[six-axis] local search: {found.order} T = {found.duration:.6f}")
        cases.append(run_case("six-axis, identity order", six, list(range(six.n_points)),
                              res_six, jit_six, log, budget=20.0))
        cases.append(run_case("six-axis, local-search order", six, found.order, res_six,
                              jit_six, log, budget=20.0))
        schemes += scheme_comparison("six-axis, identity order", six, list(range(six.n_points)),
                                     (10, 20, 40), jit_six, log)
    figure_paper(cases[0], paper_rest, out_dir / "figures" / "ocp_paper_rest.png")
    figure_paper(cases[1], paper_knot, out_dir / "figures" / "ocp_paper_knot.png")
    figure_convergence(cases, out_dir / "figures" / "ocp_convergence.png")
    meta = {"command": "python validation/ocp_reference.py" + (" --quick" if args.quick
                                                                else ""),
            "date": time.strftime("%Y-%m-%d"), "casadi": casadi.__version__,
            "wall_time": time.perf_counter() - t_start, "cpus": os.cpu_count(),
            "resolutions_paper": list(res_paper), "resolutions_six": list(res_six),
            "jit_six": jit_six and not args.quick, "n_grid": N_GRID, "six_axis_local_search": local}
    md = write_report(out_dir, cases, schemes, meta)
    clean = [{k: v for k, v in c.items() if not k.startswith("_")} for c in cases]
    (out_dir / "ocp_reference.json").write_text(json.dumps(
        {"meta": meta, "cases": clean, "schemes": schemes}, indent=1, default=float))
    log(f"wrote {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
