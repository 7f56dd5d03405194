"""Trajectories a real arm can run (issue 15): jerk and torque-rate limits on real URDFs.

Run from the checkout root (needs the optional extra: ``pip install '.[robots]'``)::

    python validation/executable.py            # about 10 minutes on a shared 2-core machine
    python validation/executable.py --quick    # smaller search and fewer orders

Writes ``validation/executable_report.md``, ``validation/executable_results.json`` and
``validation/figures/exec_*.png``. Sections:

1. Panda (``examples/panda.toml``: example-robot-data's URDF, fingers locked, 9 holes, every
   limit Franka publishes): the order from a search under the second-order limits, then the
   same order under (a) torque and speed limits alone (what toptour checked before, Hermite
   and C2 path), (b) + acceleration, (c) continuous acceleration, (d) every Franka limit;
   for each, the worst use of every limit on the 1 kHz samples (jerk and torque rate by
   finite differences of the samples) and T.
2. UR5 (example-robot-data, tool0, the six-axis example's 10 holes): the same with stated jerk
   limits (Universal Robots publish none), T against the jerk limit.
3. The two linearization anchors of the sequential method side by side on random orders of
   both robots (steps, T, time; medians), which picked the default.
4. The paper example's Fig. 7: torque chatter of the piecewise-constant profile against the
   continuous-acceleration profile with a torque-rate limit.
5. Redundant IK: the Panda's T over IK seeds, raw self-motion samples against the
   closest-to-reference configuration.

Every number in the report is computed by this run.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

import toptour  # noqa: E402
from toptour._util import plain  # noqa: E402
from toptour.examples import (  # noqa: E402
    SIX_AXIS_ORIENTATION,
    SIX_AXIS_REFERENCE,
    paper_example,
    six_axis_task_points,
)
from toptour.io.problem_file import load_problem  # noqa: E402
from toptour.model.urdf import UrdfRobot, example_robot_urdf  # noqa: E402

OUT = ROOT / "validation"
FIG = OUT / "figures"
N_GRID = 200
DT = 0.001
#: Franka's published Panda limits (FCI documentation, "Limits for Panda"), joints 1..7
FRANKA = {
    "position": (np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]),
                 np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])),
    "velocity": np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]),
    "acceleration": np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]),
    "jerk": np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]),
    "torque": np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]),
    "torque_rate": np.full(7, 1000.0),
}
FAMILIES = ("position", "velocity", "acceleration", "jerk", "torque", "torque_rate")
#: the jerk limits stated for the UR5 (rad/s^3, every joint; UR publishes none)
UR5_JERK = (2000.0, 1000.0, 500.0)
UR5_MAIN_JERK = 1000.0
#: torque-rate limit stated for the paper example (N·m/s), against its 140 N·m torque limit
PAPER_RATE = 2000.0


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def sampled_use(traj, limits: dict) -> dict:
    """Worst use of each limit on the samples: ``limits`` maps family -> per-joint bound
    (position: (lower, upper)); jerk and torque rate by finite differences of qdd and tau."""
    dt = np.diff(traj.t)[:, None]
    values = {"velocity": traj.qd, "acceleration": traj.qdd, "torque": traj.tau,
              "jerk": np.diff(traj.qdd, axis=0) / dt, "torque_rate": np.diff(traj.tau, axis=0) / dt}
    out = {}
    for fam, lim in limits.items():
        if fam == "position":
            lo, hi = lim
            out[fam] = float((np.abs(traj.q - 0.5 * (lo + hi)) / (0.5 * (hi - lo))).max())
        else:
            out[fam] = float((np.abs(values[fam]) / lim).max())
    out["worst"] = max(out.values())
    return out


def fmt(x, nd=4):
    if x is None:
        return "–"
    if isinstance(x, str):
        return x
    if not np.isfinite(x):
        return "inf"
    return f"{x:.{nd}g}" if abs(x) >= 1e4 else f"{x:.{nd}f}"


# -- 1. Panda -------------------------------------------------------------------------------
def panda_variants(pf):
    """The problem file's problem and its reduced variants (same robot, points, path)."""
    prob = pf.problem
    base = dict(robot=prob.robot, points=prob.points, task_points=prob.task_points)
    return {
        "torque + speed, Hermite (convex)": (toptour.TraversalProblem(**base), "convex"),
        "torque + speed, C2 path (convex)": (toptour.TraversalProblem(**base, path="cubic"),
                                             "convex"),
        "+ acceleration (convex)": (toptour.TraversalProblem(
            **base, path="cubic", acceleration_limit=FRANKA["acceleration"]), "convex"),
        "+ acceleration, continuous (sequential)": (toptour.TraversalProblem(
            **base, path="cubic", acceleration_limit=FRANKA["acceleration"]), "sequential"),
        "every Franka limit (sequential)": (prob, "sequential"),
    }


