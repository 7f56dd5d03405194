"""Path shape optimisation benchmark: families, dual gradient, optimisers, phase 1, six axes,
and order + shape ranking.

Paper example (textbook model, elbow +1, torque limits +-140 N·m, N = 200, scheme "hull"):
``ORDER`` rest to rest (the proven-best order for the paper's path, 1.6679 s) and, with the
paper's 2 m/s knot speeds, ``ORDER_KS`` (the proven-best order for the paper's path, 2.1318 s).

    python benchmarks/shape.py families            # T per family / freedom, both orders
    python benchmarks/shape.py gradient            # dual gradient vs finite differences; cost
    python benchmarks/shape.py optimizers          # trust region vs L-BFGS vs scipy (2 s)
    python benchmarks/shape.py phase1              # random knot-speed orders (paper path fails)
    python benchmarks/shape.py six-axis            # the UR5-like example, one 10-point order
    python benchmarks/shape.py orders              # how many fixed-shape-best orders to refine
    python benchmarks/shape.py all

Times are wall-clock and process CPU seconds in this process (single-threaded: Clarabel holds
the GIL); other processes on the machine inflate wall time, so both are printed; medians over
``--reps`` runs where a time is the result.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import numpy as np

import toptour
from toptour.shape.families import FAMILIES
from toptour.shape.gradient import central_difference
from toptour.shape.optimize import objective, optimize_shape

ORDER = [1, 2, 6, 7, 0, 3, 5, 8, 10, 9, 4]
ORDER_KS = [4, 3, 5, 9, 10, 8, 0, 7, 1, 2, 6]
CASES = {"rest": (None, ORDER), "ks2": (2.0, ORDER_KS)}


def _timed(fn, *a, **k):
    w, c = time.perf_counter(), time.process_time()
    out = fn(*a, **k)
    return out, time.perf_counter() - w, time.process_time() - c


def _check_2n(res, n_grid):
    """T of the returned path on a grid twice as fine (every interval halved), solved by the
    package's ``solve_convex``: a shape that only fits its own grid would show here."""
    from toptour.path import Grid
    from toptour.topp.convex import solve_convex

    g = res.discretization.grid
    s = np.sort(np.concatenate([g.s, 0.5 * (g.s[:-1] + g.s[1:])]))
    fine = Grid(s=s, segment=np.repeat(g.segment, 2), knot_index=2 * g.knot_index)
    r = solve_convex(res.discretization.timing.discretize_on(fine, res.scheme))
    return r.duration if r.success else float("inf")


def families(args):
    print(f"{'case':5} {'family':12} {'budget':>8} {'T (s)':>8} {'vs paper':>9} {'its':>4} "
          f"{'solves':>6} {'wall':>6} {'cpu':>6} {'worst':>7} {'T fine':>8}")
    for case, (ks, order) in CASES.items():
        prob = toptour.paper_example(knot_speed=ks)
        T0 = prob.evaluate(order).duration
        for preset in ("uniform", "chord", "centripetal"):
            r = optimize_shape(prob, order, shape=preset, n_grid=args.n_grid)
            T = r.duration
            worst = r.limit_ratios()["worst"] if r.success else float("nan")
            print(f"{case:5} {'=' + preset:12} {'-':>8} {T:8.4f} {100 * (T / T0 - 1):8.1f}% "
                  f"{'':>4} {1:6d} {'':>6} {'':>6} {worst:7.4f} {'':>8}")
        fams = args.families or list(FAMILIES)
        for fam in fams:
            for label, kw in (("2s", dict(time_limit=args.time_limit, max_iter=10_000)),
                              ("25it", dict(max_iter=25, ftol=0.0)),
                              (f"{args.converge_iter}it",
                               dict(max_iter=args.converge_iter, ftol=1e-7))):
                if label == "2s" and args.skip_budget:
                    continue
                r, wall, cpu = _timed(optimize_shape, prob, order, family=fam,
                                      n_grid=args.n_grid, **kw)
                rep = r.extra["shape"]
                T = r.duration
                worst = r.limit_ratios()["worst"] if r.success else float("nan")
                t2 = _check_2n(r, args.n_grid) if r.success else float("inf")
                print(f"{case:5} {fam:12} {label:>8} {T:8.4f} {100 * (T / T0 - 1):8.1f}% "
                      f"{rep['iterations']:4d} {rep['solves']:6d} {wall:6.2f} {cpu:6.2f} "
                      f"{worst:7.4f} {t2:8.4f}", flush=True)


