"""The ``toptour`` command: a thin layer over the library, one call per command plus I/O.

Exit codes: 0 done; 2 bad input (one line on stderr naming the problem); 1 any other failure;
130 interrupted. No traceback unless ``--debug``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from ._util import plain, read_text
from .errors import ProblemError, ToptourError
from .topp.result import USABLE

EXIT_OK, EXIT_FAIL, EXIT_INPUT, EXIT_INTERRUPT = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors are bad input: one line, exit 2
        raise ProblemError(f"{self.prog}: {message}")


def _progress(total: int, desc: str, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, disable=quiet or not sys.stderr.isatty(),
                unit="order", dynamic_ncols=True)


def read_orders(path, n_points: int) -> list[list[int]]:
    """Orders from a CSV (one order a line, comma-separated 0-based indices) or JSON file
    (a list of lists); each checked as a permutation of ``0 .. n_points - 1``."""
    from .tour.problem import check_order

    path = Path(path)
    text = read_text(path, "an orders file is CSV or JSON text", what="read orders")
    if path.suffix.lower() == ".json":
        try:
            raw = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ProblemError(f"{path}: not valid JSON: {exc}") from None
        except RecursionError:
            raise ProblemError(f"{path}: JSON nested too deeply: expected a list of "
                               f"orders (lists of integers)") from None
        if not isinstance(raw, list):
            raise ProblemError(f"{path}: expected a JSON list of orders")
        lines = [(i + 1, o) for i, o in enumerate(raw)]
    else:
        lines = []
        for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
            cells = [c.strip() for c in row if c.strip()]
            if not cells or cells[0].startswith("#"):
                continue
            try:
                lines.append((lineno, [int(c) for c in cells]))
            except ValueError:
                raise ProblemError(
                    f"{path}:{lineno}: expected comma-separated integers, got {row}") from None
    orders = []
    for lineno, order in lines:
        try:
            orders.append(check_order(order, n_points).tolist())
        except ProblemError as exc:
            raise ProblemError(f"{path}:{lineno}: {exc}") from None
    if not orders:
        raise ProblemError(f"{path}: no orders in the file")
    return orders


#: what the command line keeps of each evaluated order (and writes to CSV)
ROW_COLUMNS = ("status", "duration", "message", "method", "scheme", "n_grid", "iterations",
               "solve_time", "worst_limit_use")


def write_rows(path, rows) -> None:
    """Rows (order, status, duration, ...) to CSV (streamed) or JSON by the file's suffix."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix.lower() == ".json":
            path.write_text(json.dumps(plain(list(rows)), indent=1) + "\n", encoding="utf-8")
            return
        cols = ["order", *ROW_COLUMNS]
        with path.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for r in rows:
                w.writerow([",".join(map(str, r["order"])) if c == "order" else r.get(c)
                            for c in cols])
    except OSError as exc:
        raise ProblemError(f"{path}: cannot write: {exc.strerror}") from None


# -- commands ---------------------------------------------------------------------------------
def cmd_evaluate(args) -> int:
    from .io.problem_file import load_problem
    from .io.store import ResultStore, order_key
    from .tour.batch import evaluate_orders

    pf = load_problem(args.file)
    inner = dict(pf.inner)
    for key in ("method", "n_grid", "scheme", "shape"):
        if getattr(args, key) is not None:
            inner[key] = getattr(args, key)
    if inner.get("shape") == "none":
        inner["shape"] = None
    pf = dataclasses.replace(pf, inner=inner)
    settings = pf.inner_settings()
    orders = read_orders(args.orders, pf.problem.n_points)
    key = pf.problem_key()
    store = ResultStore(args.store) if args.store else None
    done: dict[str, tuple] = {}  # order key -> ROW_COLUMNS values (compact for large batches)

    def keep(summary):
        return tuple(summary.get(c) for c in ROW_COLUMNS)

    try:
        if store is not None:
            done = {k: keep(v) for k, v in store.get_many(key, orders).items()}
        todo = [o for o in dict.fromkeys(map(tuple, orders)) if order_key(o) not in done]
        bar = _progress(len(todo), "evaluate", args.quiet)
        try:
            for i, summary in evaluate_orders(pf.problem, todo, settings, workers=args.workers,
                                              scheduler=args.scheduler, shape=inner["shape"],
                                              shape_options=pf.shape):
                done[order_key(todo[i])] = keep(summary)
                if store is not None:
                    store.put(key, todo[i], summary)
                bar.update(1)
        finally:
            bar.close()
    finally:
        if store is not None:
            store.close()

    def rows():
        for o in orders:
            r = dict(zip(ROW_COLUMNS, done[order_key(o)], strict=True))
            r["order"] = list(o)
            yield r

    if args.out:
        write_rows(args.out, rows())
    trusted = [(r["duration"], r["order"]) for r in rows() if r["status"] in USABLE]
    if args.json:
        print(json.dumps(plain(list(rows()))))
    else:
        n_ok = len(trusted)
        print(f"{len(orders)} orders, {n_ok} feasible (certified), {len(orders) - n_ok} not; "
              f"{len(orders) - len(todo)} from the store")
        if trusted:
            T, order = min(trusted)
            print(f"best order {order}  T = {T:.6f} s")
    return EXIT_OK


