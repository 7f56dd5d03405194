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
import platform
import statistics
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

import toptour
from toptour._util import plain
from toptour.io import plot
from toptour.model import PlanarTwoLink
from toptour.topp.solvers import rbf

PAPER_T = 1.3316  # s, section 4
PAPER_L = 6.087  # m, section 4
CONVEX_SCHEMES = ("hull", "endpoints", "interpolation", "collocation", "midpoint")
REF = "convex/hull"


@dataclass(frozen=True)
class Setting:
    """How much of everything to run."""

    name: str
    n_random: int  # random orders besides the identity and the best known
    n_grid: int
    models: tuple
    elbows: tuple
    knot_speeds: tuple
    rbf_deltas: tuple  # Gaussian widths, in grid spacings
    rbf_eps: tuple  # offsets, in units of the typical sdot^2 (rbf.typical_a)
    conv_ns: tuple
    slsqp_ns: tuple
    slsqp_max_iter: int
    readings_paths: tuple
    gravity_free: bool


FULL = Setting("full", 20, 200, ("textbook", "paper"), (1, -1), (None, 2.0), (1, 2, 4),
               (0.01, 0.1, 1.0), (50, 100, 200, 400, 800, 1600), (25, 50, 100, 200), 500,
               ("hermite", "cubic"), True)
QUICK = Setting("quick", 2, 40, ("textbook",), (1,), (None, 2.0), (2,), (0.1, 1.0), (20, 40),
                (20,), 200, ("hermite",), False)


def method_specs(setting: Setting):
    """(key, method, options) for the method comparison."""
    out = [(f"convex/{sc}", "convex", {"scheme": sc}) for sc in CONVEX_SCHEMES]
    out.append(("toppra/interpolation", "toppra", {"scheme": "interpolation"}))
    for d in setting.rbf_deltas:
        for e in setting.rbf_eps:
            out.append((rbf_key(d, e), "rbf", {"delta_f": d, "eps_f": e}))
    return out


def rbf_key(delta_f, eps_f) -> str:
    return f"rbf d={delta_f:g}ds e={eps_f:g}sig"


def solve_one(timing, method: str, n_grid: int, options: dict) -> dict:
    """One solve, timed as a whole (wall clock, including path data and rows)."""
    opts = dict(options)
    if method == "rbf":
        df, ef = opts.pop("delta_f"), opts.pop("eps_f")
        t0 = time.perf_counter()
        sigma = rbf.typical_a(timing, n_grid)
        r = toptour.solve(timing, method="rbf", n_grid=n_grid, delta=df / n_grid,
                          eps=ef * sigma, **opts)
    else:
        t0 = time.perf_counter()
        r = toptour.solve(timing, method=method, n_grid=n_grid, **opts)
    wall = time.perf_counter() - t0
    ok = r.success and math.isfinite(r.duration)
    rec = {"status": r.status, "T": r.duration if ok else None, "time": wall,
           "iterations": r.stats.iterations}
    if ok:
        rec["worst"] = r.limit_ratios()["worst"]
        if method == "rbf":
            rec.update(rect=r.extra["rectangle_time"], b0=r.extra["start_accel"],
                       b0_cap=r.extra["start_accel_cap"])
        else:
            rec["b0"] = float(r.b[0])
    return rec, r


# -- the best order known ---------------------------------------------------------------------
def best_known_order(problem, rng, n_grid: int = 200):
    """The best visiting order for ``problem``, its T, the search history and its source.

    ``toptour.search(method="exact")``: with the knot speeds prescribed, a dynamic program
    over exact segment times; rest to rest, branch and bound on segment lower bounds; both
    prove optimality for the discretized problem (convex, hull scheme, N = ``n_grid``). The
    exact search needs the Hermite path; for other paths the GA followed by local search is
    used, and the source says so. Returns ``(order or None, T, history, source, status)``.
    """
    seed = int(rng.integers(2**31 - 1))
    try:
        res = toptour.search(problem, method="exact", n_grid=n_grid, seed=seed,
                             progress=False)
        source = "toptour.search(method='exact')"
    except toptour.ProblemError as exc:
        res = toptour.search(problem, method="ga+local", n_grid=n_grid, seed=seed,
                             progress=False)
        source = f"toptour.search(method='ga+local') (exact not applicable: {exc})"
    order = list(res.order) if res.order else None
    hist = [dict(h) for h in res.history]
    if hist:
        hist[-1].setdefault("evaluations", res.n_evaluations)
    return order, float(res.duration), hist, source, res.status


