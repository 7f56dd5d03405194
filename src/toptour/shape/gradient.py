"""dT/dtheta from the inner solver's duals (envelope theorem), without re-solving.

At the optimum ``(x*, z*)`` of the cone program ``min q'x s.t. A x + s = b, s in K`` whose data
depend on the shape parameters theta, the optimal value V(theta) has (where the optimum is
unique and the active set is stable)

    dV/dtheta = (dq/dtheta)' x* - z*' (db/dtheta - dA/dtheta x*),

so T = V / sqrt(sigma) needs only the derivative of the *data*: the rows' coefficients and
bounds (through q, q', q'' and m, c, g along the path), the prescribed ``a`` at the knots
(through ``|J q'|``) and the grid (the objective's ``2 ds_k`` and the rows' ``1/ds_k`` when
knots move). The scaling sigma and the row weights are held fixed (V/sqrt(sigma) does not
depend on them).

How the data derivative is obtained. The discretization is a pointwise function of the path
data, and every shape parameter is local: a point's knot, tangent and acceleration change
only its two adjacent pieces, a bubble only its own piece. So parameters whose (slightly
dilated) interval ranges do not overlap are perturbed *together* in one forward difference
of the discretization (a graph colouring, as in sparse Jacobian estimation), and the change
of each interval's terms is credited to the one parameter whose range holds it. A gradient
then costs ``colours x kinds`` discretizations (3 x (1 + n) for knots and tangents, 3 n more
for C2 accelerations, 2 (m + 1) n for bubbles), whatever the number of points, and no solve.
The discretization itself is a black box here: schemes, merged bounds, Bernstein rows and
prescribed speeds are all differentiated the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._util import lazy_module
from . import _inner
from .families import Family, Theta

sp = lazy_module("scipy.sparse")


@dataclass(frozen=True)
class Member:
    index: int  # into Theta.flat()
    eps: float  # forward-difference step (units of the parameter)
    lo: int  # interval range credited to it (inclusive)
    hi: int


@dataclass(frozen=True)
class Group:
    kind: str  # "knots", "tangents", "accel", "bubble"
    members: tuple[Member, ...]


def _ranges(knot_index: np.ndarray, N: int):
    """Interval ranges (dilated by one interval each side) of point and piece parameters."""
    K = knot_index
    n_c = K.size

    def point(i):
        lo = K[max(i - 1, 0)] - 1
        hi = K[min(i + 1, n_c - 1)]
        return max(lo, 0), min(hi, N - 1)

    def piece(i):
        return max(K[i] - 1, 0), min(K[i + 1], N - 1)

    return point, piece


def _colour(members: list[Member]) -> list[list[Member]]:
    """Greedy colouring: members with disjoint ranges share a group."""
    groups: list[list[Member]] = []
    ends: list[int] = []
    for m in sorted(members, key=lambda m: m.lo):
        for g, end in enumerate(ends):
            if m.lo > end:
                groups[g].append(m)
                ends[g] = m.hi
                break
        else:
            groups.append([m])
            ends.append(m.hi)
    return groups


def make_groups(family: Family, theta: Theta, knot_index: np.ndarray, N: int,
                rel_step: float = 1e-6) -> list[Group]:
    """Perturbation groups for the blocks of theta that move with the family's variables."""
    n_c, n = family.n_c, family.n
    point, piece = _ranges(knot_index, N)
    kinds = family.free_kinds()
    h = np.diff(theta.knots)
    hbar = family._hbar(theta.knots)
    out: list[Group] = []
    off = n_c - 2
    if kinds["knots"]:
        ms = [Member(i - 1, rel_step * min(h[i - 1], h[i]), *point(i)) for i in range(1, n_c - 1)]
        out += [Group("knots", tuple(g)) for g in _colour(ms)]
    if kinds["tangents"]:
        norm = np.linalg.norm(theta.tangents, axis=1)
        scale = np.maximum(norm, family.tscale / hbar)
        for j in range(n):
            ms = [Member(off + i * n + j, rel_step * scale[i], *point(i)) for i in range(n_c)]
            out += [Group("tangents", tuple(g)) for g in _colour(ms)]
    off2 = off + n_c * n
    if theta.accel is not None:
        if kinds["accel"]:
            scale = np.maximum(np.linalg.norm(theta.accel, axis=1), family.tscale / hbar**2)
            for j in range(n):
                ms = [Member(off2 + i * n + j, rel_step * scale[i], *point(i))
                      for i in range(n_c)]
                out += [Group("accel", tuple(g)) for g in _colour(ms)]
        off2 += n_c * n
    if theta.bubble is not None and kinds["bubble"]:
        n_seg, m1, _ = theta.bubble.shape
        for k in range(m1):
            for j in range(n):
                ms = [Member(off2 + (i * m1 + k) * n + j, rel_step * family.chord[i], *piece(i))
                      for i in range(n_seg)]
                out += [Group("bubble", tuple(g)) for g in _colour(ms)]
    return out