def trajectory_columns(traj, robot=None) -> list[str]:
    """CSV column names: ``t, s``, then per joint ``q, qd, qdd, [qddd], tau, [tau_rate]`` and
    ``tool_speed``; joints by the robot's names (``q_panda_joint1``) when it has them, else
    numbered (``q1``)."""
    n = traj.q.shape[1]
    named = robot is not None and getattr(robot, "joint_names", None) is not None
    labels = [f"_{robot.joint_label(j)}" if named else str(j + 1) for j in range(n)]
    groups = ["q", "qd", "qdd"] + (["qddd"] if traj.qddd is not None else []) + ["tau"] + (
        ["tau_rate"] if traj.tau_rate is not None else [])
    return ["t", "s"] + [f"{g}{lab}" for g in groups for lab in labels] + ["tool_speed"]


def write_trajectory(path, traj, robot=None) -> None:
    """A sampled trajectory as CSV (SI units): t, s, q*, qd*, qdd*, qddd* (jerk, when the
    profile has continuous acceleration), tau*, tau_rate* (likewise), tool_speed; joint
    columns named by ``robot``'s joint names when it has them."""
    head = trajectory_columns(traj, robot)
    cols = [traj.t, traj.s, traj.q, traj.qd, traj.qdd]
    if traj.qddd is not None:
        cols.append(traj.qddd)
    cols.append(traj.tau)
    if traj.tau_rate is not None:
        cols.append(traj.tau_rate)
    data = np.column_stack([*cols, traj.tool_speed])
    try:
        np.savetxt(path, data, delimiter=",", header=",".join(head), comments="", fmt="%.9g")
    except OSError as exc:
        raise ProblemError(f"{path}: cannot write: {exc.strerror}") from None


def _out_dir(path) -> Path:
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".toptour-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ProblemError(f"--out {out}: cannot write there: {exc.strerror}") from None
    return out


def _search_settings(args, pf):
    """(problem file with the command line's overrides, method, seed, searcher options)."""
    from .tour.searchers import get as get_searcher
    from .tour.searchers.base import BUDGET_OPTIONS

    inner = dict(pf.inner)
    if args.n_grid is not None:
        inner["n_grid"] = args.n_grid
    if args.shape is not None:
        inner["shape"] = None if args.shape == "none" else args.shape
    if inner.get("shape") not in (None, "optimize"):
        raise ProblemError(f"shape: toptour solve searches orders on the paper's path, then "
                           f"optimises the shape of the best (shape = 'optimize'); a preset "
                           f"{inner['shape']!r} is for toptour evaluate")
    pf = dataclasses.replace(pf, inner=inner)
    method = args.method or pf.search["method"]
    seed = pf.search["seed"] if args.seed is None else args.seed
    options = dict(pf.search["options"])
    if method != pf.search["method"]:  # the file's options are its method's; keep the budget
        options = {k: v for k, v in options.items() if k in BUDGET_OPTIONS}
    try:
        get_searcher(method).make_options(options)
    except ProblemError as exc:
        raise ProblemError(f"{pf.source}: [search.options] {exc}") from None
    return pf, method, seed, options


def _fixed_shape_result(pf, res):
    """With a shaped answer: the paper's path of the search's own best order (for the
    side-by-side report and figures), else None."""
    fixed = res.extra.get("fixed_shape")
    if not fixed or not fixed.get("order"):
        return None
    inner = pf.inner
    return pf.problem.evaluate(fixed["order"], method=inner["method"], n_grid=inner["n_grid"],
                               scheme=inner["scheme"], configs=fixed.get("configs"))