# -- sections ---------------------------------------------------------------------------------
def _problem(model, elbow, knot, path="hermite", gravity=True):
    if gravity:
        return toptour.paper_example(model=model, elbow=elbow, knot_speed=knot, path=path)
    robot = PlanarTwoLink(model=model, g=0.0)
    task = toptour.paper_task_points()
    return toptour.TraversalProblem(robot=robot, points=robot.inverse_kinematics(task, elbow),
                                    torque_limit=140.0, knot_speed=knot, path=path,
                                    task_points=task)


def variant_name(model, elbow, knot, path="hermite", gravity=True) -> str:
    s = f"{model}, elbow {elbow:+d}, " + ("2 m/s at knots" if knot else "knot speed free")
    if path != "hermite":
        s += f", {path} path"
    if not gravity:
        s += ", g = 0"
    return s


def run_readings(setting: Setting, rng, log):
    """Best order per reading, with T (convex and RBF) and tool path length."""
    rows = []
    readings = [(m, e, k, p, True) for m in setting.models for e in setting.elbows
                for k in setting.knot_speeds for p in setting.readings_paths]
    if setting.gravity_free:
        readings += [("textbook", 1, k, "hermite", False) for k in setting.knot_speeds]
    for model, elbow, knot, path, grav in readings:
        prob = _problem(model, elbow, knot, path, grav)
        t0 = time.perf_counter()
        order, T, hist, source, status = best_known_order(prob, rng, n_grid=setting.n_grid)
        row = {"model": model, "elbow": elbow, "knot_speed": knot, "path": path,
               "gravity": grav, "name": variant_name(model, elbow, knot, path, grav),
               "order": order, "T_convex": T if math.isfinite(T) else None,
               "evaluations": hist[-1]["evaluations"] if hist else 0,
               "search_time": time.perf_counter() - t0, "source": source, "history": hist,
               "status": status}
        if order is not None:
            timing = prob.timing(order)
            row["length"] = timing.tool_path_length()
            rr = toptour.solve(timing, method="rbf", n_grid=setting.n_grid)
            row["T_rbf"] = rr.duration if rr.success else None
            row["T_rbf_rect"] = rr.extra.get("rectangle_time")
        log(f"  reading {row['name']}: T = {T:.4f} s after {row['evaluations']} evaluations "
            f"({row['search_time']:.0f} s)")
        rows.append(row)
    return rows


def run_methods(setting: Setting, orders, best_orders, log):
    """Every method on every (variant, order)."""
    records = []
    specs = method_specs(setting)
    for model in setting.models:
        for elbow in setting.elbows:
            for knot in setting.knot_speeds:
                prob = _problem(model, elbow, knot)
                vname = variant_name(model, elbow, knot)
                cases = [("identity", list(range(prob.n_points)))]
                cases += [(f"random {i}", o) for i, o in enumerate(orders)]
                best = best_orders.get((model, elbow, knot))
                if best is not None:
                    cases.append(("best known", best))
                t0 = time.perf_counter()
                for label, order in cases:
                    timing = prob.timing(order)
                    for key, method, opts in specs:
                        if method == "toppra" and knot is not None:
                            continue
                        rec, _ = solve_one(timing, method, setting.n_grid, opts)
                        rec.update(variant=vname, model=model, elbow=elbow, knot_speed=knot,
                                   order_label=label, order=list(map(int, order)), method=key)
                        records.append(rec)
                log(f"  {vname}: {len(cases)} orders ({time.perf_counter() - t0:.0f} s)")
    return records


def richardson(ns, ts):
    """Limit and order from the three finest (N, T) with N doubling: T = T_inf + C N^-p."""
    (n1, t1), (n2, t2), (n3, t3) = list(zip(ns, ts, strict=True))[-3:]
    d1, d2 = t1 - t2, t2 - t3
    if d2 == 0 or d1 / d2 <= 0:
        return t3, float("nan")
    p = math.log(d1 / d2) / math.log(n2 / n1)
    return t3 - d2 / ((n3 / n2) ** p - 1), p