def section_panda(quick: bool):
    pf = load_problem(ROOT / "examples" / "panda.toml")
    variants = panda_variants(pf)
    second, _ = variants["+ acceleration (convex)"]
    t0 = time.perf_counter()
    opts = {"pop_size": 12, "max_gen": 10} if quick else {"pop_size": 24, "max_gen": 30}
    cache = {}
    found = toptour.search(second, method="ga+local", seed=0, n_grid=N_GRID, workers=2,
                           progress=False, cache=cache, options=opts)
    search_time = time.perf_counter() - t0
    order = list(found.order)
    log(f"panda: search {search_time:.0f} s, T = {found.duration:.4f} s, order {order}")
    rows = []
    for name, (prob, method) in variants.items():
        t = time.perf_counter()
        res = prob.evaluate(order, method=method, n_grid=N_GRID)
        wall = time.perf_counter() - t
        traj = res.sample(DT)
        rows.append({"variant": name, "status": str(res.status), "T": res.duration,
                     "wall": wall, "use": sampled_use(traj, FRANKA),
                     "dense": res.limit_ratios(), "message": res.message,
                     "converged": res.extra.get("converged")})
        log(f"  {name}: {res.status} T={res.duration:.4f} {rows[-1]['use']['worst']:.3g}")
    conv = []
    for name in ("+ acceleration (convex)", "+ acceleration, continuous (sequential)",
                 "every Franka limit (sequential)"):
        prob, method = variants[name]
        Ts = {}
        for n in ((200, 400) if quick else (200, 400, 800)):
            Ts[n] = prob.evaluate(order, method=method, n_grid=n).duration
        conv.append({"variant": name, "T": Ts})
        log(f"  N: {name} {Ts}")
    return {"order": order, "search_T": found.duration, "search_time": search_time,
            "search_evaluations": found.n_evaluations, "rows": rows, "convergence": conv,
            "tool_path": second.timing(order).tool_path_length()}, pf, cache


# -- 2. UR5 ---------------------------------------------------------------------------------
def ur5_problem(**limits):
    robot = UrdfRobot.from_urdf(example_robot_urdf("ur5"), "tool0")
    holes = six_axis_task_points()
    conf = toptour.task_configurations(robot, holes, SIX_AXIS_ORIENTATION,
                                       reference=SIX_AXIS_REFERENCE)
    pts = toptour.select_configurations(conf, SIX_AXIS_REFERENCE)
    return robot, pts, holes


def section_ur5(quick: bool):
    robot, pts, holes = ur5_problem()
    lim = {"velocity": robot.velocity_limit, "torque": robot.effort_limit,
           "jerk": np.full(6, UR5_MAIN_JERK)}
    second = toptour.TraversalProblem(robot, pts, path="cubic", task_points=holes)
    t0 = time.perf_counter()
    opts = {"pop_size": 12, "max_gen": 10} if quick else {"pop_size": 24, "max_gen": 30}
    found = toptour.search(second, method="ga+local", seed=0, n_grid=N_GRID, workers=2,
                           progress=False, options=opts)
    order = list(found.order)
    log(f"ur5: search {time.perf_counter() - t0:.0f} s, T = {found.duration:.4f}, {order}")
    rows = []
    cases = [("torque + speed, Hermite (convex)", dict(), "convex", "hermite"),
             ("torque + speed, C2 path (convex)", dict(), "convex", "cubic"),
             ("continuous acceleration (sequential)", dict(), "sequential", "cubic")]
    cases += [(f"jerk <= {J:g} rad/s^3 (sequential)", dict(jerk_limit=J), "sequential",
               "cubic") for J in UR5_JERK]
    for name, kw, method, path in cases:
        prob = toptour.TraversalProblem(robot, pts, path=path, task_points=holes, **kw)
        t = time.perf_counter()
        res = prob.evaluate(order, method=method, n_grid=N_GRID)
        wall = time.perf_counter() - t
        traj = res.sample(DT)
        use = sampled_use(traj, lim | ({"jerk": np.full(6, kw["jerk_limit"])} if kw else {}))
        use["peak |qdd| (rad/s^2)"] = float(np.abs(traj.qdd).max())
        use["peak |d tau/dt| (N·m/s)"] = float(
            (np.abs(np.diff(traj.tau, axis=0)) / DT).max())
        rows.append({"variant": name, "status": str(res.status), "T": res.duration,
                     "wall": wall, "use": use, "message": res.message,
                     "converged": res.extra.get("converged"),
                     "steps": res.extra.get("steps")})
        log(f"  {name}: {res.status} T={res.duration:.4f}")
    return {"order": order, "search_T": found.duration, "rows": rows}