def _write_solve_outputs(args, pf, res, out, record, reference=None) -> list[Path]:
    """trajectory.csv, the figures and result.json; returns the files written."""
    from .io.plot import save_paper_figures

    files = []
    if reference is not None and reference.success:
        record["paper_path"] = {"order": reference.order, "duration": reference.duration,
                                "tool_path_length": reference.timing.tool_path_length()}
    if res.result is not None:
        if "shape" in res.result.extra:  # an optimised shape: keep the path itself
            record["path"] = {**_path_record(res.result.path), "grid_counts": np.diff(
                res.result.discretization.grid.knot_index).tolist()}
        record["tool_path_length"] = res.result.timing.tool_path_length()
        traj = res.result.sample(args.dt)
        write_trajectory(out / "trajectory.csv", traj, pf.problem.robot)
        record["limit_ratios"] = res.result.limit_ratios()
        files.append(out / "trajectory.csv")
        record["trajectory"] = {"file": "trajectory.csv", "dt": args.dt,
                                "samples": int(traj.t.size)}
        if not args.no_figures:
            figs = save_paper_figures(pf.problem, res.order, res.result, out,
                                      history=res.history, reference=reference)
            files += figs
            record["figures"] = [Path(f).name for f in figs]
    try:
        (out / "result.json").write_text(json.dumps(plain(record), indent=1) + "\n")
    except OSError as exc:
        raise ProblemError(f"{out / 'result.json'}: cannot write: {exc.strerror}") from None
    return [out / "result.json", *files]


def _path_record(path) -> dict:
    """A path as plain data (knots, points, per-segment coefficients), for result.json."""
    return {"kind": type(path).__name__, "knots": path.knots.tolist(),
            "points": path.points.tolist(), "coeffs": np.asarray(path.coeffs).tolist()}


def _rebuild(pf, record, path) -> tuple:
    """The shaped result and the paper's path of a result file (to plot them again)."""
    from .model.path import PiecewiseCubicPath, PolynomialPath
    from .topp import TimingProblem
    from .topp.grid import grid_from_counts
    from .topp.registry import solve_discretization

    rec = record["path"]
    try:
        coeffs = np.asarray(rec["coeffs"], dtype=float)
        cls = PiecewiseCubicPath if coeffs.shape[1] == 4 else PolynomialPath
        shaped = cls(knots=np.asarray(rec["knots"], float),
                     points=np.asarray(rec["points"], float), coeffs=coeffs)
        counts = rec["grid_counts"]
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ProblemError(f"{path}: its 'path' record is damaged ({exc})") from None
    prob, inner = pf.problem, record["inner"]
    timing = TimingProblem(path=shaped, robot=prob.robot, limits=prob.limits,
                           boundary_speed=prob.boundary_speed, knot_speed=prob.knot_speed)
    res = solve_discretization(timing.discretize_on(grid_from_counts(shaped.knots, counts),
                                                    inner.get("scheme") or "hull"), "convex")
    ref = None
    if record.get("paper_path", {}).get("order"):
        ref = prob.evaluate(record["paper_path"]["order"], n_grid=inner["n_grid"],
                            scheme=inner.get("scheme"))
    return res, ref


def _print_solve(res, record, files, out) -> None:
    proven = {"optimal": "proven optimal for the discretized problem",
              "feasible": "best found (not proven optimal)"}
    fixed = res.extra.get("fixed_shape")
    if fixed and fixed.get("order") and "paper_path" in record:
        paper = record["paper_path"]
        print(f"paper's path: order {paper['order']}  T = {paper['duration']:.6f} s "
              f"({proven.get(fixed['status'], fixed['status'])}), tool path "
              f"{paper['tool_path_length']:.4f} m")
    if res.result is None:
        print(f"no feasible order: {res.extra.get('message', '')}; reasons: "
              f"{res.infeasible_reasons}")
    elif fixed and fixed.get("order") and "paper_path" in record:
        cut = 1 - res.duration / record["paper_path"]["duration"]
        conf = f"  configurations {res.configs}" if res.configs is not None else ""
        print(f"optimised shape: order {res.order}{conf}  T = {res.duration:.6f} s "
              f"({cut:.1%} less; a local optimum of the path family), tool path "
              f"{record['tool_path_length']:.4f} m")
    else:
        conf = f"  configurations {res.configs}" if res.configs is not None else ""
        print(f"best order {res.order}{conf}")
        print(f"T = {res.duration:.6f} s ({proven[res.status]}), tool path "
              f"{record['tool_path_length']:.4f} m")
    if res.result is not None and "limit_ratios" in record:
        print("limit use (worst on a dense resampling, 1 = at the limit): " + ", ".join(
            f"{k} {v:.4f}" for k, v in record["limit_ratios"].items() if k != "worst"))
    print(f"{res.n_evaluations} evaluations ({res.n_distinct} solved, "
          f"{res.n_cache_hits} from the cache, {record['from_store']} loaded from the "
          f"store), {res.wall_time:.1f} s, method {res.method}")
    print(f"wrote {len(files)} files to {out}/")