def run_convergence(setting: Setting, log):
    prob = _problem("textbook", 1, None)
    timing = prob.timing(list(range(prob.n_points)))
    specs = [(f"convex/{sc}", "convex", {"scheme": sc}) for sc in CONVEX_SCHEMES]
    specs.append(("toppra/interpolation", "toppra", {"scheme": "interpolation"}))
    specs += [(rbf_key(2, 0.1), "rbf", {"delta_f": 2, "eps_f": 0.1}),
              (rbf_key(2, 1.0), "rbf", {"delta_f": 2, "eps_f": 1.0})]
    table = {key: [] for key, _, _ in specs}
    for N in setting.conv_ns:
        t0 = time.perf_counter()
        for key, method, opts in specs:
            rec, _ = solve_one(timing, method, N, opts)
            rec["N"] = N
            table[key].append(rec)
        log(f"  convergence N = {N} ({time.perf_counter() - t0:.1f} s)")
    ns = list(setting.conv_ns)
    limits = {}
    for key in ("convex/hull", "convex/endpoints", "convex/midpoint"):
        ts = [r["T"] for r in table[key]]
        if len(ns) >= 3 and all(t is not None for t in ts):
            limits[key] = richardson(ns, ts)
    return {"ns": ns, "table": table, "limits": limits}


def run_slsqp(setting: Setting, log):
    prob = _problem("textbook", 1, None)
    timing = prob.timing(list(range(prob.n_points)))
    rows = []
    for N in setting.slsqp_ns:
        row = {"N": N}
        for solver in ("cvxpy", "slsqp"):
            t0 = time.perf_counter()
            opts = {"max_iter": setting.slsqp_max_iter} if solver == "slsqp" else {}
            r = toptour.solve(timing, method="rbf", n_grid=N, solver=solver, **opts)
            row[solver] = {"status": r.status, "time": time.perf_counter() - t0,
                           "rect": r.extra.get("rectangle_time"),
                           "T": r.duration if r.success else None,
                           "iterations": r.stats.iterations,
                           "message": r.message}
        log(f"  SLSQP N = {N}: {row['slsqp']['time']:.1f} s vs CVXPY {row['cvxpy']['time']:.2f} s")
        rows.append(row)
    return rows


def run_startup(setting: Setting):
    """a(s) near s = 0 for convex and RBF (delta x eps), identity order, rest to rest."""
    prob = _problem("textbook", 1, None)
    timing = prob.timing(list(range(prob.n_points)))
    N = setting.n_grid
    conv = toptour.solve(timing, n_grid=N)
    sigma = rbf.typical_a(timing, N)
    out = {"convex": conv, "rbf": {}, "sigma": sigma}
    for d in setting.rbf_deltas:
        for e in setting.rbf_eps:
            r = toptour.solve(timing, method="rbf", n_grid=N, delta=d / N, eps=e * sigma)
            out["rbf"][(d, e)] = r
    return out


# -- statistics and figures -------------------------------------------------------------------
def _median(xs):
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return statistics.median(xs) if xs else float("nan")


def summarize(records):
    """Per method: solved counts, T ratio to convex/hull on the same case, worst use, time."""
    ref = {(r["variant"], r["order_label"]): r["T"] for r in records if r["method"] == REF}
    out = {}
    for key in dict.fromkeys(r["method"] for r in records):
        rs = [r for r in records if r["method"] == key]
        ratios = [r["T"] / ref[(r["variant"], r["order_label"])] for r in rs
                  if r["T"] is not None and ref.get((r["variant"], r["order_label"]))]
        out[key] = {
            "cases": len(rs), "solved": sum(r["T"] is not None for r in rs),
            "ref_solved": sum(ref.get((r["variant"], r["order_label"])) is not None
                              for r in rs),
            "ratio_median": _median(ratios), "ratio_min": min(ratios, default=float("nan")),
            "ratio_max": max(ratios, default=float("nan")),
            "worst_median": _median([r.get("worst") for r in rs]),
            "worst_max": max((r["worst"] for r in rs if "worst" in r), default=float("nan")),
            "time_median": _median([r["time"] for r in rs]),
        }
    return out


def _fig(figsize=(6.5, 4.2)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=100, layout="constrained")
    return fig, fig.add_subplot(1, 1, 1)