# -- 3. anchors -----------------------------------------------------------------------------
def section_anchors(pf, quick: bool):
    rng = np.random.default_rng(3)
    robot, pts, holes = ur5_problem()
    problems = {"Panda, Franka limits": pf.problem,
                f"UR5, jerk <= {UR5_MAIN_JERK:g}": toptour.TraversalProblem(
                    robot, pts, path="cubic", task_points=holes, jerk_limit=UR5_MAIN_JERK)}
    n = 2 if quick else 5
    out = {}
    for name, prob in problems.items():
        per = {"active": [], "reference": []}
        for _ in range(n):
            order = rng.permutation(prob.n_points).tolist()
            for anchor in per:
                t = time.perf_counter()
                res = prob.evaluate(order, anchor=anchor, n_grid=N_GRID)
                per[anchor].append({"T": res.duration, "steps": res.extra.get("steps"),
                                    "converged": res.extra.get("converged"),
                                    "wall": time.perf_counter() - t, "status": str(res.status),
                                    "solves": res.stats.extra.get("solves")})
        ratio = [a["T"] / r["T"] for a, r in zip(per["active"], per["reference"], strict=True)]
        out[name] = {
            "orders": n, "T_active_over_reference": statistics.median(ratio),
            "T_ratio_range": [min(ratio), max(ratio)],
            **{f"{k}_{q}": statistics.median(x[q] for x in v) for k, v in per.items()
               for q in ("steps", "wall", "solves")},
            **{f"{k}_converged": sum(bool(x["converged"]) for x in v) for k, v in per.items()},
            "runs": per}
        log(f"anchors {name}: {out[name]['T_active_over_reference']:.6f}")
    return out


# -- 3b. other choices of the method ---------------------------------------------------------
def section_choices(pf, order):
    """The sequential method's grid refinement at the ends and its evaluation points, on the
    Panda's order under every Franka limit."""
    rows = []
    for name, opts in (("default (end_refine=6, n_eval=3)", {}),
                       ("no refinement at the ends (end_refine=0)", {"end_refine": 0}),
                       ("interval ends only (n_eval=2)", {"n_eval": 2})):
        t = time.perf_counter()
        res = pf.problem.evaluate(order, n_grid=N_GRID, **opts)
        rows.append({"variant": name, "status": str(res.status), "T": res.duration,
                     "wall": time.perf_counter() - t, "solves": res.stats.extra.get("solves"),
                     "points": res.stats.extra.get("evaluation_points"),
                     "worst": res.limit_ratios()["worst"]})
        log(f"choices {name}: {res.duration:.5f}")
    return rows


# -- 4. Fig. 7 ------------------------------------------------------------------------------
PAPER_BEST = [1, 2, 6, 7, 0, 3, 5, 8, 10, 9, 4]


def chatter(traj):
    """Largest torque change between consecutive samples (N·m) and the total variation
    of the torques (N·m, summed over the joints)."""
    d = np.abs(np.diff(traj.tau, axis=0))
    return float(d.max()), float(d.sum())