@dataclass
class GradientInfo:
    n_discretizations: int
    leak: float  # largest relative change credited to no parameter (0 when ranges are right)


def _differences(family, theta, sol, discretize, rel_step, central):
    """Yield (group, DataChange) for every perturbation group, forward or central."""
    disc = sol.disc
    groups = make_groups(family, theta, disc.grid.knot_index, disc.n_intervals, rel_step)
    flat0 = theta.flat()
    for g in groups:
        delta = np.zeros_like(flat0)
        for m in g.members:
            delta[m.index] = m.eps
        ch = _inner.data_change(sol, discretize(family.unflatten(flat0 + delta)))
        if central:
            cm = _inner.data_change(sol, discretize(family.unflatten(flat0 - delta)))
            ch = _inner.DataChange(rows=0.5 * (ch.rows - cm.rows), w=0.5 * (ch.w - cm.w),
                                   ds=0.5 * (ch.ds - cm.ds))
        yield g, ch


def theta_gradient(family: Family, theta: Theta, sol: _inner.Solution, discretize,
                   rel_step: float = 1e-6, central: bool = False, linearize: bool = False):
    """d value / d theta_s (layout of :meth:`Theta.flat`) from the duals of ``sol``.

    Parameters
    ----------
    family : Family
    theta : Theta
        The parameters ``sol`` was solved at.
    sol : toptour.shape._inner.Solution
        Time or phase-1 solution (optimal) on the discretization of ``theta``.
    discretize : callable Theta -> Discretization
        The same grid rule (intervals per piece) and scheme as ``sol``.
    central : bool
        Central instead of forward differences of the discretization (twice the cost).
    linearize : bool
        Also return the data's first-order dependence on the free parameters (for the
        trust-region step), from the same differences.

    Returns
    -------
    grad : array (len(theta.flat()),)
        Zero for blocks that do not move with the family's variables.
    info : GradientInfo
    lin : (Linearization, index (nxi,), unit (nxi,)) if ``linearize``: column j is
        theta_s component ``index[j]`` in units of ``unit[j]``.
    """
    disc = sol.disc
    N = disc.n_intervals
    flat0 = theta.flat()
    grad = np.zeros_like(flat0)
    n_disc = 0
    leak = 0.0
    total = 0.0
    k = sol.sr.k
    order = np.argsort(k, kind="stable")
    starts = np.searchsorted(k[order], np.arange(N + 1))
    cols = {"rows": ([], [], []), "w": ([], [], []), "ds": ([], [], [])}
    members = []
    for g, ch in _differences(family, theta, sol, discretize, rel_step, central):
        n_disc += 2 if central else 1
        contrib = _inner.value_change(sol, ch)
        credited = np.zeros(N, bool)
        for m in g.members:
            grad[m.index] = contrib[m.lo:m.hi + 1].sum() / m.eps
            credited[m.lo:m.hi + 1] = True
            if linearize:
                j = len(members)
                members.append(m)
                f = 1.0 / rel_step  # change per eps, times unit = eps / rel_step
                # every row of the range, zeros included: the sparsity stays fixed
                r = order[starts[m.lo]:starts[m.hi + 1]]
                cols["rows"][0].append(r)
                cols["rows"][2].append(ch.rows[r] * f)
                cols["rows"][1].append(np.full(r.size, j))
                iv = np.arange(m.lo, m.hi + 1)
                for name in ("w", "ds"):
                    cols[name][0].append(iv)
                    cols[name][2].append(getattr(ch, name)[iv] * f)
                    cols[name][1].append(np.full(iv.size, j))
        leak = max(leak, float(np.abs(contrib[~credited]).sum()))
        total = max(total, float(np.abs(contrib).sum()))
    info = GradientInfo(n_discretizations=n_disc, leak=leak / total if total else 0.0)
    if not linearize:
        return grad, info
    nxi = len(members)

    def mat(name, n_rows):
        r, c, v = cols[name]
        if not r:
            return sp.csc_matrix((n_rows, nxi))
        return sp.csc_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))),
                             shape=(n_rows, nxi))

    lin = _inner.Linearization(rows=mat("rows", k.size), w=mat("w", N), ds=mat("ds", N))
    index = np.array([m.index for m in members], dtype=int)
    unit = np.array([m.eps / rel_step for m in members])
    return grad, info, (lin, index, unit)


