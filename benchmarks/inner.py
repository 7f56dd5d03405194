"""Inner-solve benchmark: toptour's convex solve vs toppra (and copp-py if installed).

Per-order evaluation time (path + coefficients + solve) on the paper example (textbook model,
elbow +1, rest to rest, torque limits +-140 N·m), for random orders, side by side in one
process, on the same path and grid. Each order is run by every method in turn (interleaved),
``--reps`` passes after a warm-up; the table gives medians over all orders and passes, and the
ratio to toppra's median on the same N.

    python benchmarks/inner.py                 # N = 100 200 400 1000, 20 orders, 3 passes
    python benchmarks/inner.py --n-grid 200 --orders 30 --reps 5
    python benchmarks/inner.py --robot six-axis --n-grid 200 1000   # the UR5-like arm

``--robot six-axis`` (needs pinocchio, extra ``[urdf]``) runs the six-axis drilling example
(:func:`toptour.six_axis_example`: torque and joint speed limits from the URDF, 1 m/s tool speed)
and also reports the share of each method's time spent in the robot's dynamics
(``path_dynamics`` for toptour, toppra's per-point ``inverse_dynamics`` calls for toppra), and
the cost of three ways to get the path-dynamics coefficients m, c, g on one order's grid.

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
from toptour.topp import registry as topp_registry
from toptour.topp.grid import make_grid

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
        m, c, g = timing.path_data(grid.s, seg).dynamics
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
        return float(toptour.topp.result.interval_times(grid.s, np.maximum(a, 0.0))[-1])

    return run


def toptour_solver(method: str, scheme: str):
    def run(prob, order, N):
        return prob.evaluate(order, method=method, n_grid=N, scheme=scheme).duration

    return run


def uncertified_solver(method: str, scheme: str):
    """The same solve without the a-posteriori certificate (:mod:`toptour.topp.certify`):
    path, rows and the solver's own answer only, to show what the certificate costs."""
    entry = topp_registry.get(method)
    opts = entry.make_options({})

    def run(prob, order, N):
        disc = prob.timing(order).discretize(N, scheme)
        return entry.solve_discretization(disc, opts).duration

    return run


def batched_per_order(prob, orders, N, reps):
    """Median time per order (s) when all ``orders`` are timed in one call (the worker task
    of a search, :func:`toptour.tour.evaluator.solve_tours`: :mod:`toptour.topp.batch`), and
    the durations."""
    from toptour.topp.registry import InnerSettings
    from toptour.tour.evaluator import WorkerState, solve_tours
    from toptour.tour.nodes import NodeSet

    state = WorkerState(problem=prob, inner=InnerSettings.create("convex", N, "hull"),
                        nodes=NodeSet.of(prob))
    tours = [tuple(int(i) for i in o) for o in orders]
    solve_tours(state, tours)  # warm-up
    per = []
    for _ in range(reps):
        t0 = time.perf_counter()
        answers = solve_tours(state, tours)
        per.append((time.perf_counter() - t0) / len(tours))
    return statistics.median(per), np.array([a.duration for a in answers])


class DynamicsTimer:
    """Wraps a robot's ``path_dynamics`` and ``inverse_dynamics`` to add up their time (s)."""

    def __init__(self, robot):
        self.robot = robot
        self.total = 0.0
        for name in ("path_dynamics", "inverse_dynamics"):
            setattr(robot, name, self._timed(getattr(robot, name)))

    def _timed(self, fn):
        def run(*args, **kwargs):
            if self._inside:
                return fn(*args, **kwargs)
            self._inside = True
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total += time.perf_counter() - t0
                self._inside = False

        return run

    _inside = False


