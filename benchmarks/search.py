"""Tour search on the paper's example: every searcher over several seeds.

Problems: section 4's example (textbook model, elbow +1, |tau| <= 140 N·m, N = 200), rest to
rest, and with the paper's 2 m/s tool speed at every interior point. For each searcher and
seed: best T, status (proven or not), order evaluations (requests and distinct inner
solves), evaluations until the best-known T (the least T over all runs) was first reached,
and wall time. Then the exact search with both elbow branches allowed per point (a
generalized TSP), against one fixed branch, and the tool path length of the best orders.

Run (timings depend on the machine's load; 2 workers by default)::

    python benchmarks/search.py                       # everything, 5 seeds
    python benchmarks/search.py --seeds 2 --methods exact,ga --no-configs
    python benchmarks/search.py --json search.json    # also write every run as JSON

``--scale``: the scalable search on seeded large instances
(:func:`toptour.examples.random_planar_example`, :func:`~toptour.examples.
random_six_axis_example`): planar n = 50, 100, 200 random points rest to rest and with 0.5 m/s
knot speeds, the six-axis arm with 50 holes (one configuration per hole, and every IK branch).
Each case runs in a fresh process (so its peak memory is its own): the searcher with its time
limit (60 s up to 100 points, 300 s for 200, 120 s for the six-axis arm), then the reference,
the same searcher with ``--ref-factor`` times the time (default 10); reported: T, the lower
bound and gap, moves per second, wall time, peak RSS of the main process and of the largest
worker, and T against the reference::

    python benchmarks/search.py --scale --out scale.jsonl
    python benchmarks/search.py --scale --cases planar-50-rest,six-50 --ref-factor 3
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

import toptour
from toptour._util import plain

#: searcher name -> keyword arguments of toptour.search
SEARCHERS = {
    "ga": dict(method="ga"),  # the paper's GA: 40 x 100
    "local": dict(method="local", surrogate="joint"),
    "local(segment)": dict(method="local", surrogate="segment"),
    "ga+local": dict(method="ga+local"),
    "exact": dict(method="exact"),
}


def evals_to(res, target: float):
    """Order evaluations (requests) until T <= target (1e-6 relative), or None."""
    for n_eval, _, T in res.extra.get("improvements", []):
        if T <= target * (1 + 1e-6):
            return n_eval
    return None


def run(problems, methods, seeds, workers, n_grid):
    rows = []
    for pname, prob in problems.items():
        for m in methods:
            for seed in seeds:
                t0 = time.perf_counter()
                res = toptour.search(prob, seed=seed, n_grid=n_grid, workers=workers,
                                     progress=False, **SEARCHERS[m])
                wall = time.perf_counter() - t0
                rows.append({"problem": pname, "searcher": m, "seed": seed,
                             "T": res.duration, "status": res.status, "gap": res.gap,
                             "order": res.order, "evaluations": res.n_evaluations,
                             "distinct": res.n_distinct, "infeasible": res.n_infeasible,
                             "segment_solves": res.extra.get("segment_solves", 0),
                             "wall": wall, "res": res})
                print(f"  {pname:6s} {m:15s} seed {seed}: T = {res.duration:.6g} s "
                      f"({res.status}), {res.n_evaluations} evals "
                      f"({res.n_distinct} distinct), {wall:.1f} s", flush=True)
    return rows


def fmt(x, spec=".4f"):
    if x is None:
        return "-"
    if isinstance(x, float) and not np.isfinite(x):
        return "inf"
    return format(x, spec)


def summarize(rows, problems):
    best = {p: min(r["T"] for r in rows if r["problem"] == p) for p in problems}
    for r in rows:
        r["evals_to_best"] = evals_to(r["res"], best[r["problem"]])
    print("\n| problem | searcher | seeds | best T (s) | median T | worst T | reached best-known "
          "| median evals to best-known | median distinct | median wall (s) | status |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for p in problems:
        for m in dict.fromkeys(r["searcher"] for r in rows):
            rs = [r for r in rows if r["problem"] == p and r["searcher"] == m]
            if not rs:
                continue
            Ts = [r["T"] for r in rs]
            hit = [r["evals_to_best"] for r in rs if r["evals_to_best"] is not None]
            med_hit = statistics.median(hit) if hit else None
            statuses = ",".join(sorted({r["status"] for r in rs}))
            seg = rs[0]["segment_solves"]
            evals = f"{fmt(med_hit, '.0f')}" + (f" (+{seg} segment solves)" if seg else "")
            print(f"| {p} | {m} | {len(rs)} | {fmt(min(Ts))} | {fmt(statistics.median(Ts))} "
                  f"| {fmt(max(Ts))} | {len(hit)}/{len(rs)} | {evals} "
                  f"| {statistics.median(r['distinct'] for r in rs):.0f} "
                  f"| {statistics.median(r['wall'] for r in rs):.1f} | {statuses} |")
    return best


def report_best(rows, problems):
    print("\nBest orders (0-based; index 0 is s = 0.18):")
    for p, prob in problems.items():
        r = min((r for r in rows if r["problem"] == p), key=lambda r: r["T"])
        if not np.isfinite(r["T"]):
            print(f"  {p}: no feasible order found")
            continue
        length = prob.timing(r["order"]).tool_path_length()
        proven = [x for x in rows if x["problem"] == p and x["status"] == "optimal"]
        print(f"  {p}: T = {r['T']:.6f} s, tool path {length:.4f} m, order {r['order']} "
              f"({'proven optimal by exact search' if proven else 'not proven'})")


def configs_study(n_grid, workers, knot_speeds=(None, 2.0)):
    print("\nBoth elbow branches allowed per point (exact search, generalized TSP):")
    out = []
    for ks in knot_speeds:
        one = toptour.search(toptour.paper_example(knot_speed=ks), method="exact",
                             n_grid=n_grid, workers=workers, progress=False)
        both_prob = toptour.paper_example(elbow="both", knot_speed=ks)
        t0 = time.perf_counter()
        both = toptour.search(both_prob, method="exact", n_grid=n_grid, workers=workers,
                              progress=False)
        wall = time.perf_counter() - t0
        gain = (one.duration - both.duration) / one.duration
        name = "rest" if ks is None else f"{ks:g} m/s"
        length = both_prob.timing(both.order, both.configs).tool_path_length() \
            if both.success else float("nan")
        print(f"  {name}: elbow +1 only T = {one.duration:.6f} s; both branches T = "
              f"{both.duration:.6f} s ({both.status}, gap {fmt(both.gap, '.2g')}), gain "
              f"{100 * gain:.2f}%, order {both.order}, configs {both.configs} "
              f"(1 = elbow -1), tool path {length:.4f} m; "
              f"{both.extra.get('segment_solves')} segment solves, {wall:.0f} s")
        out.append({"knot_speed": ks, "one": one.to_dict(), "both": both.to_dict(),
                    "gain": gain, "wall": wall})
    return out


#: --scale cases: name -> (problem factory keyword arguments, time limit (s))
SCALE_CASES = {
    "planar-50-rest": (dict(kind="planar", n=50), 60.0),
    "planar-50-knot": (dict(kind="planar", n=50, knot_speed=0.5), 60.0),
    "planar-100-rest": (dict(kind="planar", n=100), 60.0),
    "planar-100-knot": (dict(kind="planar", n=100, knot_speed=0.5), 60.0),
    "six-50": (dict(kind="six", n=50), 120.0),
    "planar-200-rest": (dict(kind="planar", n=200), 300.0),
    "planar-200-knot": (dict(kind="planar", n=200, knot_speed=0.5), 300.0),
    "six-50-all": (dict(kind="six", n=50, configurations="all"), 120.0),
}


def scale_problem(kind, n, knot_speed=None, configurations="closest", seed=0):
    from toptour.examples import random_planar_example, random_six_axis_example

    if kind == "planar":
        return random_planar_example(n, seed=seed, knot_speed=knot_speed)
    return random_six_axis_example(n, seed=seed, configurations=configurations)


def scale_one(case: str, time_limit: float, method: str, workers: int) -> dict:
    """One run of one --scale case in this process (called in a fresh subprocess)."""
    import resource

    spec, _ = SCALE_CASES[case]
    prob = scale_problem(**spec)
    t0 = time.perf_counter()
    res = toptour.search(prob, method=method, workers=workers, time_limit=time_limit,
                         progress=False)
    wall = time.perf_counter() - t0
    ex = res.extra
    moves = ex.get("move_values", 0)
    return {"case": case, "method": method, "time_limit": time_limit, "T": res.duration,
            "status": res.status, "lower_bound": res.lower_bound, "gap": res.gap,
            "bound": ex.get("bound"),
            # the start's T; with knot speeds an infeasible start is a penalized sum (>= 1e4)
            "start_T": (res.history[0]["best"] if res.history[0]["best"] < 1e4 else float("inf"))
            if res.history else None,
            "moves": moves, "moves_per_s": moves / wall, "full_solves": res.n_distinct,
            "wall": wall, "incremental": ex.get("incremental"), "n_points": prob.n_points,
            "n_nodes": int(sum(prob.n_configurations)),
            "rss_main_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "rss_worker_mib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
            "order": res.order, "configs": res.configs}


def scale_study(cases, method, workers, ref_factor, out):
    import subprocess
    import sys

    rows = []
    for case in cases:
        _, tl = SCALE_CASES[case]
        pair = {}
        for label, limit in (("run", tl), ("ref", tl * ref_factor)):
            if limit <= 0:
                continue
            cmd = [sys.executable, __file__, "--scale-one", case, "--time-limit", str(limit),
                   "--method", method, "--workers", str(workers)]
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if proc.returncode != 0:
                print(f"  {case} {label}: failed\n{proc.stderr[-2000:]}", flush=True)
                continue
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            r["label"] = label
            r["T"] = float("inf") if r["T"] is None else r["T"]  # JSON null is inf
            pair[label] = r
            print(f"  {case} {label} ({limit:.0f} s): T = {fmt(r['T'], '.6g')} s "
                  f"({r['status']}), gap "
                  f"{fmt(r['gap'], '.3f')} ({r['bound']}), start {fmt(r['start_T'], '.5g')}, "
                  f"{r['moves_per_s']:.0f} moves/s, wall {r['wall']:.0f} s, RSS "
                  f"{r['rss_main_mib']:.0f} + {r['rss_worker_mib']:.0f} MiB", flush=True)
            if out:
                with open(out, "a") as fh:
                    fh.write(json.dumps(plain(r)) + "\n")
        rows.append(pair)
    print("\n| case | points (nodes) | time limit (s) | start T (s) | T (s) | lower bound (s) | "
          "gap | moves/s | wall (s) | peak RSS main + worker (MiB) | reference T (s) "
          "(limit) | T / reference |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for pair in rows:
        r = pair.get("run")
        if r is None:
            continue
        ref = pair.get("ref")
        ratio = (r["T"] / ref["T"]) if ref and np.isfinite(ref["T"]) else None
        print(f"| {r['case']} | {r['n_points']} ({r['n_nodes']}) | {r['time_limit']:.0f} "
              f"| {fmt(r['start_T'])} | {fmt(r['T'])} | {fmt(r['lower_bound'])} "
              f"| {fmt(r['gap'], '.3f')} | {r['moves_per_s']:.0f} | {r['wall']:.0f} "
              f"| {r['rss_main_mib']:.0f} + {r['rss_worker_mib']:.0f} "
              f"| {fmt(ref['T']) if ref else '-'} ({ref['time_limit']:.0f} s) "
              f"| {fmt(ratio)} |" if ref else
              f"| {r['case']} | {r['n_points']} ({r['n_nodes']}) | {r['time_limit']:.0f} "
              f"| {fmt(r['start_T'])} | {fmt(r['T'])} | {fmt(r['lower_bound'])} "
              f"| {fmt(r['gap'], '.3f')} | {r['moves_per_s']:.0f} | {r['wall']:.0f} "
              f"| {r['rss_main_mib']:.0f} + {r['rss_worker_mib']:.0f} | - | - |")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", action="store_true", help="the scalable search on large "
                    "seeded instances (see the docstring)")
    ap.add_argument("--cases", default=",".join(SCALE_CASES), help="--scale cases")
    ap.add_argument("--ref-factor", type=float, default=10.0,
                    help="--scale: reference run time / run time (0: none)")
    ap.add_argument("--method", default="scalable", help="--scale: the searcher")
    ap.add_argument("--out", help="--scale: append every run as a JSON line to this file")
    ap.add_argument("--scale-one", help=argparse.SUPPRESS)
    ap.add_argument("--time-limit", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--n-grid", type=int, default=200)
    ap.add_argument("--methods", default=",".join(SEARCHERS))
    ap.add_argument("--problems", default="rest,2m/s")
    ap.add_argument("--no-configs", action="store_true", help="skip the both-branches study")
    ap.add_argument("--json", help="write all runs to this JSON file")
    args = ap.parse_args()
    if args.scale_one:
        print(json.dumps(plain(scale_one(args.scale_one, args.time_limit, args.method,
                                         args.workers))))
        return
    if args.scale:
        print(f"--scale: method {args.method}, {args.workers} workers, reference "
              f"{args.ref_factor:g}x the time")
        scale_study(args.cases.split(","), args.method, args.workers, args.ref_factor,
                    args.out)
        return
    all_problems = {"rest": toptour.paper_example(),
                    "2m/s": toptour.paper_example(knot_speed=2.0)}
    problems = {k: all_problems[k] for k in args.problems.split(",")}
    methods = args.methods.split(",")
    print(f"paper example, textbook model, elbow +1, N = {args.n_grid}, "
          f"{args.workers} workers, seeds 0..{args.seeds - 1}")
    rows = run(problems, methods, range(args.seeds), args.workers, args.n_grid)
    summarize(rows, problems)
    report_best(rows, problems)
    conf = [] if args.no_configs else configs_study(args.n_grid, args.workers)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(plain({"runs": [{**{k: v for k, v in r.items() if k != "res"},
                                        "result": r["res"].to_dict()} for r in rows],
                              "configurations": conf}), fh, indent=1)


if __name__ == "__main__":
    main()