def vjp(family: Family, x: np.ndarray, g_theta: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """``(d theta_s / dx)' g_theta``: the gradient in the family's variables.

    Tangents, accelerations and bubbles enter ``theta`` linearly (scaled) for fixed knots, so
    their blocks are exact products; the knot logits go through central differences of the
    cheap map ``x -> theta``.
    """
    x = np.asarray(x, dtype=float)
    th = family.theta(x)
    gt = _split(family, g_theta)
    out = np.zeros_like(x)
    hbar = family._hbar(th.knots)
    mode = family.spec.tangents
    if mode == "free":
        out[family.sl["tangents"]] = (gt.tangents * (family.tscale / hbar)[:, None]).ravel()
    elif mode == "magnitude":
        out[family.sl["tangents"]] = np.sum(gt.tangents * th.tangents, axis=1)
    elif mode == "joint":
        out[family.sl["tangents"]] = (gt.tangents * th.tangents).ravel()
    if family.spec.c2:
        out[family.sl["accel"]] = (gt.accel * (family.tscale / hbar**2)[:, None]).ravel()
    if family.spec.bubble:
        out[family.sl["bubble"]] = (gt.bubble * family.chord[:, None, None]).ravel()
    if "knots" in family.sl:
        sl = family.sl["knots"]
        for j in range(sl.start, sl.stop):
            e = np.zeros_like(x)
            e[j] = step
            d = (family.theta(x + e).flat() - family.theta(x - e).flat()) / (2 * step)
            out[j] = float(d @ g_theta)
    return out


def _split(family: Family, flat) -> Theta:
    """A flat theta-gradient as a :class:`Theta` (knots entry padded with zeros at the ends)."""
    t = family.unflatten(flat)
    return replace(t, knots=np.concatenate([[0.0], np.asarray(flat)[:family.n_c - 2], [0.0]]))


def central_difference(obj, x, g, j: int, steps=(1e-3, 3e-4, 1e-4)):
    """Central difference of re-solved T (s) along variable ``j`` of ``x`` where the active set
    is stable (the one-sided differences agree within 1e-3, relative to ``|dT|`` or to 1e-3 of
    the largest entry of the gradient ``g``), at the largest such step; None if T has a kink
    within every step. The independent check of the dual gradient (``obj`` is a
    :class:`~toptour.shape.optimize.ShapeObjective`; ``obj.time(x).value`` is T).

    Variables are scaled to order one; much smaller steps drown in the solver's 1e-8
    tolerance (the difference quotient wanders by ~1e-3 relative at h = 1e-5)."""
    T0 = obj.time(x).value
    for h in steps:
        e = np.zeros_like(x)
        e[j] = h
        fp = (obj.time(x + e).value - T0) / h
        fm = (T0 - obj.time(x - e).value) / h
        fd = 0.5 * (fp + fm)
        if abs(fp - fm) <= 1e-3 * max(abs(fd), 1e-3 * np.abs(g).max()):
            return fd
    return None