def dynamics_variants(prob, order, N, reps=5):
    """Median time (ms) of four ways to get m, c, g at the hull scheme's 3N points."""
    import pinocchio as pin

    timing = prob.timing(order)
    grid = make_grid(timing.path.knots, N)
    s = np.concatenate([grid.s[:-1], grid.s[1:], 0.5 * (grid.s[:-1] + grid.s[1:])])
    seg = np.tile(grid.segment, 3)
    q, dq, ddq = timing.path.evaluate(s, segment=seg)
    robot = prob.robot
    model, data = robot.model, robot.data
    zero = np.zeros(robot.n_dof)
    K = q.shape[0]

    def used():
        return robot.path_dynamics(q, dq, ddq)

    def batched():
        bodies, robot._bodies = robot._bodies, None  # pinocchio's batched RNEA
        try:
            return robot.path_dynamics(q, dq, ddq)
        finally:
            robot._bodies = bodies

    def loop_rnea():
        g = np.array([pin.rnea(model, data, q[k], zero, zero) for k in range(K)])
        m = np.array([pin.rnea(model, data, q[k], zero, dq[k]) for k in range(K)]) - g
        c = np.array([pin.rnea(model, data, q[k], dq[k], ddq[k]) for k in range(K)]) - g
        return m, c, g

    def loop_crba():
        g = np.array([pin.computeGeneralizedGravity(model, data, qk) for qk in q])
        M = np.array([pin.crba(model, data, qk) for qk in q])
        M = np.triu(M) + np.transpose(np.triu(M, 1), (0, 2, 1))
        m = np.einsum("kij,kj->ki", M, dq)
        c = np.array([pin.rnea(model, data, q[k], dq[k], ddq[k]) for k in range(K)]) - g
        return m, c, g

    ref = batched()
    out = {}
    compiled = getattr(robot, "_bodies", None) is not None
    for name, fn in (("compiled serial-chain RNEA, 3 passes in one loop"
                      + (" [used]" if compiled else " (not available)"), used),
                     ("3 batched RNEA passes (rneaInParallel, 1 thread)"
                      + ("" if compiled else " [used]"), batched),
                     ("Python loop: 3 x pinocchio.rnea per point", loop_rnea),
                     ("Python loop: gravity + crba (m = M q') + rnea", loop_crba)):
        res = fn()
        err = max(float(np.abs(a - b).max()) for a, b in zip(res, ref, strict=True))
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        out[name] = (statistics.median(ts) * 1e3, err)
    return q.shape[0], out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", choices=("paper", "six-axis"), default="paper")
    ap.add_argument("--n-grid", type=int, nargs="+", default=[100, 200, 400, 1000])
    ap.add_argument("--orders", type=int, default=20)
    ap.add_argument("--orders-large", type=int, default=5,
                    help="orders used for N > 1000 (each solve is slow there)")
    ap.add_argument("--reps", type=int, default=7, help="passes over the orders (>= 7)")
    ap.add_argument("--scaling", action="store_true",
                    help="N = 100 200 400 800 1600 3200 and the fitted exponent of time ~ N^p")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.scaling:
        args.n_grid = [100, 200, 400, 800, 1600, 3200]

    six = args.robot == "six-axis"
    prob = toptour.six_axis_example() if six else toptour.paper_example()
    rng = np.random.default_rng(args.seed)
    orders = [rng.permutation(prob.n_points) for _ in range(args.orders)]
    methods = {
        "toptour convex (hull, default)": toptour_solver("convex", "hull"),
        "toptour ipm (hull, uncertified)": uncertified_solver("ipm", "hull"),
        "toptour clarabel (hull)": toptour_solver("clarabel", "hull"),
        "toptour convex (interpolation)": toptour_solver("convex", "interpolation"),
        "toppra (interpolation)": toptour_solver("toppra", "interpolation"),
    }
    if copp is not None and not six:  # copp-py here gets torque rows only
        methods["copp-py SOCP (interpolation)"] = copp_solver("socp")
        methods["copp-py RA (interpolation)"] = copp_solver("ra")
    timer = DynamicsTimer(prob.robot) if six else None
    what = ("six-axis example (UR5-like, 10 holes, URDF torque + speed limits, 1 m/s tool)"
            if six else "paper example")
    print(f"# inner benchmark: {what}, {args.orders} random orders x {args.reps} passes,"
          f" python {platform.python_version()}, {os.cpu_count()} cores,"
          f" copp-py {'yes' if copp and not six else 'not used'}")
    ref_name = "toppra (interpolation)"
    medians = {name: [] for name in methods}
    for N in args.n_grid:
        use = orders if N <= 1000 else orders[: args.orders_large]
        for fn in methods.values():  # warm-up: imports, compiled patterns
            fn(prob, orders[0], N)
        times = {name: [] for name in methods}
        durs = {name: [] for name in methods}
        dyn = {name: 0.0 for name in methods}
        for _ in range(args.reps):
            for order in use:
                for name, fn in methods.items():
                    d0 = timer.total if timer else 0.0
                    t0 = time.perf_counter()
                    T = fn(prob, order, N)
                    times[name].append(time.perf_counter() - t0)
                    durs[name].append(T)
                    if timer:
                        dyn[name] += timer.total - d0
        ref = statistics.median(times[ref_name])
        base = np.array(durs["toptour convex (interpolation)"])
        print(f"\nN = {N} ({len(use)} orders x {args.reps} passes)")
        dyn_head = " dynamics share |" if six else ""
        print(f"| {'method':32s} | median ms | x toppra | T vs convex(interp.) median/max |"
              + dyn_head)
        print(f"|{'-' * 34}|-----------|----------|---------------------------------|"
              + ("----------------|" if six else ""))
        for name in methods:
            med = statistics.median(times[name]) * 1e3
            medians[name].append(med)
            rel = np.array(durs[name]) / base - 1
            share = f" {dyn[name] / sum(times[name]):14.1%} |" if six else ""
            print(f"| {name:32s} | {med:9.2f} | {med / (ref * 1e3):8.2f} | "
                  f"{np.median(rel):+.2e} / {np.max(np.abs(rel)):.2e}        |" + share)
        per, T_b = batched_per_order(prob, use, N, args.reps)
        T_d = np.array(durs["toptour convex (hull, default)"][:len(use)])
        fin = np.isfinite(T_d)
        diff = np.max(np.abs(T_b[fin] / T_d[fin] - 1)) if fin.any() else 0.0
        same = bool(np.array_equal(np.isfinite(T_b), fin))
        print(f"default, the {len(use)} orders timed in one call (a search worker's task, "
              f"toptour.topp.batch): {per * 1e3:.2f} ms per order = {per / ref:.2f}x toppra; "
              f"T vs one at a time: max rel diff {diff:.1e}, same feasibility: {same}")
    if len(args.n_grid) >= 2:
        logn = np.log(np.array(args.n_grid, dtype=float))
        print(f"\nfitted exponent p of time ~ N^p over N = {args.n_grid[0]}..{args.n_grid[-1]}:")
        for name, meds in medians.items():
            p = np.polyfit(logn, np.log(meds), 1)[0]
            print(f"  {name:32s} p = {p:.2f}")
    if six:
        for N in args.n_grid:
            K, res = dynamics_variants(prob, orders[0], N)
            print(f"\nm, c, g at the hull scheme's {K} points (N = {N}), median of 5:")
            for name, (ms, err) in res.items():
                print(f"  {name:58s} {ms:8.2f} ms  (max diff {err:.1e} N·m)")


if __name__ == "__main__":
    main()