def gradient(args):
    print("dual gradient vs central differences of re-solved T, 10 components (the 5 "
          "largest |g|, 5 random): the largest step in (1e-3, 3e-4, 1e-4) of the scaled "
          "variables whose one-sided differences agree within 1e-3 (a stable active set); "
          "max relative error over those with |fd| >= 1e-2 max|g|; kinks: components with "
          "no stable step")
    print(f"{'case':5} {'family':10} {'n_x':>4} {'max rel err':>12} {'kinks':>5} "
          f"{'grad ms':>8} "
          f"{'discs':>6} {'solve ms':>9} {'naive ms':>9} {'FD-resolve ms':>14}")
    rng = np.random.default_rng(0)
    for case, (ks, order) in CASES.items():
        prob = toptour.paper_example(knot_speed=ks)
        for fam in ("cubic", "quintic", "quintic-c2", "magnitude"):
            obj = objective(prob, order, fam, n_grid=args.n_grid)
            x = obj.family.x0 + (0.03 * rng.standard_normal(obj.family.n_params)
                                 if ks is None else 0.0)
            tr = obj.time(x)
            g = obj.gradient(tr)
            # cost: gradient, solve, naive (one discretization per variable), FD by re-solve
            reps = []
            d0 = obj.count.discretizations
            for _ in range(args.reps):
                _, w, _ = _timed(obj.gradient, tr)
                reps.append(w)
            n_disc = (obj.count.discretizations - d0) // args.reps
            t_grad = statistics.median(reps)
            t_solve = statistics.median(_timed(obj.time, x)[1] for _ in range(args.reps))
            t_disc = statistics.median(_timed(obj.discretize, tr.theta)[1]
                                       for _ in range(args.reps))
            n_theta = tr.theta.flat().size
            big = np.argsort(-np.abs(g))[:5]
            idx = np.unique(np.concatenate([big, rng.choice(x.size, 5, replace=False)]))
            worst = 0.0
            kinks = 0
            for j in idx:
                fd = central_difference(obj, x, g, j)
                if fd is None:
                    kinks += 1
                elif abs(fd) >= 1e-2 * np.abs(g).max():
                    worst = max(worst, abs(g[j] - fd) / abs(fd))
            print(f"{case:5} {fam:10} {x.size:4d} {worst:12.2e} {kinks:5d} {1e3 * t_grad:8.1f} "
                  f"{n_disc:6d} {1e3 * t_solve:9.1f} {1e3 * n_theta * t_disc:9.1f} "
                  f"{1e3 * 2 * x.size * t_solve:14.1f}", flush=True)
    print("naive: one discretization per theta_s component (no colouring); FD-resolve: two "
          "inner solves per variable")


def _scipy_run(obj, method, time_limit, max_iter):
    """scipy.optimize.minimize on the dual gradient; infeasible points get 10 T_start (a
    wall) and the best feasible point seen is kept, as the brief's acceptance rule asks."""
    from scipy.optimize import minimize

    x0 = obj.family.x0
    start = obj.time(x0)
    best = [start]
    t0 = time.perf_counter()

    class Stop(Exception):
        pass

    def fun(x):
        if time.perf_counter() - t0 > time_limit:
            raise Stop
        tr = obj.time(x)
        if not tr.ok:
            return 10 * start.value, np.zeros_like(x)
        if tr.value < best[0].value:
            best[0] = tr
        return tr.value, obj.gradient(tr)

    try:
        minimize(fun, x0, jac=True, method=method, options={"maxiter": max_iter})
    except Stop:
        pass
    return best[0]


