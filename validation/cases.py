"""The validation suite's cases: problems, methods, runs, summaries."""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass

import numpy as np

import toptour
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


def cond_numbers(N: int = 200):
    s = np.linspace(0.0, 1.0, N + 1)
    out = []
    for d in (1, 2, 4):
        Phi = np.exp(-0.5 * ((s[:, None] - s[None, :]) * N / d) ** 2)
        out.append((d, float(np.linalg.cond(Phi))))
    return [(N, out)]