def cmd_solve(args) -> int:
    from . import __version__
    from .io.problem_file import load_problem
    from .io.store import ResultStore, StoreCache
    from .tour import search

    pf, method, seed, options = _search_settings(args, load_problem(args.file))
    inner = pf.inner
    out = _out_dir(args.out or Path("out") / Path(args.file).stem)
    store = ResultStore(args.store) if args.store else None
    cache = None if store is None else StoreCache(store, f"{pf.problem_key()}:search")
    try:
        res = search(pf.problem, method=method, seed=seed, n_grid=inner["n_grid"],
                     scheme=inner["scheme"], inner=inner["method"], workers=args.workers,
                     progress=False if args.quiet else None, cache=cache, options=options,
                     shape=inner.get("shape"), shape_options=pf.shape or None)
    finally:
        if store is not None:
            store.close()
    record = {"toptour": __version__, "problem_file": str(args.file),
              "problem_key": pf.problem_key(), "problem_toml": pf.text,
              "inner": inner, "search": res.to_dict(),
              "from_store": 0 if cache is None else cache.loaded}
    files = _write_solve_outputs(args, pf, res, out, record,
                                 reference=_fixed_shape_result(pf, res))
    if args.json:
        summary = dict(record["search"])
        summary.update({"tool_path_length": record.get("tool_path_length"),
                        "files": [str(f) for f in files]})
        print(json.dumps(plain(summary)))
    else:
        _print_solve(res, record, files, out)
    return EXIT_OK if res.result is not None else EXIT_FAIL


