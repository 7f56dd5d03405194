"""Reachability analysis (TOPP-RA's backward / forward passes), batched over many programs.

For screening many moves the window programs of :mod:`toptour.tour.incremental` need a fast
feasible profile, not the last 0.3% of optimality: Pham and Pham's reachability analysis gives
one in two sweeps over the grid, each step a 2-variable linear program per interval; here it is
vectorized over a batch of discretizations with the same interval count.

Every row of a :class:`~toptour.topp.discretization.Discretization` reads
``lo <= P a_k + Q a_{k+1} <= hi`` on its interval ``k`` (first-order bound rows
``P a_k + Q a_{k+1} <= hi``), so interval ``k`` is a polygon of half-planes
``alpha x + beta y <= gamma`` in ``(x, y) = (a_k, a_{k+1})``.

- Backward: ``K_N`` = the prescribed end value (or ``[0, inf)``); ``K_k`` = the ``x`` range of
  the polygon of interval ``k`` with ``y`` in ``K_{k+1}`` (its extreme vertices).
- Forward (greedy): from the prescribed start, ``a_{k+1}`` = the largest ``y`` in ``K_{k+1}``
  that the polygon allows with ``x = a_k``.

The profile is then checked against every row (relative tolerance ``tol``); a batch entry
that is empty or fails is +inf. A passing profile is feasible for its program, so its time
``sum 2 ds / (sqrt(a_k) + sqrt(a_{k+1}))`` is an upper bound on the program's optimum (the
greedy pass is within a fraction of a percent of it on the paper's paths).
"""

from __future__ import annotations

import numpy as np

#: relative tolerance of the final row check
TOL = 1e-7
_BIG = 1e30


