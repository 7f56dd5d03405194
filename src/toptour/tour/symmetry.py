"""When an order and its reverse take the same time (so a cache can key them together).

Time reversal. Let ``q(s)`` be the path of order L and ``q_r(s) = q(1 - s)`` the path of the
reversed order (true for the Hermite path and the not-a-knot spline on uniform knots). A
motion ``s(t)`` along ``q`` run backwards, ``sigma(t) = 1 - s(T - t)``, moves along ``q_r`` with
joint velocity ``-qd`` and the *same* joint acceleration at mirrored times. Hence it respects
the same limits if

- the dynamics are even in the joint velocity, ``ID(q, -qd, qdd) = ID(q, qd, qdd)`` (true for
  any dynamics quadratic in qd; checked numerically), so torques are identical and torque
  limits need not be symmetric; joint acceleration limits need not be symmetric either;
- joint velocity limits are symmetric (``lower = -upper``) and the tool speed limit is a
  bound on a norm;
- the boundary speeds are equal and the knot speeds equal their own reverse;
- the discretization is mirror-symmetric: the grid (``make_grid`` with N not divisible by the
  number of segments is not) and the scheme (``"hull"``, ``"endpoints"`` and ``"midpoint"`` are;
  ``"interpolation"`` and ``"collocation"`` take the right-hand segment or the left end);
- the inner method returns the optimum of the discretized problem (its registry entry is
  ``exact``; toppra's greedy pass is not optimal, so not exactly symmetric).

Then ``T(L) = T(reversed L)`` up to the solver's tolerance, and the cache keys an order and
its reverse together (:func:`reversal_symmetry` checks all of the above).
"""

from __future__ import annotations

import numpy as np

from ..errors import ProblemError
from ..model.path import make_path
from ..topp.grid import make_grid
from ..topp.registry import InnerSettings
from .nodes import NodeSet

#: schemes whose rows map onto themselves under s -> 1 - s
MIRROR_SCHEMES = ("hull", "endpoints", "midpoint")


def dynamics_even(problem, n_states: int = 16) -> bool:
    """Whether ``ID(q, -qd, qdd) == ID(q, qd, qdd)`` at random states near the points.

    Relative tolerance 1e-9; the probe states come from a fixed seed, so the answer is
    deterministic.
    """
    rng = np.random.default_rng(7)
    nodes = NodeSet.of(problem)
    lo, hi = nodes.q.min(axis=0), nodes.q.max(axis=0)
    q = lo + (hi - lo + 1.0) * rng.random((n_states, lo.size))
    qd = rng.normal(size=q.shape) * 3.0
    qdd = rng.normal(size=q.shape) * 3.0
    t1 = problem.robot.inverse_dynamics(q, qd, qdd)
    t2 = problem.robot.inverse_dynamics(q, -qd, qdd)
    return bool(np.allclose(t1, t2, rtol=1e-9, atol=1e-9 * (1.0 + np.abs(t1).max())))


def _limits_mirror(problem) -> str | None:
    """Why the limits are not symmetric under time reversal (None if they are)."""
    vel = problem.limits.get("velocity")
    if vel is not None and not vel.symmetric:
        return "the joint velocity limits are not symmetric (lower != -upper)"
    return None


def segment_symmetry(problem, inner: InnerSettings | None = None, *,
                     scheme: str | None = None, method: str = "convex") -> bool:
    """Whether one path segment and its mirror image (speeds swapped) take the same time.

    The per-segment version of :func:`reversal_symmetry`: a segment's grid is uniform, so
    only the scheme, the inner method, the limits and the dynamics matter.
    """
    if inner is None:
        inner = InnerSettings.create(method, 200, scheme)
    return (inner.entry.exact and inner.scheme in MIRROR_SCHEMES
            and _limits_mirror(problem) is None and dynamics_even(problem))


def reversal_symmetry(problem, n_grid: int = 200, scheme: str | None = None,
                      method: str = "convex", inner: InnerSettings | None = None
                      ) -> tuple[bool, str]:
    """Whether ``T(L) == T(reversed L)`` holds for every order of ``problem``, and why (not).

    Returns
    -------
    (bool, str)
        The verdict and the reason (the first condition that fails, or a summary).
    """
    if inner is None:
        inner = InnerSettings.create(method, n_grid, scheme)
    n_grid, scheme = inner.n_grid, inner.scheme
    if not inner.entry.exact:
        return False, (f"inner method {inner.method!r} does not return the exact optimum of "
                       f"the discretized problem")
    if scheme not in MIRROR_SCHEMES:
        return False, f"scheme {scheme!r} is not mirror-symmetric (one-sided at knots)"
    why = _limits_mirror(problem)
    if why:
        return False, why
    b0, b1 = problem.boundary_speed
    if b0 != b1:
        return False, f"boundary speeds differ ({b0} and {b1} m/s)"
    n_c = problem.n_points
    if problem.knot_speed is not None:
        ks = np.broadcast_to(np.asarray(problem.knot_speed, dtype=float), (n_c - 2,))
        if not np.array_equal(ks, ks[::-1]):
            return False, "knot speeds are not a palindrome"
    grid = make_grid(np.linspace(0.0, 1.0, n_c), n_grid)
    counts = np.diff(grid.knot_index)
    if not np.array_equal(counts, counts[::-1]) or not np.allclose(
            grid.s + grid.s[::-1], 1.0, rtol=0, atol=1e-12):
        return False, (f"the grid of {n_grid} intervals over {n_c - 1} segments is not "
                       f"mirror-symmetric (intervals per segment {counts.tolist()})")
    rng = np.random.default_rng(20240611)  # a fixed probe: the verdict is deterministic
    nodes = NodeSet.of(problem)
    pts = nodes.q[list(nodes.random_tour(rng))]
    s = np.linspace(0.0, 1.0, 13)
    try:
        fwd = make_path(pts, kind=problem.path)(s)
        bwd = make_path(pts[::-1], kind=problem.path)(1.0 - s)
    except ProblemError as exc:
        return False, f"could not probe the path's reversal: {exc}"
    scale = 1.0 + np.abs(pts).max()
    if not np.allclose(fwd, bwd, rtol=0, atol=1e-9 * scale):
        return False, f"the {problem.path!r} path of a reversed order is not q(1 - s)"
    if not dynamics_even(problem):
        return False, "the robot's inverse dynamics are not even in the joint velocity"
    return True, (f"time-reversal symmetric: dynamics even in qd, equal boundary speeds, "
                  f"palindromic knot speeds, mirror-symmetric grid and scheme {scheme!r}")