def fig_convergence(conv, path):
    fig, ax = _fig()
    lim = conv["limits"].get("convex/hull")
    if lim is None:
        return None
    T_inf = lim[0]
    for key, recs in conv["table"].items():
        ns = [r["N"] for r in recs if r["T"] is not None]
        ds = [abs(r["T"] - T_inf) / T_inf for r in recs if r["T"] is not None]
        ax.loglog(ns, np.maximum(ds, 1e-9), "o-", ms=3, label=key)
    ax.set_xlabel("N (grid intervals)")
    ax.set_ylabel("|T - T_inf| / T_inf")
    ax.set_title(f"Convergence in N (T_inf = {T_inf:.5f} s, Richardson on convex/hull)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(path)
    return path


def fig_rbf_sweep(summary, setting, path):
    fig, ax = _fig()
    for d in setting.rbf_deltas:
        ys = [summary.get(rbf_key(d, e), {}).get("ratio_median", float("nan"))
              for e in setting.rbf_eps]
        ax.semilogx(setting.rbf_eps, ys, "o-", label=f"delta = {d:g} ds")
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("eps / sigma (sigma: typical sdot^2 the limits allow)")
    ax.set_ylabel("median T_rbf / T_convex(hull)")
    ax.set_title("RBF: true traversal time relative to the convex optimum")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path)
    return path


def fig_startup(start, path):
    fig, ax = _fig()
    conv = start["convex"]
    m = conv.s <= 0.1
    ax.plot(conv.s[m], conv.a[m], "k-", lw=2, label="convex/hull")
    for (d, e), r in start["rbf"].items():
        if r.success:
            mm = r.s <= 0.1
            ax.plot(r.s[mm], r.a[mm], lw=1, label=f"rbf d={d:g}ds e={e:g}sig")
    ax.set_xlabel("s")
    ax.set_ylabel("a = sdot^2 (1/s^2)")
    ax.set_title("Start from rest: a(s) near s = 0")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(path)
    return path