def halfplanes(disc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Half-planes of each interval in the scaled variables ``a / disc.scale``.

    Returns
    -------
    alpha, beta, gamma : arrays (N, C)
        ``alpha x + beta y <= gamma`` (padded with ``0 x + 0 y <= 1``).
    """
    N = disc.n_intervals
    sc = disc.scale
    parts_k, parts_a, parts_b, parts_g = [], [], [], []
    if disc.P.size:
        k = np.repeat(disc.interval, disc.P.shape[1])
        P, Q = disc.P.ravel() * sc, disc.Q.ravel() * sc
        for bound, sign in ((disc.hi.ravel(), 1.0), (disc.lo.ravel(), -1.0)):
            fin = np.isfinite(bound)
            parts_k.append(k[fin])
            parts_a.append(sign * P[fin])
            parts_b.append(sign * Q[fin])
            parts_g.append(sign * bound[fin])
    if disc.bound_interval.size:
        fin = disc.bound_hi < 1e29
        parts_k.append(disc.bound_interval[fin])
        parts_a.append(disc.bound_P[fin] * sc)
        parts_b.append(disc.bound_Q[fin] * sc)
        parts_g.append(disc.bound_hi[fin])
    if not parts_k:
        z = np.zeros((N, 1))
        return z, z, np.ones((N, 1))
    k = np.concatenate(parts_k)
    a, b, g = (np.concatenate(x) for x in (parts_a, parts_b, parts_g))
    # normalise each half-plane (scale-free tolerances)
    nrm = np.maximum(np.hypot(a, b), 1e-300)
    a, b, g = a / nrm, b / nrm, g / nrm
    # a box per interval from the pure bounds on x or y (first-order limits), then drop the
    # half-planes that no point of the box can violate
    xcap = np.full(N, np.inf)
    ycap = np.full(N, np.inf)
    on_x = (np.abs(b) < 1e-12) & (a > 0)
    on_y = (np.abs(a) < 1e-12) & (b > 0)
    np.minimum.at(xcap, k[on_x], g[on_x] / a[on_x])
    np.minimum.at(ycap, k[on_y], g[on_y] / b[on_y])
    ycap[:-1] = np.minimum(ycap[:-1], xcap[1:])  # a_{k+1} is the next interval's x
    with np.errstate(invalid="ignore"):
        worst = np.maximum(a, 0) * xcap[k] + np.maximum(b, 0) * ycap[k]
    worst = np.where(np.isnan(worst), np.inf, worst)
    keep = (worst > g - 1e-12 * np.abs(g)) | on_x | on_y
    k, a, b, g = k[keep], a[keep], b[keep], g[keep]
    order = np.argsort(k, kind="stable")
    k, a, b, g = k[order], a[order], b[order], g[order]
    counts = np.bincount(k, minlength=N)
    C = int(counts.max())
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(k.size) - start[k]
    alpha, beta, gamma = np.zeros((N, C)), np.zeros((N, C)), np.ones((N, C))
    alpha[k, slot], beta[k, slot], gamma[k, slot] = a, b, g
    return alpha, beta, gamma


def _vertices(al, be, ga):
    """Vertices of every interval's polygon: x, y and a feasibility mask, each (B, N, pairs).

    Half-planes are packed first in each cell (padding ``0 x + 0 y <= 1`` after them); cells
    are handled in groups of equal count, so a few crowded intervals do not make every cell
    pay for their pairs.
    """
    B, N, C = al.shape
    gi, gj = np.triu_indices(C, 1)
    X = np.zeros((B * N, gi.size))
    Y = np.zeros((B * N, gi.size))
    F = np.zeros((B * N, gi.size), bool)
    A, Bm, G = al.reshape(B * N, C), be.reshape(B * N, C), ga.reshape(B * N, C)
    counts = ((np.abs(A) + np.abs(Bm)) > 0).sum(axis=1)
    slot = {(int(a), int(b)): p for p, (a, b) in enumerate(zip(gi, gj, strict=True))}
    for c in np.unique(counts):
        if c < 2:
            continue
        cells = np.flatnonzero(counts == c)
        a, b, g = A[cells, :c], Bm[cells, :c], G[cells, :c]
        i, j = np.triu_indices(int(c), 1)
        det = a[:, i] * b[:, j] - a[:, j] * b[:, i]
        ok = np.abs(det) > 1e-14
        det = np.where(ok, det, 1.0)
        x = (g[:, i] * b[:, j] - g[:, j] * b[:, i]) / det
        y = (a[:, i] * g[:, j] - a[:, j] * g[:, i]) / det
        feas = ok & (x >= -1e-12) & (y >= -1e-12)
        tol = 1e-9 * (1.0 + np.abs(x) + np.abs(y))
        for r in range(int(c)):
            feas &= a[:, r, None] * x + b[:, r, None] * y - g[:, r, None] <= tol
        cols = np.array([slot[(int(u), int(v))] for u, v in zip(i, j, strict=True)])
        X[cells[:, None], cols[None, :]] = x
        Y[cells[:, None], cols[None, :]] = y
        F[cells[:, None], cols[None, :]] = feas
    shape = (B, N, gi.size)
    return X.reshape(shape), Y.reshape(shape), F.reshape(shape)


def _x_at(al, be, ga, yv):
    """x range ``[low, up]`` of the polygon on the line ``y = yv`` (B,), batched; empty when
    ``low > up``."""
    rhs = ga - be * yv[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        lim = rhs / al
    pos, neg = al > 1e-14, al < -1e-14
    up = np.where(pos, lim, np.inf).min(axis=1)
    low = np.maximum(np.where(neg, lim, -np.inf).max(axis=1), 0.0)
    flat = ~(pos | neg)
    bad = (flat & (rhs < -1e-9 * (1.0 + np.abs(ga)))).any(axis=1)
    return np.where(bad, np.inf, low), np.where(bad, -np.inf, up)


def _x_range(al, be, ga, vx, vy, vf, lo, hi):
    """Least and largest x of the polygon ``al x + be y <= ga, x >= 0`` with ``lo <= y <= hi``,
    batched (B, C); the polygon's vertices ``vx, vy, vf`` (B, pairs) are precomputed.

    The x range of a convex polygon over a slab is attained at one of its vertices inside the
    slab or on one of the slab's two lines.
    """
    inside = vf & (vy >= lo[:, None] - 1e-12) & (vy <= hi[:, None] + 1e-12)
    xmax = np.where(inside, vx, -np.inf).max(axis=1)
    xmin = np.where(inside, vx, np.inf).min(axis=1)
    for yv in (lo, np.minimum(hi, _BIG)):
        low, up = _x_at(al, be, ga, yv)
        ok = low <= up + 1e-12 * (1.0 + np.abs(up))
        xmax = np.where(ok, np.maximum(xmax, np.minimum(up, _BIG)), xmax)
        xmin = np.where(ok, np.minimum(xmin, low), xmin)
    return np.maximum(xmin, 0.0), xmax


def reach_times(discs, profiles: bool = False):
    """Greedy reachability time (s) of each discretization (inf when none is found).

    Each has its prescribed values at grid points ``fixed_index`` (the ends, for windows).
    Shorter ones are padded to the longest with intervals of zero length on which
    ``a_{k+1} = a_k`` (so their end value carries over), so that one vectorized sweep serves
    the whole batch. With ``profiles``, also each one's ``a`` at its grid points (1/s^2, its
    own parameter; None where none is found): ``(times, list of arrays)``.
    """
    if not discs:
        return (np.zeros(0), []) if profiles else np.zeros(0)
    N = max(d.n_intervals for d in discs)
    hp = [halfplanes(d) for d in discs]
    C = max(2, max(h[0].shape[1] for h in hp))
    B = len(discs)
    al, be, ga = np.zeros((B, N, C)), np.zeros((B, N, C)), np.ones((B, N, C))
    ds = np.zeros((B, N))
    r2 = 1.0 / np.sqrt(2.0)
    for b, (a_, b_, g_) in enumerate(hp):
        n_b, c = a_.shape
        al[b, :n_b, :c], be[b, :n_b, :c], ga[b, :n_b, :c] = a_, b_, g_
        al[b, n_b:, 0], be[b, n_b:, 0], ga[b, n_b:, 0] = r2, -r2, 0.0  # x - y <= 0
        al[b, n_b:, 1], be[b, n_b:, 1], ga[b, n_b:, 1] = -r2, r2, 0.0  # y - x <= 0
        ds[b, :n_b] = discs[b].grid.ds
    scale = np.array([d.scale for d in discs])
    fixed_lo = np.zeros((B, N + 1))
    fixed_hi = np.full((B, N + 1), np.inf)
    for b, d in enumerate(discs):
        v = np.asarray(d.fixed_value, float) / d.scale
        idx = np.where(np.asarray(d.fixed_index) == d.n_intervals, N, d.fixed_index)
        fixed_lo[b, idx] = v
        fixed_hi[b, idx] = v
    # backward: controllable sets
    VX, VY, VF = _vertices(al, be, ga)
    K_lo, K_hi = fixed_lo.copy(), fixed_hi.copy()
    alive = np.ones(B, bool)
    for k in range(N - 1, -1, -1):
        xmin, xmax = _x_range(al[:, k], be[:, k], ga[:, k], VX[:, k], VY[:, k], VF[:, k],
                              K_lo[:, k + 1], K_hi[:, k + 1])
        lo = np.maximum(K_lo[:, k], xmin)
        hi = np.minimum(K_hi[:, k], xmax)
        bad = ~(lo <= hi * (1 + 1e-12) + 1e-15)
        alive &= ~bad
        K_lo[:, k], K_hi[:, k] = np.where(bad, 0.0, lo), np.where(bad, 0.0, np.maximum(hi, lo))
    # forward: greedy
    a = np.zeros((B, N + 1))
    a[:, 0] = np.minimum(K_hi[:, 0], _BIG)
    for k in range(N):
        x = a[:, k][:, None]
        al_k, be_k, ga_k = al[:, k], be[:, k], ga[:, k]
        rhs = ga_k - al_k * x
        with np.errstate(divide="ignore", invalid="ignore"):
            lim = rhs / be_k
        up = np.where(be_k > 1e-14, lim, np.inf).min(axis=1)
        low = np.where(be_k < -1e-14, lim, -np.inf).max(axis=1)
        y = np.minimum(np.minimum(up, K_hi[:, k + 1]), _BIG)
        lowb = np.maximum(low, K_lo[:, k + 1])
        alive &= y >= lowb - 1e-9 * (1 + np.abs(y))
        a[:, k + 1] = np.maximum(np.minimum(y, K_hi[:, k + 1]), np.maximum(lowb, 0.0))
    a = np.maximum(a, 0.0)
    # the check: every half-plane of every interval
    x, y = a[:, :-1, None], a[:, 1:, None]
    viol = al * x + be * y - ga
    tol = TOL * (1.0 + np.abs(al * x) + np.abs(be * y) + np.abs(ga))
    alive &= (viol <= tol).all(axis=(1, 2))
    out = np.full(B, np.inf)
    prof: list = [None] * B
    for b, d in enumerate(discs):
        if not alive[b] or d.infeasible:
            continue
        r = np.sqrt(a[b] * scale[b])
        den = r[:-1] + r[1:]
        real = ds[b] > 0
        if np.any(den[real] <= 0):
            continue
        out[b] = float(np.sum(2 * ds[b][real] / den[real]))
        if profiles:
            prof[b] = a[b, :d.n_intervals + 1] * scale[b]
    return (out, prof) if profiles else out


__all__ = ["TOL", "halfplanes", "reach_times"]