def optimizers(args):
    print(f"budget {args.time_limit} s; medians over {args.reps} runs")
    print(f"{'case':5} {'family':8} {'method':14} {'T (s)':>8} {'its':>5} {'solves':>6} "
          f"{'wall':>6} {'cpu':>6}")
    for case, (ks, order) in CASES.items():
        prob = toptour.paper_example(knot_speed=ks)
        for fam in ("cubic", "quintic"):
            for method in ("trust-region", "lbfgs", "scipy-L-BFGS-B", "scipy-SLSQP"):
                rows = []
                for _ in range(args.reps):
                    if method.startswith("scipy"):
                        obj = objective(prob, order, fam, n_grid=args.n_grid)
                        tr, wall, cpu = _timed(_scipy_run, obj, method[6:], args.time_limit,
                                               10_000)
                        rows.append((tr.value, -1, obj.count.solves, wall, cpu))
                    else:
                        r, wall, cpu = _timed(optimize_shape, prob, order, family=fam,
                                              method=method, time_limit=args.time_limit,
                                              max_iter=10_000, n_grid=args.n_grid)
                        rep = r.extra["shape"]
                        rows.append((r.duration, rep["iterations"], rep["solves"], wall, cpu))
                med = [statistics.median(c) for c in zip(*rows, strict=True)]
                print(f"{case:5} {fam:8} {method:14} {med[0]:8.4f} {int(med[1]):5d} "
                      f"{int(med[2]):6d} {med[3]:6.2f} {med[4]:6.2f}", flush=True)


def phase1(args):
    prob = toptour.paper_example(knot_speed=2.0)
    rng = np.random.default_rng(args.seed)
    print(f"{args.orders} random orders, knot speeds 2 m/s, family {args.family}, "
          f"budget {args.time_limit} s each")
    print(f"{'order':36} {'paper':>9} {'gamma0':>8} {'gamma':>7} {'p1 its':>6} "
          f"{'status':>10} {'T (s)':>8} {'its':>4} {'wall':>6} {'worst':>7}")
    n_ok = 0
    for _ in range(args.orders):
        order = [int(i) for i in rng.permutation(prob.n_points)]
        base = prob.evaluate(order)
        r, wall, _ = _timed(optimize_shape, prob, order, family=args.family,
                            time_limit=args.time_limit, max_iter=10_000, n_grid=args.n_grid)
        rep = r.extra["shape"]
        n_ok += r.success
        g0 = rep["gamma_start"] if rep["gamma_start"] is not None else float("nan")
        g1 = rep["gamma"] if rep["gamma"] is not None else float("nan")
        worst = r.limit_ratios()["worst"] if r.success else float("nan")
        print(f"{str(order):36} {base.status[:9]:>9} {g0:8.3f} {g1:7.3f} "
              f"{rep['phase1_iterations']:6d} {r.status:>10} {r.duration:8.4f} "
              f"{rep['iterations']:4d} {wall:6.2f} {worst:7.4f}", flush=True)
    print(f"feasible after shape optimisation: {n_ok} of {args.orders}")


