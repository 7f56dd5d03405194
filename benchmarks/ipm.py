"""Benchmark of the banded interior-point inner solver (toptour.topp.ipm).

Side by side in one process, interleaved per order (each order runs every method in turn),
medians over all orders and passes:

* ipm core: :func:`solve_ipm` on prebuilt arrays (the solver alone);
* ipm solve: ``solve_discretization(disc)`` of :mod:`toptour.topp.solvers.ipm` (scaling +
  arrays + solver + result);
* ipm whole: path + coefficients + solve, ``_ipm_solve(prob.timing(o).discretize(N))``;
* Clarabel: ``solve_convex(disc)`` and ``prob.evaluate(o)`` (today's default), and its own
  solve time (``stats.solve_time``);
* toppra: ``prob.evaluate(o, method="toppra")``;
* copp-py RA (reachability analysis, torque rows only; ``benchmarks/inner.py``'s
  ``copp_solver``), whole evaluation.

    python benchmarks/ipm.py                       # paper example, N = 100 .. 3200
    python benchmarks/ipm.py --robot six-axis --n-grid 200
    python benchmarks/ipm.py --profile             # where the whole evaluation's time goes
    python benchmarks/ipm.py --kernels             # numba vs numpy/scipy per iteration
    python benchmarks/ipm.py --validate 200        # agreement with Clarabel, random orders
    python benchmarks/ipm.py --warm                # iterations with and without warm starts
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import statistics
import sys
import time

import numpy as np

import toptour
from toptour.topp.discretization import SCHEMES
from toptour.topp.result import SolverStats, make_result
from toptour.topp.scaling import scaled_rows
from toptour.topp.solvers import _ipm_kernels as kern
from toptour.topp.solvers.clarabel_ import solve_clarabel as solve_convex
from toptour.topp.solvers.ipm import canonical_arrays, solve_ipm
from toptour.topp.solvers.ipm import solve_discretization as _ipm_solve

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
try:
    from inner import copp, copp_solver
except ImportError:  # pragma: no cover
    copp = None


def _problem(name):
    return toptour.six_axis_example() if name == "six-axis" else toptour.paper_example()


def _methods(prob, N, discs, arrays, ra):
    """The timed callables (order, key) -> result, bound to one N."""
    methods = {
        "ipm core": lambda o, key: solve_ipm(*arrays[key].args()),
        "ipm solve(disc)": lambda o, key: _ipm_solve(discs[key]),
        "ipm whole": lambda o, key: _ipm_solve(prob.timing(o).discretize(N)),
        "clarabel solve(disc)": lambda o, key: solve_convex(discs[key]),
        "clarabel whole": lambda o, key: prob.evaluate(o, n_grid=N),
        "toppra whole": lambda o, key: prob.evaluate(o, method="toppra", n_grid=N),
    }
    if ra is not None:
        methods["copp-py RA whole"] = lambda o, key: ra(prob, o, N)
    return methods


def bench(prob, n_grid, n_orders, n_orders_large, reps, seed, with_copp):
    rng = np.random.default_rng(seed)
    orders = [rng.permutation(prob.n_points) for _ in range(n_orders)]
    ra = copp_solver("ra") if with_copp else None
    rows = []
    for N in n_grid:
        use = orders if N <= 1000 else orders[:n_orders_large]
        discs = {tuple(o): prob.timing(o).discretize(N, "hull") for o in use}
        arrays = {key: canonical_arrays(d) for key, d in discs.items()}

        methods = _methods(prob, N, discs, arrays, ra)
        for fn in methods.values():  # warm-up: compiled kernels, patterns, imports
            fn(use[0], tuple(use[0]))
        times = {m: [] for m in methods}
        clar_solve, iters, rel, status = [], [], [], []
        for _ in range(reps):
            for o in use:
                key = tuple(o)
                for m, fn in methods.items():
                    t0 = time.perf_counter()
                    out = fn(o, key)
                    times[m].append(time.perf_counter() - t0)
                    if m == "ipm core":
                        res = out
                    elif m == "clarabel solve(disc)":
                        ref = out
                clar_solve.append(ref.stats.solve_time)
                iters.append(res.iterations)
                status.append((res.status, ref.status))
                if res.status == ref.status == "optimal":
                    rel.append(res.objective / np.sqrt(arrays[key].sigma) / ref.duration - 1)
        med = {m: statistics.median(v) * 1e3 for m, v in times.items()}
        med["clarabel (its own solve_time)"] = statistics.median(clar_solve) * 1e3
        same = sum(a == b for a, b in status)
        rows.append((N, len(use), med, iters, rel, same, len(status)))
    return rows


def print_bench(rows, title):
    print(f"\n## {title}")
    names = list(rows[0][2])
    head = "| N | orders | " + " | ".join(names) + " | ipm whole / toppra | ipm whole / copp RA"
    head += " | iterations (min/med/max) | max abs(T_ipm / T_clarabel - 1) | same status |"
    print(head)
    print("|" + "---|" * (len(names) + 7))
    for N, n_o, med, iters, rel, same, tot in rows:
        ratio_t = med["ipm whole"] / med["toppra whole"]
        ratio_c = (f"{med['ipm whole'] / med['copp-py RA whole']:.2f}"
                   if "copp-py RA whole" in med else "-")
        cells = " | ".join(f"{med[m]:.3f}" for m in names)
        err = f"{max(abs(x) for x in rel):.1e}" if rel else "-"
        print(f"| {N} | {n_o} | {cells} | {ratio_t:.3f} | {ratio_c} | "
              f"{min(iters)}/{int(statistics.median(iters))}/{max(iters)} | {err} | "
              f"{same}/{tot} |")
    if len(rows) >= 2:
        logn = np.log([r[0] for r in rows])
        print("\nfitted exponent p of median time ~ N^p over "
              f"N = {rows[0][0]}..{rows[-1][0]}:")
        for m in names:
            p = np.polyfit(logn, np.log([r[2][m] for r in rows]), 1)[0]
            print(f"  {m:32s} p = {p:.3f}")
        p = np.polyfit(logn, np.log([statistics.median(r[3]) for r in rows]), 1)[0]
        print(f"  {'ipm iterations (median)':32s} p = {p:.3f}")


def raw_arrays(disc):
    """The rows of a Discretization in physical units, unscaled (a proposal: solve_ipm scales
    internally, so scaled_rows' sigma and row weights are not needed). Returns solve_ipm's
    arguments; T comes out in seconds."""
    P, Q, lo, hi = disc.P, disc.Q, disc.lo, disc.hi
    E, R = P.shape
    fin_hi = np.isfinite(hi[0]) if R else np.zeros(0, bool)
    fin_lo = np.isfinite(lo[0]) if R else np.zeros(0, bool)
    k = np.broadcast_to(disc.interval[:, None], (E, R))
    kk = np.concatenate([k[:, fin_hi].ravel(), k[:, fin_lo].ravel(), disc.bound_interval])
    p = np.concatenate([P[:, fin_hi].ravel(), -P[:, fin_lo].ravel(), disc.bound_P])
    q = np.concatenate([Q[:, fin_hi].ravel(), -Q[:, fin_lo].ravel(), disc.bound_Q])
    r = np.concatenate([hi[:, fin_hi].ravel(), -lo[:, fin_lo].ravel(), disc.bound_hi])
    return disc.grid.ds, kk, p, q, r, disc.fixed_index, disc.fixed_value


def profile(prob, N, n_orders, seed):
    """Where the whole ipm evaluation's time goes (ms per order, medians), and cProfile."""
    rng = np.random.default_rng(seed)
    orders = [rng.permutation(prob.n_points) for _ in range(n_orders)]

    parts = {k: [] for k in ("prob.timing(order) (path)", "discretize(N, 'hull')",
                             "  of which rows_at (path data + dynamics)",
                             "scaled_rows", "canonical_arrays (scaled_rows + glue)",
                             "(proposal) raw_arrays: rows unscaled",
                             "solve_ipm", "  of which substitution, sort, propagation",
                             "  of which row reduction, scaling, start",
                             "  of which IPM iterations", "make_result",
                             "sum of the medians: path + discretize + canonical_arrays + "
                             "solve_ipm + make_result")}
    _ipm_solve(prob.timing(orders[0]).discretize(N))
    for _ in range(5):
        for o in orders:
            t0 = time.perf_counter()
            tp = prob.timing(o)
            t1 = time.perf_counter()
            d = tp.discretize(N, "hull")
            t2 = time.perf_counter()
            grid = d.grid
            s = np.concatenate([grid.s[:-1], grid.s[1:], 0.5 * (grid.s[:-1] + grid.s[1:])])
            seg = np.concatenate([grid.segment, grid.segment, grid.segment])
            t2a = time.perf_counter()
            tp.rows_at(s, seg)
            t2b = time.perf_counter()
            scaled_rows(d)
            t2c = time.perf_counter()
            ca = canonical_arrays(d)
            t3 = time.perf_counter()
            raw = raw_arrays(d)
            t3a = time.perf_counter()
            res = solve_ipm(*ca.args())
            t4 = time.perf_counter()
            make_result(d, res.a * ca.sigma, res.status, SolverStats(solver="ipm"), "convex")
            t5 = time.perf_counter()
            res_raw = solve_ipm(*raw)  # same T in seconds
            assert res_raw.status == res.status
            if res.status == "optimal":
                assert abs(res_raw.objective / (res.objective / np.sqrt(ca.sigma)) - 1) < 1e-8
            for k, v in zip(parts, (t1 - t0, t2 - t1, t2b - t2a, t2c - t2b, t3 - t2c, t3a - t3,
                                    t4 - t3a, res.times["propagation"],
                                    res.times.get("reduce+setup", 0.0), res.times.get("ipm", 0.0),
                                    t5 - t4, 0.0), strict=True):
                parts[k].append(v * 1e3)
    med = {k: statistics.median(v) for k, v in parts.items()}
    last = list(parts)[-1]
    med[last] = sum(med[k] for k in list(parts)[:2]) + sum(
        med[k] for k in ("canonical_arrays (scaled_rows + glue)", "solve_ipm", "make_result"))
    print(f"\n## whole ipm evaluation at N = {N} (hull), ms per order, median of "
          f"{5 * n_orders}")
    for k, v in med.items():
        print(f"  {k:44s} {v:8.3f}")
    pr = cProfile.Profile()
    pr.enable()
    for o in orders:
        _ipm_solve(prob.timing(o).discretize(N))
    pr.disable()
    print(f"\ncProfile of {len(orders)} whole evaluations (top 18 by internal time):")
    pstats.Stats(pr, stream=sys.stdout).sort_stats("tottime").print_stats(18)


def _numpy_iteration(ds, free, k, p, q, r, x, s, y, z):
    """One Mehrotra iteration in numpy + scipy.linalg.solveh_banded (the alternative to
    numba, timed by --kernels; same algebra as the compiled kernel)."""
    from scipy.linalg import solveh_banded

    n1 = x.size
    np.seterr(divide="ignore", invalid="ignore")  # prescribed rests: masked below
    u = np.sqrt(x)
    w = u[:-1] + u[1:]
    fl, fr = free[:-1], free[1:]
    gl = np.where(fl, -ds / (u[:-1] * w**2), 0.0)
    gr = np.where(fr, -ds / (u[1:] * w**2), 0.0)
    g = np.bincount(np.arange(n1 - 1), gl, n1) + np.bincount(np.arange(1, n1), gr, n1)
    hl = np.where(fl, ds * (w + 2 * u[:-1]) / (2 * u[:-1] ** 3 * w**3), 0.0)
    hr = np.where(fr, ds * (w + 2 * u[1:]) / (2 * u[1:] ** 3 * w**3), 0.0)
    ho = np.where(fl & fr, ds / (u[:-1] * u[1:] * w**3), 0.0)
    gx = p * x[k] + q * x[k + 1]
    rp = gx + s - r
    d = y / s
    md = (np.bincount(np.arange(n1 - 1), hl, n1) + np.bincount(np.arange(1, n1), hr, n1)
          + np.where(free, z / x, 0.0) + np.bincount(k, d * p * p, n1)
          + np.bincount(k + 1, d * q * q, n1))
    mo = ho + np.bincount(k, d * p * q, n1 - 1)
    md = np.where(free, md, 1.0)
    mo = np.where(fl & fr, mo, 0.0)
    ab = np.vstack([np.concatenate([[0.0], mo]), md])

    def gt(v):
        return np.bincount(k, p * v, n1) + np.bincount(k + 1, q * v, n1)

    b = np.where(free, -g - gt(d * rp), 0.0)
    dx = solveh_banded(ab, b)
    dsa = -rp - (p * dx[k] + q * dx[k + 1])
    dya = -y - d * dsa
    dza = np.where(free, -z - z / x * dx, 0.0)

    def step(v, dv):
        neg = dv < 0
        return min(1.0, float(np.min(-v[neg] / dv[neg]))) if neg.any() else 1.0

    a = min(step(s, dsa), step(y, dya), step(x[free], dx[free]), step(z[free], dza[free]))
    mu = (s @ y + x[free] @ z[free]) / (s.size + free.sum())
    mua = ((s + a * dsa) @ (y + a * dya) + (x + a * dx)[free] @ (z + a * dza)[free]) / (
        s.size + free.sum())
    smu = (mua / mu) ** 3 * mu
    b = np.where(free, -g - gt(d * rp - (dsa * dya - smu) / s)
                 - (dx * dza - smu) / np.where(free, x, 1.0), 0.0)
    dx = solveh_banded(ab, b)
    dsl = -rp - (p * dx[k] + q * dx[k + 1])
    dy = -y - (dsa * dya - smu) / s - d * dsl
    dz = np.where(free, (-(x * z + dx * dza - smu) - z * dx) / np.where(free, x, 1.0), 0.0)
    a = 0.99 * min(step(s, dsl), step(y, dy), step(x[free], dx[free]), step(z[free], dz[free]))
    return x + a * dx, s + a * dsl, y + a * dy, z + a * dz


def _run_numba(args, n_it):
    """Seconds for n_it iterations of the compiled IPM from the start in args."""
    ds, free, ptr, ps, qs, rs, x0, s0, y0, z0 = args
    x, s, y, z = x0.copy(), s0.copy(), y0.copy(), z0.copy()
    t0 = time.perf_counter()
    kern.ipm(ds, free, ptr, ps, qs, rs, x, s, y, z, 0.0, n_it, np.zeros((n_it + 1, 4)))
    return time.perf_counter() - t0


def kernels(prob, Ns, seed):
    """Per-iteration cost: numba kernel vs the same iteration in numpy + solveh_banded."""
    from scipy.linalg import solveh_banded

    order = np.random.default_rng(seed).permutation(prob.n_points)
    print("\n## per-iteration cost (us), median of 30: numba kernel vs numpy + scipy")
    print("| N | rows after reduction | numba: one IPM iteration | numpy+scipy: one iteration"
          " | scipy solveh_banded alone | numba LDL^T + solve alone |")
    print("|---|---|---|---|---|---|")
    for N in Ns:
        ca = canonical_arrays(prob.timing(order).discretize(N, "hull"))
        out = kern.prepare(ca.ds, ca.k, ca.p, ca.q, ca.r, ca.fixed_index, ca.fixed_value, 1e-9)
        _, _, free, af, _, _, _, order_, ptr, ps, qs, rs = out
        clo, chi = np.empty(N + 1), np.empty(N + 1)
        keep = np.ones(ps.size, bool)
        kern.backward(ptr, ps, qs, rs, free, af, clo, chi, 1e-9, True, 1e-12, keep)
        ptr, ps, qs, rs, order_ = kern.compact(ptr, ps, qs, rs, order_, keep)
        scale, wn, x0, s0, y0, z0 = kern.setup(ptr, ps, qs, rs, free, af, chi, ca.fixed_value)
        kk = np.repeat(np.arange(N), np.diff(ptr))

        args = (ca.ds, free, ptr, ps, qs, rs, x0, s0, y0, z0)
        _run_numba(args, 1)
        t_nb = statistics.median(_run_numba(args, 6) - _run_numba(args, 1)
                                 for _ in range(30)) / 5
        _numpy_iteration(ca.ds, free, kk, ps, qs, rs, x0, s0, y0, z0)
        t_np = []
        for _ in range(30):
            t0 = time.perf_counter()
            _numpy_iteration(ca.ds, free, kk, ps, qs, rs, x0, s0, y0, z0)
            t_np.append(time.perf_counter() - t0)
        ab = np.vstack([np.concatenate([[0.0], -0.1 * np.ones(N)]), 2 * np.ones(N + 1)])
        bb = np.ones(N + 1)
        t_sp = []
        for _ in range(30):
            t0 = time.perf_counter()
            solveh_banded(ab, bb)
            t_sp.append(time.perf_counter() - t0)
        dd, ll = np.empty(N + 1), np.empty(N)
        md, mo = 2 * np.ones(N + 1), -0.1 * np.ones(N)
        kern._ldl(md, mo, dd, ll)
        kern._ldl_solve(dd, ll, bb.copy())
        t_th = []
        for _ in range(30):
            b2 = bb.copy()
            t0 = time.perf_counter()
            kern._ldl(md, mo, dd, ll)
            kern._ldl_solve(dd, ll, b2)
            t_th.append(time.perf_counter() - t0)
        print(f"| {N} | {ps.size} | {t_nb * 1e6:.1f} | {statistics.median(t_np) * 1e6:.1f} | "
              f"{statistics.median(t_sp) * 1e6:.1f} | {statistics.median(t_th) * 1e6:.1f} |")


def warm(prob, Ns, n_orders, seed):
    """Iterations cold vs warm-started from the previous order's solution (and from the same
    order's solution: the best case, as for a re-solve of nearly the same data)."""
    rng = np.random.default_rng(seed)
    orders = [rng.permutation(prob.n_points) for _ in range(n_orders)]
    print("\n## warm starts: mean IPM iterations (hull)")
    print("| N | cold | warm from the previous random order | warm from the same order |")
    print("|---|---|---|---|")
    for N in Ns:
        cas = [canonical_arrays(prob.timing(o).discretize(N)) for o in orders]
        res = [solve_ipm(*ca.args()) for ca in cas]
        cold = [r.iterations for r in res]
        nxt = [solve_ipm(*cas[i + 1].args(), warm_start=res[i]) for i in range(len(cas) - 1)]
        same = [solve_ipm(*ca.args(), warm_start=r) for ca, r in zip(cas, res, strict=True)]
        assert all(r.status == "optimal" for r in nxt + same)
        print(f"| {N} | {np.mean(cold):.1f} | {np.mean([r.iterations for r in nxt]):.1f} | "
              f"{np.mean([r.iterations for r in same]):.1f} |")


def validate(n_orders, seed):
    """Agreement with Clarabel on random orders: statuses and T, every scheme, N 100/200."""
    print(f"\n## validation: {n_orders} random orders per case vs Clarabel")
    print("| example | scheme | N | both optimal | both infeasible | Clarabel inaccurate |"
          " status differs | max abs(T_ipm / T_clarabel - 1) |")
    print("|---|---|---|---|---|---|---|---|")
    bad = 0
    for name, prob in (("rest to rest", toptour.paper_example()),
                       ("knot 2 m/s", toptour.paper_example(knot_speed=2.0))):
        rng = np.random.default_rng(seed)
        orders = [rng.permutation(prob.n_points) for _ in range(n_orders)]
        for scheme in SCHEMES:
            for N in (100, 200):
                c = {"opt": 0, "inf": 0, "inacc": 0, "diff": 0}
                worst = 0.0
                for o in orders:
                    disc = prob.timing(o).discretize(N, scheme)
                    ref = solve_convex(disc)
                    res = _ipm_solve(disc)
                    if ref.status == "inaccurate":
                        c["inacc"] += 1
                    elif ref.status != res.status:
                        c["diff"] += 1
                        print(f"  differs: {name} {scheme} N={N} order={list(o)}: Clarabel "
                              f"{ref.status}, ipm {res.status} ({res.message})")
                    elif ref.status == "optimal":
                        c["opt"] += 1
                        worst = max(worst, abs(res.duration / ref.duration - 1))
                    else:
                        c["inf"] += 1
                bad += c["diff"]
                print(f"| {name} | {scheme} | {N} | {c['opt']} | {c['inf']} | {c['inacc']} | "
                      f"{c['diff']} | {worst:.1e} |")
    return bad


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", choices=("paper", "six-axis"), default="paper")
    ap.add_argument("--n-grid", type=int, nargs="+", default=[100, 200, 400, 1000, 1600, 3200])
    ap.add_argument("--orders", type=int, default=10)
    ap.add_argument("--orders-large", type=int, default=3, help="orders used for N > 1000")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--kernels", action="store_true")
    ap.add_argument("--validate", type=int, default=0, metavar="ORDERS")
    ap.add_argument("--warm", action="store_true")
    args = ap.parse_args(argv)
    prob = _problem(args.robot)
    print(f"# ipm benchmark: {args.robot}, python {platform.python_version()}, "
          f"{os.cpu_count()} cores, numba {'yes' if kern.HAVE_NUMBA else 'no'}, "
          f"copp-py {'yes' if copp is not None else 'no'}; load average "
          f"{os.getloadavg()[0]:.2f}")
    if args.validate:
        sys.exit(1 if validate(args.validate, args.seed) else 0)
    if args.profile:
        profile(prob, 200, args.orders, args.seed)
        return
    if args.warm:
        warm(prob, args.n_grid, args.orders, args.seed)
        return
    if args.kernels:
        kernels(prob, args.n_grid, args.seed)
        return
    with_copp = copp is not None and args.robot == "paper"  # copp-py gets torque rows only
    rows = bench(prob, args.n_grid, args.orders, args.orders_large, args.reps, args.seed,
                 with_copp)
    print_bench(rows, f"{args.robot}: median ms per order (hull scheme for toptour; "
                      f"toppra and copp-py: interpolation)")


if __name__ == "__main__":
    main()