def section_fig7():
    paper = paper_example()
    cases = [("Hermite, piecewise-constant sddot (convex)", {}, "convex", "hermite"),
             ("C2 path, piecewise-constant sddot (convex)", {}, "convex", "cubic"),
             ("C2 path, continuous acceleration (sequential)", {}, "sequential", "cubic"),
             (f"C2 path, torque rate <= {PAPER_RATE:g} N·m/s (sequential)",
              {"torque_rate_limit": PAPER_RATE}, "sequential", "cubic")]
    rows, trajs = [], {}
    for name, kw, method, path in cases:
        prob = toptour.TraversalProblem(paper.robot, paper.points, torque_limit=140.0,
                                        path=path, task_points=paper.task_points, **kw)
        res = prob.evaluate(PAPER_BEST, method=method, n_grid=N_GRID)
        traj = res.sample(DT)
        big, tv = chatter(traj)
        rows.append({"variant": name, "status": str(res.status), "T": res.duration,
                     "max_step": big, "total_variation": tv,
                     "peak_rate": big / DT, "torque_use": float(np.abs(traj.tau).max() / 140)})
        trajs[name] = traj
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(trajs), 1, figsize=(8, 2.2 * len(trajs)), sharey=True)
    for ax, (name, traj) in zip(axes, trajs.items(), strict=True):
        for j in range(traj.tau.shape[1]):
            ax.plot(traj.t, traj.tau[:, j], lw=0.9, label=f"joint {j + 1}")
        ax.axhline(140, color="k", lw=0.5, ls="--")
        ax.axhline(-140, color="k", lw=0.5, ls="--")
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("tau (N·m)")
    axes[-1].set_xlabel("t (s)")
    axes[0].legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    FIG.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIG / "exec_fig7_torques.png", dpi=110)
    plt.close(fig)
    return rows


# -- 5. redundant IK ------------------------------------------------------------------------
def section_ik(pf, quick: bool):
    """T of the identity order over IK seeds: raw self-motion samples against the closest
    configuration, without and with the problem file's reference posture."""
    robot = pf.problem.robot
    holes = pf.problem.task_points
    R = np.array(pf.data["points"]["orientation"], float)
    ref = np.array(pf.data["points"]["reference"], float)
    seeds = range(3 if quick else 5)
    out = {}
    for use_ref in (False, True):
        for mode in ("sample", "closest"):
            Ts, status = [], []
            for seed in seeds:
                conf = toptour.task_configurations(
                    robot, holes, R, reference=ref if use_ref else None, redundancy=mode,
                    rng=np.random.default_rng(seed))
                pts = toptour.select_configurations(conf, ref if use_ref else None)
                prob = toptour.TraversalProblem(robot, pts, path="cubic")
                res = prob.evaluate(list(range(len(holes))), n_grid=N_GRID)
                Ts.append(res.duration)
                status.append(str(res.status) if res.success else res.message[:90])
            fin = [x for x in Ts if np.isfinite(x)]
            spread = (max(fin) - min(fin)) / statistics.median(fin) if len(fin) > 1 else None
            out[f"{mode}{'+ref' if use_ref else ''}"] = {"T": Ts, "spread": spread,
                                                        "status": status}
            log(f"ik {mode} ref={use_ref}: {Ts}")
    return out