def six_axis(args):
    prob = toptour.six_axis_example()
    order = list(range(prob.n_points))
    base = prob.evaluate(order)
    print(f"order {order}: paper path T = {base.duration:.4f} s")
    tp = prob.timing(order)
    grid = toptour.make_grid(tp.path.knots, args.n_grid)
    t_disc = statistics.median(_timed(tp.discretize_on, grid, "hull")[1] for _ in range(10))
    s = np.linspace(0, 1, 3 * args.n_grid)
    q, dq, ddq = tp.path.evaluate(s)
    t_pd = statistics.median(_timed(prob.robot.path_dynamics, q, dq, ddq)[1] for _ in range(10))
    t_j = statistics.median(_timed(prob.robot.jacobian, q)[1] for _ in range(10))
    print(f"one discretization {1e3 * t_disc:.2f} ms; on {s.size} points: path_dynamics "
          f"(3 RNEA batches) {1e3 * t_pd:.2f} ms, tool Jacobian {1e3 * t_j:.2f} ms "
          "(called twice per discretization)")
    try:
        import pinocchio as pin

        model = prob.robot.model
        data = model.createData()
        z = np.zeros(prob.robot.n_dof)

        def derivs():
            for k in range(s.size):
                for v, a in ((z, z), (z, dq[k]), (dq[k], ddq[k])):
                    pin.computeRNEADerivatives(model, data, q[k], v, a)

        t_d = statistics.median(_timed(derivs)[1] for _ in range(3))
        print(f"computeRNEADerivatives at (q,0,0), (q,0,q'), (q,q',q'') on {s.size} points: "
              f"{1e3 * t_d:.2f} ms (pointwise d(m, c, g)/d(q, q', q''), one Python loop)")
    except ImportError:
        pass
    print(f"{'family':8} {'T (s)':>8} {'vs paper':>9} {'its':>4} {'solves':>6} {'discs':>6} "
          f"{'wall':>6} {'cpu':>6} {'worst':>7} {'pos. margin':>11}")
    from toptour.shape.families import position_violation

    for fam in args.families or ("cubic", "quintic"):
        r, wall, cpu = _timed(optimize_shape, prob, order, family=fam,
                              time_limit=args.six_limit, max_iter=10_000, n_grid=args.n_grid)
        rep = r.extra["shape"]
        pv = position_violation(r.discretization.timing.path, prob.robot.position_lower,
                                prob.robot.position_upper)
        print(f"{fam:8} {r.duration:8.4f} {100 * (r.duration / base.duration - 1):8.1f}% "
              f"{rep['iterations']:4d} {rep['solves']:6d} {rep['discretizations']:6d} "
              f"{wall:6.2f} {cpu:6.2f} {r.limit_ratios()['worst']:7.4f} {-pv:11.3g}",
              flush=True)


def _shape_all(prob, orders_, args):
    """(T after ``--cheap-iter`` steps, T at the full budget) of each order."""
    out = []
    for order in orders_:
        cheap = optimize_shape(prob, order, family=args.family, max_iter=args.cheap_iter,
                               n_grid=args.n_grid)
        full = optimize_shape(prob, order, family=args.family, time_limit=args.time_limit,
                              max_iter=10_000, n_grid=args.n_grid)
        out.append((cheap.duration, full.duration))
    return out


def _rank_table(rows, label):
    """rows: (fixed T, cheap shaped T, shaped T, order), ranked by fixed T."""
    from scipy.stats import spearmanr

    print(f"{'rank':>5} {'fixed T':>8} {'cheap T':>8} {'shaped T':>9} order")
    for rank, (tf, tc, ts, order) in sorted(enumerate(rows, 1), key=lambda r: r[1][2]):
        print(f"{rank:5d} {tf:8.4f} {tc:8.4f} {ts:9.4f} {order}")
    best = min(r[2] for r in rows)
    print(f"k ({label}): best shaped T among the k best fixed-shape orders")
    for k in (1, 2, 3, 5, 10, 20, 50):
        if k <= len(rows):
            bk = min(r[2] for r in rows[:k])
            print(f"  k = {k:3d}: {bk:.4f} s ({100 * (bk / best - 1):+.2f}% vs pool best)")
    finite = [r for r in rows if np.isfinite(r[0])]
    if len(finite) > 2:
        print(f"Spearman rank correlation with the shaped T: fixed T "
              f"{spearmanr([r[0] for r in finite], [r[2] for r in finite])[0]:.2f}, cheap "
              f"shaped T ({len(finite)} orders) "
              f"{spearmanr([r[1] for r in finite], [r[2] for r in finite])[0]:.2f}")


