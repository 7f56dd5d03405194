"""Inner-solve benchmark: toptour's convex solve vs toppra (and copp-py if installed).

Per-order evaluation time (path + coefficients + solve) on the paper example (textbook model,
elbow +1, rest to rest, torque limits +-140 N·m), for random orders, side by side in one
process, on the same path and grid. Each order is run by every method in turn (interleaved),
``--reps`` passes after a warm-up; the table gives medians over all orders and passes, and the
ratio to toppra's median on the same N.

    python benchmarks/inner.py                 # N = 100 200 400 1000, 20 orders, 3 passes
    python benchmarks/inner.py --n-grid 200 --orders 30 --reps 5

copp-py (``pip install copp-py``) is optional: its Clarabel SOCP and its reachability analysis
get the same path-dynamics coefficients (computed by toptour on the grid, single-valued at
knots, timed as part of their evaluation) and impose them as toppra's Interpolation scheme does.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

import toptour
from toptour.path import make_grid

try:
    import copp_py as copp
except ImportError:  # optional peer
    copp = None


def copp_solver(kind: str):
    """A function (problem, order, N) -> (duration) running copp-py on the same grid."""

    def run(prob, order, N):
        timing = prob.timing(order)
        grid = make_grid(timing.path.knots, N)
        # single-valued path data per grid point: the right-hand segment at knots
        seg = np.append(grid.segment, grid.segment[-1])
        _, _, _, m, c, g = timing.path_data(grid.s, seg)
        lo, hi = prob.limits.torque
        robot = copp.Robot(prob.robot.n_dof, capacity=N + 1)
        robot.append_s(grid.s)
        cons = robot.constraints
        cons.add_constraint_2nd(c, m, hi - g, 0)
        cons.add_constraint_2nd(c, m, lo - g, 0, is_negative=True)
        if kind == "socp":
            problem = copp.solver.copp2_socp.Problem(robot, [copp.objective.Time(1.0)],
                                                     idx_s_interval=(0, N),
                                                     a_boundary=(0.0, 0.0))
            a = copp.solver.copp2_socp.solve(problem, copp.solver.copp2_socp.Options())
        else:
            problem = copp.solver.topp2_ra.Problem(cons, idx_s_interval=(0, N),
                                                   a_boundary=(0.0, 0.0))
            a = copp.solver.topp2_ra.solve(problem, copp.solver.topp2_ra.Options())
        return float(toptour.result.interval_times(grid.s, np.maximum(a, 0.0))[-1])

    return run


def toptour_solver(method: str, scheme: str):
    def run(prob, order, N):
        return prob.evaluate(order, method=method, n_grid=N, scheme=scheme).duration

    return run


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n-grid", type=int, nargs="+", default=[100, 200, 400, 1000])
    ap.add_argument("--orders", type=int, default=20)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    prob = toptour.paper_example()
    rng = np.random.default_rng(args.seed)
    orders = [rng.permutation(prob.n_points) for _ in range(args.orders)]
    methods = {
        "toptour convex (hull, default)": toptour_solver("convex", "hull"),
        "toptour convex (interpolation)": toptour_solver("convex", "interpolation"),
        "toppra (interpolation)": toptour_solver("toppra", "interpolation"),
    }
    if copp is not None:
        methods["copp-py SOCP (interpolation)"] = copp_solver("socp")
        methods["copp-py RA (interpolation)"] = copp_solver("ra")
    print(f"# inner benchmark: paper example, {args.orders} random orders x {args.reps} passes,"
          f" python {platform.python_version()}, {os.cpu_count()} cores,"
          f" copp-py {'yes' if copp else 'not installed'}")
    ref_name = "toppra (interpolation)"
    for N in args.n_grid:
        for fn in methods.values():  # warm-up: imports, compiled patterns
            fn(prob, orders[0], N)
        times = {name: [] for name in methods}
        durs = {name: [] for name in methods}
        for _ in range(args.reps):
            for order in orders:
                for name, fn in methods.items():
                    t0 = time.perf_counter()
                    T = fn(prob, order, N)
                    times[name].append(time.perf_counter() - t0)
                    durs[name].append(T)
        ref = statistics.median(times[ref_name])
        base = np.array(durs["toptour convex (interpolation)"])
        print(f"\nN = {N}")
        print(f"| {'method':32s} | median ms | x toppra | T vs convex(interp.) median/max |")
        print(f"|{'-' * 34}|-----------|----------|---------------------------------|")
        for name in methods:
            med = statistics.median(times[name]) * 1e3
            rel = np.array(durs[name]) / base - 1
            print(f"| {name:32s} | {med:9.2f} | {med / (ref * 1e3):8.2f} | "
                  f"{np.median(rel):+.2e} / {np.max(np.abs(rel)):.2e}        |")


if __name__ == "__main__":
    main()