# -- report ---------------------------------------------------------------------------------
def report(res) -> str:
    L = []
    p = res["panda"]
    L += ["# Executable trajectories: jerk and torque-rate limits on real URDFs", "",
          f"Generated by `python validation/executable.py` ({res['wall']:.0f} s on "
          f"{res['machine']}, shared). N = {N_GRID} intervals; limit use on the 1 kHz samples "
          "(1 = at the limit; jerk and torque rate by finite differences of the sampled "
          "accelerations and torques; position as |q - middle| / half range).", ""]
    L += ["## 1. Panda, every limit Franka publishes", "",
          "`examples/panda.toml`: example-robot-data's Panda URDF, fingers locked "
          "(7 joints), 9 holes, tool pointing down, each hole's configuration the one of its "
          "self-motion closest to Franka's ready posture. Limits (Franka Control Interface "
          "documentation, *Limits for Panda*): position, velocity, acceleration, jerk "
          "[7500, 3750, 5000, 6250, 7500, 10000, 10000] rad/s^3, torque [87 x 4, 12 x 3] N·m, "
          "torque rate 1000 N·m/s.", "",
          f"Order: `ga+local` under the second-order limits (torque, speed, acceleration, "
          f"position; C2 path, convex): {p['order']} (T = {p['search_T']:.4f} s, "
          f"{p['search_evaluations']} evaluations, {p['search_time']:.0f} s). The same order "
          "under each set of limits:", ""]
    head = "| limits (method) | status | T (s) | T / T(torque + speed, C2) | " + " | ".join(
        FAMILIES) + " |"
    L += [head, "|" + "---|" * (4 + len(FAMILIES))]
    ref = next(r["T"] for r in p["rows"] if r["variant"].startswith("torque + speed, C2"))
    for r in p["rows"]:
        L.append(f"| {r['variant']} | {r['status']} | {r['T']:.4f} | {r['T'] / ref:.4f} | "
                 + " | ".join(fmt(r["use"].get(f)) for f in FAMILIES) + " |")
    full = p["rows"][-1]
    L += ["", f"Every Franka limit holds on the 1 kHz samples of the last row (worst use "
          f"{full['use']['worst']:.4f}; {full['message']}). It costs "
          f"{100 * (full['T'] / ref - 1):.2f}% against torque and speed limits alone on the "
          f"same C2 path ({100 * (full['T'] / p['rows'][0]['T'] - 1):.2f}% against the Hermite "
          "path toptour used before). The piecewise-constant profiles break the jerk limit by "
          "orders of magnitude (their acceleration jumps at every grid point) and the "
          "acceleration limit where it is not imposed.", "",
          "T against the grid, the same order (the sequential method refines the first and "
          "last interval, where its constant-jerk start and stop lie, 6 times):", "",
          "| limits (method) | " + " | ".join(
              f"N = {n}" for n in p["convergence"][0]["T"]) + " |",
          "|---|" + "---|" * len(p["convergence"][0]["T"])]
    for c in p["convergence"]:
        L.append(f"| {c['variant']} | " + " | ".join(f"{v:.4f}" for v in c["T"].values())
                 + " |")
    L += [""]
    u = res["ur5"]
    L += ["## 2. UR5 with a stated jerk limit", "",
          "example-robot-data's `ur5_robot.urdf` (tool0), the six-axis example's 10 holes, "
          "torque and speed limits from the URDF. Universal Robots publish no joint jerk "
          f"limit: the limits below are stated, {UR5_MAIN_JERK:g} rad/s^3 the main one. Order "
          f"from `ga+local` on the C2 path (convex): {u['order']}.", "",
          "| limits (method) | status | T (s) | T / T(torque + speed, C2) | velocity | torque | "
          "jerk | peak abs qdd (rad/s^2) | peak abs d tau/dt (N·m/s) | steps |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    ref = u["rows"][1]["T"]
    for r in u["rows"]:
        us = r["use"]
        L.append(f"| {r['variant']} | {r['status']} | {r['T']:.4f} | {r['T'] / ref:.4f} | "
                 f"{fmt(us['velocity'])} | {fmt(us['torque'])} | {fmt(us['jerk'])} | "
                 f"{us['peak |qdd| (rad/s^2)']:.1f} | {us['peak |d tau/dt| (N·m/s)']:.4g} | "
                 f"{r['steps'] if r['steps'] is not None else '–'} |")
    L += ["", "(The jerk column of the rows without a jerk limit is against "
          f"{UR5_MAIN_JERK:g} rad/s^3.)", ""]
    a = res["anchors"]
    L += ["## 3. The sequential method: linearization anchors", "",
          "Each step replaces `hi / sqrt(a)` by a tangent; `reference` anchors it at the "
          "reference profile's `a`, `active` (copp-py's TOPP3) where the row would be active "
          "at the reference (at most 8x the reference's `a`). Random orders, medians, both "
          "anchors in one run:", "",
          "| problem | orders | T active / T reference (median, range) | steps active | "
          "steps reference | solves active | solves reference | s per order active | "
          "s per order reference | converged active / reference |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for name, v in a.items():
        L.append(f"| {name} | {v['orders']} | {v['T_active_over_reference']:.6f} "
                 f"({v['T_ratio_range'][0]:.6f} – {v['T_ratio_range'][1]:.6f}) | "
                 f"{v['active_steps']:g} | {v['reference_steps']:g} | {v['active_solves']:g} | "
                 f"{v['reference_solves']:g} | {v['active_wall']:.1f} | "
                 f"{v['reference_wall']:.1f} | {v['active_converged']} / "
                 f"{v['reference_converged']} |")
    L += ["", res["anchor_verdict"], ""]
    L += ["The other choices, on the Panda's order under every Franka limit (the constant-jerk "
          "start and stop over a whole interval cost O(sqrt(ds)) of T; evaluation points at "
          "the interval ends only leave more for the dense check to add):", "",
          "| variant | status | T (s) | solves | evaluation points | worst dense use | s |",
          "|---|---|---|---|---|---|---|"]
    for r in res["choices"]:
        L.append(f"| {r['variant']} | {r['status']} | {r['T']:.5f} | {r['solves']} | "
                 f"{r['points']} | {r['worst']:.5f} | {r['wall']:.1f} |")
    L.append("")
    L += ["## 4. The paper example's Fig. 7: torque chatter", "",
          f"Section 4's two-link arm, the proven-optimal order {PAPER_BEST}, |tau| <= 140 N·m; "
          "largest torque change between consecutive 1 kHz samples and the torques' total "
          "variation (figure: `figures/exec_fig7_torques.png`).", "",
          "| profile | status | T (s) | largest step (N·m per ms) | total variation (N·m) | "
          "max abs tau / 140 |", "|---|---|---|---|---|---|"]
    for r in res["fig7"]:
        L.append(f"| {r['variant']} | {r['status']} | {r['T']:.4f} | {r['max_step']:.2f} | "
                 f"{r['total_variation']:.0f} | {r['torque_use']:.4f} |")
    L += ["", "![Fig. 7](figures/exec_fig7_torques.png)", ""]
    ik = res["ik"]
    L += ["## 5. Redundant IK (Panda, 7 joints, a full pose per hole)", "",
          "Identity order, torque and speed limits from the URDF, C2 path; T over the IK's "
          "random seeds. `redundancy=\"sample\"` is the IK before (each seed's own solution, "
          "a random point of the self-motion), `\"closest\"` the new default (each solution "
          "moved along its self-motion to the configuration closest to the posture reference: "
          "the given reference, else the middle of the joint limits).", "",
          "| IK | reference posture | T per seed (s) | spread (max - min) / median | "
          "statuses |", "|---|---|---|---|---|"]
    for key, v in ik.items():
        mode, use_ref = key.split("+")[0], key.endswith("+ref")
        name = {"sample": "raw solutions", "closest": "closest along the self-motion"}[mode]
        spread = "–" if v["spread"] is None else f"{100 * v['spread']:.3f}%"
        cells = [fmt(t) + ("" if s == "optimal" else " (*)")
                 for t, s in zip(v["T"], v["status"], strict=True)]
        stats = "; ".join(sorted({s.split(":")[0] if s != "optimal" else s
                                  for s in v["status"]}))
        L.append(f"| {name} | {'Franka ready' if use_ref else 'none'} | "
                 f"{', '.join(cells)} | {spread} | {stats} |")
    L += ["", "(*) not certified (infeasible: the path between the raw configurations leaves the "
          "joint position limits; or inaccurate: Clarabel stopped short); the spread is over "
          "the finite T.", ""]
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--report-only", action="store_true",
                    help="rewrite the report from executable_results.json")
    args = ap.parse_args(argv)
    if args.report_only:
        res = json.loads((OUT / "executable_results.json").read_text())
        (OUT / "executable_report.md").write_text(report(res))
        print(OUT / "executable_report.md")
        return 0
    t0 = time.perf_counter()
    res = {"machine": f"{platform.machine()}, {platform.python_version()}"}
    res["panda"], pf, _ = section_panda(args.quick)
    res["ur5"] = section_ur5(args.quick)
    res["anchors"] = section_anchors(pf, args.quick)
    res["choices"] = section_choices(pf, res["panda"]["order"])
    res["fig7"] = section_fig7()
    res["ik"] = section_ik(pf, args.quick)
    med = statistics.median(v["T_active_over_reference"] for v in res["anchors"].values())
    solves = {k: statistics.median(v[f"{k}_solves"] for v in res["anchors"].values())
              for k in ("active", "reference")}
    from toptour.topp.sequential import SequentialOptions

    res["anchor_verdict"] = (
        f"Median T ratio active / reference over both robots: {med:.6f}; median solves "
        f"{solves['active']:g} (active) and {solves['reference']:g} (reference). The default "
        f"is `anchor={SequentialOptions().anchor!r}`.")
    res["wall"] = time.perf_counter() - t0
    OUT.mkdir(exist_ok=True)
    (OUT / "executable_results.json").write_text(json.dumps(plain(res), indent=1) + "\n")
    (OUT / "executable_report.md").write_text(report(res))
    print(OUT / "executable_report.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