def orders(args):
    """Rank by fixed-shape T, refine the best k: which k finds the best shaped order?"""
    # rest to rest: the orders the exact branch and bound evaluated (least lower bounds)
    prob = toptour.paper_example()
    cache: dict = {}
    res, wall, _ = _timed(toptour.search, prob, method="exact", cache=cache,
                          workers=args.workers)
    print(f"rest to rest: exact search {wall:.1f} s, best fixed-shape order {res.order} "
          f"T = {res.duration:.4f} s ({res.status}); {len(cache)} orders evaluated")
    pool = sorted((v[0], list(k)) for k, v in cache.items() if np.isfinite(v[0]))[:args.top]
    shaped = _shape_all(prob, [o for _, o in pool], args)
    _rank_table([(tf, c, f, o) for (tf, o), (c, f) in zip(pool, shaped, strict=True)],
                "rest to rest")
    rng = np.random.default_rng(args.seed)
    rand = [[int(i) for i in rng.permutation(prob.n_points)] for _ in range(args.random)]
    rs = _shape_all(prob, rand, args)
    print(f"{args.random} random orders: fixed T median "
          f"{np.median([prob.evaluate(o).duration for o in rand]):.4f}, shaped T median "
          f"{np.median([f for _, f in rs]):.4f}, best {min(f for _, f in rs):.4f}")

    # knot speeds: most orders are infeasible on the paper's path; the GA's feasible ones
    prob = toptour.paper_example(knot_speed=2.0)
    cache = {}
    res, wall, _ = _timed(toptour.search, prob, method="ga", cache=cache, seed=args.seed,
                          workers=args.workers)
    feas = sorted((v[0], list(k)) for k, v in cache.items() if np.isfinite(v[0]))
    print(f"\nknot speeds 2 m/s: GA {wall:.1f} s, {len(cache)} orders evaluated, "
          f"{len(feas)} feasible on the paper path; best {res.order} T = {res.duration:.4f}")
    ex = toptour.search(prob, method="exact", workers=args.workers)
    if list(ex.order) not in [o for _, o in feas]:
        feas = sorted(feas + [(ex.duration, list(ex.order))])
    pool = feas[:args.top]
    shaped = _shape_all(prob, [o for _, o in pool], args)
    _rank_table([(tf, c, f, o) for (tf, o), (c, f) in zip(pool, shaped, strict=True)],
                "knot speeds, feasible fixed-shape orders")
    infeas = [list(k) for k, v in cache.items() if not np.isfinite(v[0])][:args.random]
    rs = _shape_all(prob, infeas, args)
    fin = [f for _, f in rs if np.isfinite(f)]
    print(f"{len(infeas)} orders infeasible on the paper path: {len(fin)} feasible after "
          f"shaping; shaped T median {np.median(fin) if fin else float('nan'):.4f}, best "
          f"{min(fin) if fin else float('nan'):.4f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["families", "gradient", "optimizers", "phase1",
                                     "six-axis", "orders", "all"])
    ap.add_argument("--n-grid", type=int, default=200)
    ap.add_argument("--time-limit", type=float, default=2.0)
    ap.add_argument("--six-limit", type=float, default=20.0)
    ap.add_argument("--converge-iter", type=int, default=150)
    ap.add_argument("--families", nargs="*")
    ap.add_argument("--family", default="quintic")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--orders", type=int, default=20)
    ap.add_argument("--top", type=int, default=20)
    ap.add_argument("--random", type=int, default=10)
    ap.add_argument("--cheap-iter", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--skip-budget", action="store_true")
    args = ap.parse_args(argv)
    print("$ python benchmarks/shape.py " + " ".join(sys.argv[1:] if argv is None else argv))
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, python "
          f"{platform.python_version()}, load average {os.getloadavg()[0]:.2f}")
    todo = (["families", "gradient", "optimizers", "phase1", "six-axis", "orders"]
            if args.what == "all" else [args.what])
    for what in todo:
        print(f"\n## {what}")
        {"families": families, "gradient": gradient, "optimizers": optimizers,
         "phase1": phase1, "six-axis": six_axis, "orders": orders}[what](args)


if __name__ == "__main__":
    main()
