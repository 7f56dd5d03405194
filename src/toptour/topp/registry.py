"""Inner solvers behind one registry, and :func:`solve`, the one way to run any of them.

Each back end module (:mod:`toptour.topp.solvers`) registers an :class:`InnerSolver`: its name,
its options type (a frozen dataclass, validated), the schemes it supports and its default
scheme, and what it guarantees. Every default lives in its entry, once; a caller that needs a
guarantee asks for it (:func:`exact_solver`: the optimum of the discretized problem, as the
exact tour search needs) instead of naming a back end.

:func:`solve` runs the solver and then the certificate (:mod:`toptour.topp.certify`): a profile
is "optimal" (exact solvers) or "feasible" (others) only once it holds every limit in the
original units; dense-resampling uses above 1 + 1e-3 of the "hull" scheme are mended by adding
the rows at those points and solving again (a profile passes up to 1 + 5e-3), grid failures by
one solve at the scale of the profile itself; what still fails is "inaccurate", with the worst
violation in the message.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .._validate import as_choice, make_options
from ..errors import ProblemError
from .certify import check, dense_rows
from .result import Status

#: rounds of dense rows the certificate may add before it gives up
MAX_REFINEMENTS = 3
#: a dense limit use above 1 + this is mended (rows added), though up to 1 + DENSE_TOL passes
REFINE_TOL = 1e-3


@dataclass(frozen=True)
class InnerSolver:
    """One inner back end.

    Attributes
    ----------
    name : str
    options : type
        A frozen dataclass of the back end's options (validated in its ``__post_init__``).
    schemes : tuple of str
        Discretization schemes it supports.
    default_scheme : str
    exact : bool
        Returns the optimum of toptour's discretized program (so its T is a pure function of
        the data, reversal symmetric where the problem is, and sums exactly over path
        segments: what the exact tour search and the reversal cache rely on).
    optimal : bool
        Its "optimal" is an optimum of the program it solves (the RBF method's own program);
        certified results of a solver without it are "feasible".
    duals : bool
        Returns the multiplier of every row (``result.extra["duals"]``).
    knot_speeds : bool
        Imposes prescribed interior knot speeds.
    third_order : bool
        Imposes third-order limits (jerk, torque rate); :func:`solve` refuses a problem with
        such limits for a solver without it, rather than return a motion that ignores them.
    solve_discretization : callable or None
        ``(Discretization, options) -> Parameterization`` (uncertified), for solvers of the
        discretized program; the certificate can add rows and call it again.
    solve_timing : callable or None
        ``(TimingProblem, n_grid, scheme, options) -> Parameterization`` for solvers that build
        their own discretization (toppra, RBF).
    warm_up : callable or None
        Run once in a process before it starts workers (compiled code: compile or load it
        there, not in every worker at once).
    description : str
    """

    name: str
    options: type
    schemes: tuple
    default_scheme: str
    exact: bool = False
    optimal: bool = False
    duals: bool = False
    knot_speeds: bool = True
    third_order: bool = False
    solve_discretization: Callable | None = None
    solve_timing: Callable | None = None
    warm_up: Callable | None = None
    description: str = ""

    def make_options(self, options: dict):
        """The options object from keyword values; unknown names raise a clear error."""
        return make_options(self.options, options, f"inner method {self.name!r}")


_SOLVERS: dict[str, InnerSolver] = {}
#: names that stand for another entry (``"convex"``: the default exact solver)
_ALIASES: dict[str, str] = {}


def register(entry: InnerSolver) -> InnerSolver:
    """Add a back end to the registry (each solver module calls this once)."""
    if entry.name in _SOLVERS:
        raise ValueError(f"inner solver {entry.name!r} registered twice")
    _SOLVERS[entry.name] = entry
    return entry


def alias(name: str, target: str) -> None:
    _ALIASES[name] = target


def names() -> tuple[str, ...]:
    """Every method name :func:`solve` accepts."""
    return tuple(sorted({*_SOLVERS, *_ALIASES}))


def get(method: str) -> InnerSolver:
    """The entry of ``method`` (an alias resolves to its target)."""
    if not isinstance(method, str) or method not in _SOLVERS and method not in _ALIASES:
        raise ProblemError(f"method: unknown inner method {method!r}; choose one of "
                           f"{list(names())}")
    return _SOLVERS[_ALIASES.get(method, method)]


def exact_solver() -> InnerSolver:
    """The default solver that returns the optimum of the discretized problem."""
    return get("convex")


def resolve(method: str, options: dict) -> tuple[InnerSolver, dict]:
    """(entry, remaining options): ``method="convex"`` with ``backend=`` picks that back end."""
    options = dict(options)
    if method == "convex" and "backend" in options:
        backend = options.pop("backend")
        entry = get(as_choice("backend", backend, [n for n, e in _SOLVERS.items() if e.exact]))
    else:
        entry = get(method)
    return entry, options


def default_scheme(method: str) -> str:
    return get(method).default_scheme


def check_scheme(entry: InnerSolver, scheme: str | None) -> str:
    if scheme is None:
        return entry.default_scheme
    if scheme not in entry.schemes:
        raise ProblemError(f"scheme: inner method {entry.name!r} supports {list(entry.schemes)},"
                           f" got {scheme!r}")
    return scheme


@dataclass(frozen=True)
class InnerSettings:
    """An inner method with its scheme, grid and options: what every solve of a search shares.

    Built by :meth:`create` (validated once); the same settings give the same answer.
    """

    method: str = "convex"
    n_grid: int = 200
    scheme: str = "hull"
    options: tuple = field(default=())  # sorted (name, value) pairs, the entry's options

    @classmethod
    def create(cls, method: str = "convex", n_grid: int = 200, scheme: str | None = None,
               **options) -> InnerSettings:
        entry, opts = resolve(method, options)
        entry.make_options(opts)  # validates
        scheme = check_scheme(entry, scheme)
        return cls(method=entry.name, n_grid=n_grid, scheme=scheme,
                   options=tuple(sorted(opts.items())))

    @property
    def entry(self) -> InnerSolver:
        return get(self.method)

    @property
    def option_dict(self) -> dict:
        return dict(self.options)

    def describe(self) -> dict:
        return {"method": self.method, "n_grid": self.n_grid, "scheme": self.scheme,
                "options": self.option_dict}


def solve(timing, method: str = "convex", n_grid: int = 200, scheme: str | None = None,
          **options):
    """Minimum-time parameterization of ``timing``'s path, certified.

    Parameters
    ----------
    timing : toptour.topp.TimingProblem
    method : str
        A registered inner method (:func:`names`): ``"convex"`` (the default exact solver),
        ``"clarabel"``, ``"cvxpy"``, ``"toppra"``, ``"rbf"``, ...
    n_grid : int
        Number of grid intervals N (the grid has N + 1 points and contains every knot).
    scheme : str, optional
        Where constraints hold; default the method's own (``"hull"`` for the convex solvers).
    **options
        The method's options (see its options type, e.g.
        :class:`toptour.topp.solvers.clarabel_.ClarabelOptions`); ``method="convex"`` also
        takes ``backend`` (the name of an exact back end).

    Returns
    -------
    toptour.topp.Parameterization
    """
    entry, opts = resolve(method, options)
    opts = entry.make_options(opts)
    scheme = check_scheme(entry, scheme)
    if timing.knot_speed is not None and not entry.knot_speeds:
        raise ProblemError(f"knot_speed: method={entry.name!r} cannot impose interior knot "
                           f"speeds; use method='convex' (or knot_speed=None)")
    check_third_order(entry, timing)
    if entry.solve_discretization is not None:
        return solve_discretization(timing.discretize(n_grid, scheme), entry, opts)
    return certified(entry.solve_timing(timing, n_grid, scheme, opts), entry)


def check_third_order(entry: InnerSolver, timing) -> None:
    """Refuse third-order limits (jerk, torque rate) for a solver that cannot impose them."""
    fams = [c.family for c in timing.limits.of_order(3)]
    if fams and not entry.third_order:
        able = sorted(n for n, e in _SOLVERS.items() if e.third_order)
        raise ProblemError(f"method: inner method {entry.name!r} cannot impose the third-order "
                           f"limits {fams}; use method={able[0]!r}" if able else
                           f"method: no inner method imposes the third-order limits {fams}")


def solve_discretization(disc, entry: InnerSolver | str = "convex", options=None):
    """Solve a :class:`~toptour.topp.discretization.Discretization` and certify the result."""
    if isinstance(entry, str):
        entry = get(entry)
    check_third_order(entry, disc.timing)
    if options is None or isinstance(options, dict):
        options = entry.make_options(options or {})
    res = entry.solve_discretization(disc, options)
    refinements, rescaled = 0, False
    while res.has_profile:
        cert = check(res.discretization, res.a, res.b, refinements=refinements)
        if not cert.grid_ok:
            again = None if rescaled else _rescaled(res, entry, options)
            if again is None:
                return _untrusted(res, cert)
            res, rescaled = again, True
        elif (cert.worst_dense or 0.0) > 1 + REFINE_TOL and refinements < MAX_REFINEMENTS:
            # mend well before the tolerance: the check points are samples, and between them
            # the use can rise a little further
            again = _refined(res, entry, options)
            if again is None:
                return _trusted(res, entry, cert) if cert.ok else _untrusted(res, cert)
            res, refinements = again, refinements + 1
        else:
            return _trusted(res, entry, cert) if cert.ok else _untrusted(res, cert)
    return res


def certified(res, entry: InnerSolver, points=None):
    """The certificate of a result from a solver that built its own discretization."""
    if not res.has_profile:
        return res
    cert = res.certificate
    if cert is None:
        cert = check(res.discretization, res.a, res.b, points=points)
    return _trusted(res, entry, cert) if cert.ok else _untrusted(res, cert)


def _trusted(res, entry, cert):
    status = res.status
    if status == Status.OPTIMAL and not (entry.exact or entry.optimal):
        status = Status.FEASIBLE
    return replace(res, status=status, certificate=cert)


def _untrusted(res, cert):
    return replace(res, status=Status.INACCURATE, certificate=cert,
                   message=f"{res.message}; not certified: {cert.describe()}")


def _refined(res, entry, options):
    """Solve again with the rows of the dense points where a limit is exceeded."""
    disc = res.discretization
    found = dense_rows(disc, res.a, res.b)
    if found is None:
        return None
    new_rows, new_bounds = found
    disc = disc.with_rows(*new_rows)
    if new_bounds is not None:
        disc = disc.with_bounds(*new_bounds)
    return entry.solve_discretization(disc, options)


def _rescaled(res, entry, options):
    """One more solve, scaled by the profile's own typical a (None if that changes nothing)."""
    a = res.a[res.a > 0]
    if a.size == 0:
        return None
    sigma = float(np.median(a))
    disc = res.discretization
    if not np.isfinite(sigma) or abs(np.log(sigma / disc.scale)) < np.log(2.0):
        return None
    again = entry.solve_discretization(replace(disc, scale=sigma), options)
    return again if again.has_profile else None


__all__ = ["InnerSettings", "InnerSolver", "MAX_REFINEMENTS", "alias", "certified",
           "check_scheme", "check_third_order", "default_scheme", "exact_solver", "get",
           "names", "register", "resolve", "solve", "solve_discretization"]