def cmd_plot(args) -> int:
    from .io.plot import save_paper_figures
    from .io.problem_file import loads_problem

    path = Path(args.result)
    try:
        record = json.loads(path.read_text())
    except OSError as exc:
        raise ProblemError(f"{path}: cannot read: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ProblemError(f"{path}: not valid JSON: {exc}") from None
    need = {"problem_toml": str, "search": dict, "inner": dict}
    for key, kind in need.items():
        if not isinstance(record, dict) or not isinstance(record.get(key), kind):
            raise ProblemError(f"{path}: not a toptour result file (no {key!r} {kind.__name__})")
    srch, inner = record["search"], record["inner"]
    for table, key in (("inner", "method"), ("inner", "n_grid"), ("search", "order")):
        if key not in record[table]:
            raise ProblemError(f"{path}: not a toptour result file (no {table}.{key})")
    if not srch.get("order"):
        raise ProblemError(f"{path}: the result has no feasible order to plot")
    pf = loads_problem(record["problem_toml"], source=str(record.get("problem_file", path)))
    ref = None
    if "path" in record:  # an optimised shape: its own path, and the paper's for comparison
        res, ref = _rebuild(pf, record, path)
    else:
        res = pf.problem.evaluate(srch["order"], method=inner["method"], n_grid=inner["n_grid"],
                                  scheme=inner.get("scheme"), configs=srch.get("configs"))
    if not res.success:
        raise ProblemError(f"{path}: its order is not feasible for its problem any more "
                           f"({res.status}: {res.message})")
    out = _out_dir(args.out or path.parent)
    figs = save_paper_figures(pf.problem, srch["order"], res, out, history=srch.get("history"),
                              reference=ref)
    for f in figs:
        print(f)
    return EXIT_OK


def _validation_suite():
    """The validation suite of the toptour checkout this command runs in (``validation/``)."""
    import importlib

    for root in (Path.cwd(), *Path.cwd().parents):
        if (root / "validation" / "suite.py").is_file() and (root / "src" / "toptour").is_dir():
            if str(root) not in sys.path:
                sys.path.insert(0, str(root))
            return importlib.import_module("validation.suite")
    raise ProblemError("validate: the validation suite lives in a toptour checkout "
                       "(validation/suite.py); run this command inside the checkout, or "
                       "'python -m validation' from its root")


def cmd_validate(args) -> int:
    run = _validation_suite().run

    report = run(quick=args.quick, out_dir=_out_dir(args.out), seed=args.seed,
                 log=(lambda *a, **k: None) if args.quiet else
                 (lambda *a, **k: print(*a, file=sys.stderr, **k)))
    print(f"wrote {report}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="toptour", description="Minimum-time multi-point traversal for robot arms.")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    e = sub.add_parser("evaluate", help="evaluate given orders (batch, resumable with --store)")
    e.add_argument("file", help="problem file (TOML)")
    e.add_argument("--orders", required=True, help="orders file: .csv (one per line) or .json")
    e.add_argument("--store", help="SQLite result store: reruns evaluate only what is missing")
    e.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    e.add_argument("--scheduler", help="Dask scheduler address, tcp://HOST:PORT")
    e.add_argument("--out", help="write the results to this .csv or .json file")
    e.add_argument("--method", help="inner method (default: the file's [inner] method)")
    e.add_argument("--n-grid", dest="n_grid", type=int, help="grid intervals N")
    e.add_argument("--scheme", help="discretization scheme")
    e.add_argument("--shape", choices=["none", "uniform", "chord", "centripetal", "optimize"],
                   help="the path through the points (default: the file's [inner] shape)")
    e.add_argument("--json", action="store_true", help="machine-readable results on stdout")
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    e.set_defaults(func=cmd_evaluate)

    so = sub.add_parser("solve", help="search the best order; write result, trajectory, figures")
    so.add_argument("file", help="problem file (TOML)")
    so.add_argument("--method", help="search method: ga, local, ga+local, surrogate, exact, "
                                     "exhaustive, scalable, auto (default: the file's "
                                     "[search] method)")
    so.add_argument("--seed", type=int, help="random seed (default: the file's)")
    so.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    so.add_argument("--n-grid", dest="n_grid", type=int, help="grid intervals N")
    so.add_argument("--shape", choices=["none", "optimize"],
                    help="optimize: shape the path of the best orders after the search "
                         "(default: the file's [inner] shape)")
    so.add_argument("--out", help="output directory (default: out/<file name>)")
    so.add_argument("--store", help="SQLite store of evaluations: a rerun resumes from it")
    so.add_argument("--dt", type=float, default=0.001,
                    help="trajectory sample step in s (default 0.001)")
    so.add_argument("--no-figures", action="store_true", help="skip the figures")
    so.add_argument("--json", action="store_true", help="machine-readable summary on stdout")
    so.add_argument("--quiet", action="store_true", help="no progress bar")
    so.set_defaults(func=cmd_solve)

    pl = sub.add_parser("plot", help="figures (paper's Fig. 3-7) from a saved result.json")
    pl.add_argument("result", help="result.json written by toptour solve")
    pl.add_argument("--out", help="output directory (default: the result's directory)")
    pl.set_defaults(func=cmd_plot)

    va = sub.add_parser("validate", help="run the validation suite (RBF vs convex vs toppra)")
    va.add_argument("--quick", action="store_true", help="reduced setting (seconds)")
    va.add_argument("--out", default="validation", help="output directory (default validation/)")
    va.add_argument("--seed", type=int, default=2024, help="seed of the random orders")
    va.add_argument("--quiet", action="store_true", help="no progress lines")
    va.set_defaults(func=cmd_validate)
    for action in sub.choices.values():  # --debug after the command name works too
        action.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)
    return p


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except KeyboardInterrupt:
        print("toptour: interrupted (stored results are kept; rerun to resume)", file=sys.stderr)
        return EXIT_INTERRUPT
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except ProblemError as exc:
        if debug:
            raise
        print(f"toptour: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except (ToptourError, Exception) as exc:  # noqa: BLE001 - the CLI reports, never dumps
        if debug:
            raise
        print(f"toptour: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAIL


if __name__ == "__main__":
    sys.exit(main())
