"""Inner solvers: one entry point, :func:`solve`, over every method.

``method="convex"``: the second-order cone program (:mod:`toptour.topp.convex`);
``method="toppra"``: toppra's reachability analysis on the same path and grid, the independent
cross-check (:mod:`toptour.topp.toppra_backend`);
``method="rbf"``: the paper's radial-basis-function discretization of a(s) (section 3.1,
eq. 15-21), solved by CVXPY/Clarabel or SLSQP (:mod:`toptour.topp.rbf`).
"""

from __future__ import annotations

from .._validate import as_choice
from .convex import solve_convex
from .rbf import solve_rbf
from .toppra_backend import solve_toppra

METHODS = ("convex", "toppra", "rbf")
DEFAULT_SCHEME = {"convex": "hull", "toppra": "interpolation", "rbf": "rbf-grid"}


def solve(timing, method: str = "convex", n_grid: int = 200, scheme: str | None = None,
          **options):
    """Minimum-time parameterization of ``timing``'s path.

    Parameters
    ----------
    timing : toptour.timing.TimingProblem
    method : {"convex", "toppra", "rbf"}
    n_grid : int
        Number of grid intervals N (the grid has N + 1 points and contains every knot).
    scheme : str, optional
        Where constraints hold; default "hull" for convex, "interpolation" for toppra,
        "rbf-grid" (grid points, both sides at knots; the only choice) for rbf.
    **options
        Passed to the method: ``backend``, ``tol``, ``max_iter`` for convex;
        ``solver_wrapper`` for toppra; ``delta``, ``eps``, ``solver`` ("cvxpy" | "slsqp"),
        ``refine``, ``tol``, ``max_iter`` for rbf.

    Returns
    -------
    toptour.result.Parameterization
    """
    as_choice("method", method, METHODS)
    scheme = DEFAULT_SCHEME[method] if scheme is None else scheme
    if method == "toppra":
        return solve_toppra(timing, n_grid=n_grid, scheme=scheme, **options)
    if method == "rbf":
        return solve_rbf(timing, n_grid=n_grid, scheme=scheme, **options)
    return solve_convex(timing.discretize(n_grid, scheme), **options)


__all__ = ["solve", "solve_convex", "solve_rbf", "solve_toppra", "METHODS"]