# -- report -----------------------------------------------------------------------------------
def _f(x, fmt=".4f"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return format(x, fmt)


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def headline_rows(summary, setting):
    rows = []
    for key, s in summary.items():
        rows.append([f"`{key}`", f"{s['solved']}/{s['cases']}", _f(s["ratio_median"]),
                     f"{_f(s['ratio_min'])} – {_f(s['ratio_max'])}", _f(s["worst_median"]),
                     _f(s["worst_max"]), _f(s["time_median"] * 1e3, ".1f")])
    return rows


HEADLINE_HEADER = ["method", "solved", "T / T_hull (median)", "range", "worst limit use "
                   "(median)", "worst (max)", "ms per solve (median)"]


def write_report(out: Path, setting, records, summary, conv, slsqp, readings, start, figs,
                 best, elapsed):
    lines = [f"# toptour validation report ({setting.name} setting)", ""]
    lines += [
        "Generated by `python -m validation" + (" --quick" if setting.name == "quick" else "")
        + "`; every number below was computed by that run "
        f"({elapsed / 60:.1f} min on a shared, loaded 2-core machine: timings are indicative; "
        f"Python {platform.python_version()}, numpy {np.__version__}).", "",
        "Problem: the paper's section 4 example (planar two-link arm, 11 task points, "
        "|tau| <= 140 N·m, rest at both ends). T is the traversal time (s). "
        "*worst limit use* is the largest ratio of a quantity to its limit on a dense "
        "resampling of the profile (16 points per interval; 1 = at the limit). "
        f"Grid N = {setting.n_grid} unless stated. "
        "RBF widths are in grid spacings (ds = 1/N) and offsets eps in units of sigma, the "
        "typical sdot^2 the limits allow (`toptour.topp.rbf.typical_a`); RBF's T is the true "
        "traversal time of its a(s), integrated on a 16x finer grid, not the rectangle-rule "
        "objective.", ""]
    # 1. headline
    n_cases = len({(r["variant"], r["order_label"]) for r in records})
    lines += ["## 1. Headline: every method on the same paths", "",
              f"{n_cases} (variant, order) cases: identity order, {setting.n_random} random "
              "orders (the same in every variant) and the best order known, for "
              f"models {list(setting.models)}, elbows {list(setting.elbows)}, knot speeds "
              f"{['free' if k is None else f'{k} m/s' for k in setting.knot_speeds]}. "
              "T / T_hull is taken on the cases both solved; toppra runs only without knot "
              "speeds.", "", _table(HEADLINE_HEADER, headline_rows(summary, setting)), ""]
    lines += findings_methods(summary, records, setting)
    # per-variant
    vrows = []
    for v in dict.fromkeys(r["variant"] for r in records):
        rs = [r for r in records if r["variant"] == v and r["method"] == REF]
        feas = [r for r in rs if r["T"] is not None]
        rbf_def = [r for r in records if r["variant"] == v
                   and r["method"] == rbf_key(2, 0.1) and r["T"] is not None]
        vrows.append([v, f"{len(feas)}/{len(rs)}", _f(_median([r["T"] for r in feas])),
                      _f(min((r["T"] for r in feas), default=None)), len(rbf_def)])
    lines += ["### Per variant (convex/hull)", "",
              _table(["variant", "feasible orders", "median T", "best T",
                      "RBF d=2ds e=0.1sig solved"], vrows), ""]
    # 2. RBF sweep
    lines += ["## 2. The RBF method: delta x eps, and the start from rest", "",
              f"![RBF sweep]({figs['sweep'].name})" if figs.get("sweep") else "", "",
              f"![start from rest]({figs['startup'].name})" if figs.get("startup") else "", ""]
    conv_b0 = float(start["convex"].b[0])
    srows = []
    for (d, e), r in start["rbf"].items():
        srows.append([f"{d:g}", f"{e:g}", r.status,
                      _f(r.duration if r.success else None),
                      _f(r.extra.get("rectangle_time")),
                      _f(r.extra.get("start_accel"), ".3g"), _f(r.extra["start_accel_cap"], ".3g"),
                      _f(r.limit_ratios()["worst"] if r.success else None)])
    lines += [f"Identity order, textbook model, elbow +1, rest to rest, N = {setting.n_grid}; "
              f"sigma = {start['sigma']:.4g} 1/s^2; the convex optimum has T = "
              f"{start['convex'].duration:.4f} s and starts with b(0) = sddot(0) = "
              f"{conv_b0:.3g} 1/s^2.", "",
              _table(["delta (ds)", "eps (sigma)", "status", "T true", "T rectangle",
                      "b(0)", "cap eps/(2 delta^2)", "worst limit use"], srows), ""]
    lines += findings_rbf(summary, start, setting)
    # 3. convergence
    lines += ["## 3. Convergence in N", ""]
    if figs.get("convergence"):
        lines += [f"![convergence]({figs['convergence'].name})", ""]
    lim = conv["limits"]
    if lim:
        lines += ["Extrapolated limits (Richardson on the three finest N): " + "; ".join(
            f"`{k}` T_inf = {v[0]:.5f} s (order {v[1]:.2f})" for k, v in lim.items()) + ".", ""]
    T_inf = lim.get("convex/hull", (None,))[0]
    crows = []
    for key, recs in conv["table"].items():
        row = [f"`{key}`"]
        for r in recs:
            if r["T"] is None:
                row.append("—")
            elif T_inf:
                row.append(f"{r['T']:.4f} ({(r['T'] - T_inf) / T_inf:+.1e})")
            else:
                row.append(f"{r['T']:.4f}")
        crows.append(row)
    lines += ["T (s) and, in brackets, (T - T_inf) / T_inf with T_inf from `convex/hull`; "
              "identity order, textbook, elbow +1, rest to rest.", "",
              _table(["method"] + [f"N = {n}" for n in conv["ns"]], crows), ""]
    trows = [[f"`{key}`"] + [_f(r["time"] * 1e3, ".0f") for r in recs]
             for key, recs in conv["table"].items()]
    lines += ["Wall-clock ms per solve at each N (same runs):", "",
              _table(["method"] + [f"N = {n}" for n in conv["ns"]], trows), ""]
    # 4. SLSQP
    lines += ["## 4. SLSQP (the paper's fmincon analogue) against CVXPY on the RBF program", ""]
    qrows = []
    for row in slsqp:
        c, s = row["cvxpy"], row["slsqp"]
        gap = (s["rect"] / c["rect"] - 1) if (s["rect"] and c["rect"]) else None
        qrows.append([row["N"], c["status"], _f(c["rect"]), _f(c["time"], ".2f"), s["status"],
                      _f(s["rect"]), _f(gap, "+.2e"), s["iterations"], _f(s["time"], ".2f")])
    lines += [f"Identity order, textbook, elbow +1, rest to rest, default delta = 2 ds and "
              f"eps = 0.1 sigma; SLSQP from constant weights, analytic gradients, at most "
              f"{setting.slsqp_max_iter} iterations. Objective = rectangle-rule T (eq. 20).", "",
              _table(["N", "CVXPY status", "CVXPY objective", "CVXPY s", "SLSQP status",
                      "SLSQP objective", "SLSQP gap", "SLSQP iterations", "SLSQP s"], qrows), ""]
    lines += findings_slsqp(slsqp)
    # 5. paper numbers
    lines += ["## 5. The paper's numbers: 1.3316 s and 6.087 m", ""]
    src = {r["source"] for r in readings}
    n_proven = sum(r.get("status") == "optimal" for r in readings)
    lines += ["Best order per reading found by " + "; ".join(sorted(src))
              + f"; {n_proven} of {len(readings)} are proven optimal for the discretized "
              "problem (the others: the search's best, not proven). Nothing is tuned to "
              "match.", ""]
    prow = []
    for r in readings:
        prow.append([r["name"], str(r["order"]) if r["order"] else "none feasible found",
                     _f(r["T_convex"]), _f(r.get("T_rbf")), _f(r.get("T_rbf_rect")),
                     _f(r.get("length"), ".3f"),
                     _f(r["T_convex"] / PAPER_T if r["T_convex"] else None, ".2f"),
                     _f(r["length"] / PAPER_L if r.get("length") else None, ".2f")])
    lines += [_table(["reading", "best order found", "T convex/hull", "T rbf (true)",
                      "T rbf (rectangle)", "tool path (m)", "T / 1.3316", "L / 6.087"],
                     prow), ""]
    lines += findings_paper(readings)
    # 6. figures
    lines += ["## 6. The paper's Fig. 3-7 for the best order known", ""]
    if best:
        lines += [f"Reading: {best['name']}; order {best['order']} (0-based), "
                  f"T = {best['T_convex']:.4f} s (convex/hull, N = {setting.n_grid}), tool path "
                  f"{best['length']:.3f} m; found by {best['source']}.", ""]
        g = best.get("ga", {})
        fig4 = (f"Fig. 4: the paper's GA ({g.get('pop_size')} x {g.get('max_gen')}, seed "
                f"{g.get('seed')}) on the same problem, best T per generation: it ends at "
                f"{_f(g.get('duration'))} s, first reached at generation "
                f"{g.get('first_generation_at_best')} ({g.get('n_distinct')} distinct inner "
                f"solves, {_f(g.get('wall_time'), '.1f')} s); the exact search's optimum is "
                f"{best['T_convex']:.4f} s (the paper: best at generation 38)")
        for key, title in (("fig3", "Fig. 3: task points"), ("fig4", fig4),
                           ("fig5", "Fig. 5: traversal path"),
                           ("fig6", "Fig. 6: tool speed (convex and RBF)"),
                           ("fig7", "Fig. 7: joint torques (convex)"),
                           ("fig7_rbf", "Fig. 7 with the RBF profile")):
            if figs.get(key):
                lines += [f"{title}", "", f"![{title}]({figs[key].name})", ""]
    text = "\n".join(lines).replace("](", "](figures/")
    path = out / "report.md"
    path.write_text(text + "\n")
    return path


def findings_methods(summary, records, setting):
    out = ["Findings:", ""]
    s = summary
    pair = {}
    for r in records:
        if r["method"] in ("toppra/interpolation", "convex/interpolation") and r["T"]:
            pair.setdefault((r["variant"], r["order_label"]), {})[r["method"]] = r["T"]
    tr = [v["toppra/interpolation"] / v["convex/interpolation"] for v in pair.values()
          if len(v) == 2]
    if tr:
        out.append(f"- toppra against the convex optimum of the same discretized problem "
                   f"(interpolation scheme, same grid): T ratio median {statistics.median(tr):.4f}"
                   f", range {min(tr):.4f} – {max(tr):.4f} over {len(tr)} cases; "
                   + ("toppra is never faster by more than 1e-3."
                      if min(tr) >= 1 - 1e-3 else
                      f"toppra is faster in {sum(x < 1 - 1e-3 for x in tr)} cases."))
    pts = [k for k in ("convex/interpolation", "convex/collocation", "convex/midpoint")
           if k in s]
    if pts:
        out.append("- Point schemes that keep one (q', q'') per grid point or skip the interval "
                   "ends are faster but exceed the limits between grid points: worst use "
                   + ", ".join(f"`{k}` {s[k]['worst_max']:.2f}" for k in pts)
                   + f", against `convex/hull` {s[REF]['worst_max']:.4f}.")
    rk = [k for k in s if k.startswith("rbf")]
    if rk:
        best_k = min(rk, key=lambda k: s[k]["ratio_median"] if math.isfinite(
            s[k]["ratio_median"]) else 9e9)
        all_slower = all(s[k]["ratio_min"] >= 1 for k in rk if math.isfinite(s[k]["ratio_min"]))
        head = ("RBF is slower than convex/hull in every case and setting tried" if all_slower
                else "RBF is not always slower than convex/hull")
        out.append(f"- {head}: the best (delta, eps) here, `{best_k}`, has median T / T_hull "
                   f"{s[best_k]['ratio_median']:.3f} (range {s[best_k]['ratio_min']:.3f} – "
                   f"{s[best_k]['ratio_max']:.3f}, worst limit use up to "
                   f"{s[best_k]['worst_max']:.3f}; solved {s[best_k]['solved']} of the "
                   f"{s[best_k]['ref_solved']} cases convex/hull solved) and costs "
                   f"{s[best_k]['time_median'] * 1e3:.0f} ms per solve against "
                   f"{s[REF]['time_median'] * 1e3:.0f} ms for convex/hull.")
        fails = {k: s[k]["ref_solved"] - s[k]["solved"] for k in rk}
        bad = {k: v for k, v in fails.items() if v > 0}
        if bad:
            out.append("- RBF settings that found no profile where convex/hull did: "
                       + ", ".join(f"`{k}` {v} cases" for k, v in bad.items())
                       + " (a positive Gaussian sum cannot stay flat at eps near a rest point, "
                       "so large eps / delta forces slopes the torque limits forbid).")
        # lower bound vs min scheme
        below = 0
        tot = 0
        by_case = {}
        for r in records:
            if r["T"] is not None:
                by_case.setdefault((r["variant"], r["order_label"]), {})[r["method"]] = r["T"]
        for case in by_case.values():
            cmin = min((v for k, v in case.items() if k.startswith("convex/")), default=None)
            for k, v in case.items():
                if k.startswith("rbf") and cmin is not None:
                    tot += 1
                    below += v < cmin * (1 - 1e-6)
        out.append(f"- RBF's true time below the fastest convex scheme on the same grid: "
                   f"{below} of {tot} solved (case, RBF setting) pairs.")
    out.append("")
    return out


def findings_rbf(summary, start, setting):
    out = ["Findings:", ""]
    conv_b0 = float(start["convex"].b[0])
    rs = [(k, r) for k, r in start["rbf"].items() if r.success]
    if rs:
        capped = [(k, r) for k, r in rs if r.extra["start_accel_cap"] < conv_b0]
        out.append(
            "- With w >= 0 every Gaussian is positive, so a(0) = 0 forces "
            "sum_k w_k phi_k(0) = eps and caps the acceleration from rest at "
            "b(0) <= eps / (2 delta^2) (derivation in `toptour.topp.rbf`). Measured b(0) is "
            + ", ".join(f"{r.extra['start_accel']:.3g} (d={k[0]:g}, e={k[1]:g})" for k, r in rs)
            + f", against {conv_b0:.3g} for the convex optimum"
            + (f"; in {len(capped)} of {len(rs)} settings the cap itself is below the convex "
               "b(0)." if capped else "."))
        slow = [r.extra["start_accel"] / conv_b0 for _, r in rs]
        below_cap = all(r.extra["start_accel"] < 0.9 * r.extra["start_accel_cap"] for _, r in rs)
        head = "The start is slower than the cap alone predicts" if below_cap else "The start"
        out.append(f"- {head}: b(0) reaches "
                   f"{min(slow):.0%} – {max(slow):.0%} of the convex b(0). Weights near s = 0 "
                   "are bounded by eps / phi_k(0), so a(s) rises from 0 only as fast as "
                   "Gaussians whose tails are that small allow; larger eps and smaller delta "
                   "help, at the price of limit violations between grid points (small delta) "
                   "or infeasibility (large eps / delta).")
        ratio = [(r.duration / r.extra["rectangle_time"]) for _, r in rs]
        out.append(f"- The rectangle-rule objective (eq. 20) is {min(ratio) - 1:.1%} – "
                   f"{max(ratio) - 1:.1%} below the profile's true traversal time: the rule "
                   "underestimates int ds / sqrt(a) where a -> 0 at the rest points.")
    out.append("")
    return out


def findings_slsqp(slsqp):
    out = ["Findings:", ""]
    gaps = [(r["N"], r["slsqp"]["rect"] / r["cvxpy"]["rect"] - 1) for r in slsqp
            if r["slsqp"]["rect"] and r["cvxpy"]["rect"]]
    speed = [(r["N"], r["slsqp"]["time"] / r["cvxpy"]["time"]) for r in slsqp]
    if gaps:
        out.append("- SLSQP's objective gap to the CVXPY optimum of the same convex program: "
                   + ", ".join(f"N = {n}: {g:+.2e}" for n, g in gaps)
                   + ".")
        short = [r["N"] for r in slsqp if r["slsqp"]["status"] == "optimal" and r["slsqp"]["rect"]
                 and r["slsqp"]["rect"] > r["cvxpy"]["rect"] * (1 + 1e-5)]
        if short:
            out.append(f"- At N = {short} SLSQP reports success short of the optimum (gap "
                       "> 1e-5). The Gaussian basis is ill-conditioned (condition numbers of "
                       "the grid's Gaussian matrix below), and the objective's curvature is "
                       "concentrated where a -> 0 at the rest points.")
    fails = [r["N"] for r in slsqp if r["slsqp"]["status"] not in ("optimal", "inaccurate")]
    if fails:
        out.append(f"- SLSQP found no feasible point at N = {fails} (it reports the program "
                   "infeasible), though CVXPY solved the same program there.")
    for N, conds in cond_numbers():
        out.append(f"- Condition number of the Gaussian matrix phi_k(s_j) on the grid, N = {N}: "
                   + ", ".join(f"delta = {d:g} ds: {c:.1e}" for d, c in conds)
                   + " (1/eps_machine = 4.5e15).")
    out.append("- Time: SLSQP / CVXPY = " + ", ".join(f"N = {n}: {x:.1f}x" for n, x in speed)
               + ".")
    out.append("")
    return out


def cond_numbers(N: int = 200):
    s = np.linspace(0.0, 1.0, N + 1)
    out = []
    for d in (1, 2, 4):
        Phi = np.exp(-0.5 * ((s[:, None] - s[None, :]) * N / d) ** 2)
        out.append((d, float(np.linalg.cond(Phi))))
    return [(N, out)]


def findings_paper(readings):
    out = ["Findings:", ""]
    feas = [r for r in readings if r["T_convex"]]
    if feas:
        closest = min(feas, key=lambda r: abs(r["T_convex"] - PAPER_T))
        out.append(f"- No reading reproduces 1.3316 s: the closest best-found T is "
                   f"{closest['T_convex']:.4f} s ({closest['name']}), "
                   f"{closest['T_convex'] / PAPER_T:.2f}x the paper's."
                   if abs(closest["T_convex"] / PAPER_T - 1) > 0.02 else
                   f"- The reading {closest['name']} gives {closest['T_convex']:.4f} s, within 2% "
                   "of the paper's 1.3316 s.")
        lens = [r["length"] for r in feas if r.get("length")]
        out.append(f"- Tool path lengths of the best orders: {min(lens):.2f} – {max(lens):.2f} m "
                   f"against the paper's 6.087 m. The path is a Hermite spline in joint space "
                   "(eq. 5-7), whose tool path between points sweeps long arcs.")
        rect = [r for r in feas if r.get("T_rbf_rect")]
        if rect:
            out.append("- Reporting the RBF rectangle-rule objective instead of the true time "
                       "(a reading of what the paper printed) changes T by "
                       + ", ".join(f"{r['T_rbf_rect'] / r['T_rbf'] - 1:+.1%}" for r in rect[:4])
                       + (" ..." if len(rect) > 4 else "")
                       + (": not enough to explain the gap." if all(
                           r["T_rbf_rect"] > PAPER_T * 1.02 for r in rect) else "."))
    none = [r["name"] for r in readings if not r["T_convex"]]
    if none:
        out.append(f"- No feasible order found for: {', '.join(none)}.")
    out.append("")
    return out


# -- driver -----------------------------------------------------------------------------------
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
