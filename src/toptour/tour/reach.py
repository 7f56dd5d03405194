"""Reachability analysis (TOPP-RA's backward / forward passes), batched over many programs.

For screening many moves the window programs of :mod:`toptour.tour.incremental` need a fast
feasible profile, not the last 0.3% of optimality: Pham and Pham's reachability analysis gives
one in two sweeps over the grid, each step a 2-variable linear program per interval. Here a
ragged batch of programs (any interval counts) goes through one compiled sweep
(:func:`reach_cells`, numba: per interval the polygon's vertices in the slab, O(C^3) for C
half-planes); :func:`reach_times_reference` is the same algorithm in numpy, vectorized over a
padded batch, kept as the readable reference the compiled sweep is tested against.

Every row of a :class:`~toptour.topp.discretization.Discretization` reads
``lo <= P a_k + Q a_{k+1} <= hi`` on its interval ``k`` (first-order bound rows
``P a_k + Q a_{k+1} <= hi``), so interval ``k`` is a polygon of half-planes
``alpha x + beta y <= gamma`` in ``(x, y) = (a_k, a_{k+1})``.

- Backward: ``K_N`` = the prescribed end value (or ``[0, inf)``); ``K_k`` = the ``x`` range of
  the polygon of interval ``k`` with ``y`` in ``K_{k+1}`` (its extreme vertices).
- Forward (greedy): from the prescribed start, ``a_{k+1}`` = the largest ``y`` in ``K_{k+1}``
  that the polygon allows with ``x = a_k``.

The profile is then checked against every row (relative tolerance ``TOL``); a batch entry
that is empty or fails is +inf. A passing profile is feasible for its program, so its time
``sum 2 ds / (sqrt(a_k) + sqrt(a_{k+1}))`` is an upper bound on the program's optimum (the
greedy pass is within a fraction of a percent of it on the paper's paths).
"""

from __future__ import annotations

import numpy as np

from .._util import njit

#: relative tolerance of the final row check
TOL = 1e-7
_BIG = 1e30


def halfplanes(disc, unlinked=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Half-planes of each interval in the scaled variables ``a / disc.scale``.

    Parameters
    ----------
    disc : Discretization
    unlinked : bool array (N - 1,), optional
        True after an interval whose end is not the next one's start (a batch of unrelated
        pieces side by side): no bound on one is used to drop rows of the other.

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
    nxt = xcap[1:] if unlinked is None else np.where(unlinked, np.inf, xcap[1:])
    ycap[:-1] = np.minimum(ycap[:-1], nxt)  # a_{k+1} is the next interval's x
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


def reach_times_reference(discs, profiles: bool = False):
    """:func:`reach_times` in plain numpy (the readable reference the compiled sweep is tested
    against): the same passes, vectorized over the batch, one Python step per interval.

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


# -- the compiled sweep -------------------------------------------------------------------------
@njit(cache=True)
def _x_on_line(al, be, ga, c, yv):
    """x range ``(low, up)`` of one cell's polygon (rows ``0..c-1``, ``x >= 0``) on the line
    ``y = yv``; empty when ``low > up`` (as :func:`_x_at`)."""
    up = np.inf
    low = -np.inf
    for r in range(c):
        rhs = ga[r] - be[r] * yv
        if al[r] > 1e-14:
            up = min(up, rhs / al[r])
        elif al[r] < -1e-14:
            low = max(low, rhs / al[r])
        elif rhs < -1e-9 * (1.0 + abs(ga[r])):
            return np.inf, -np.inf
    return max(low, 0.0), up


@njit(cache=True)
def _cell_x_range(al, be, ga, c, lo, hi):
    """Least and largest x of one cell's polygon with ``lo <= y <= hi`` (as
    :func:`_x_range` with :func:`_vertices`): its vertices inside the slab and its two lines."""
    xmax = -np.inf
    xmin = np.inf
    for i in range(c):
        for j in range(i + 1, c):
            det = al[i] * be[j] - al[j] * be[i]
            if not abs(det) > 1e-14:
                continue
            x = (ga[i] * be[j] - ga[j] * be[i]) / det
            y = (al[i] * ga[j] - al[j] * ga[i]) / det
            if x < -1e-12 or y < -1e-12 or y < lo - 1e-12 or y > hi + 1e-12:
                continue
            tol = 1e-9 * (1.0 + abs(x) + abs(y))
            ok = True
            for r in range(c):
                if al[r] * x + be[r] * y - ga[r] > tol:
                    ok = False
                    break
            if ok:
                xmax = max(xmax, x)
                xmin = min(xmin, x)
    for yv in (lo, min(hi, _BIG)):
        low, up = _x_on_line(al, be, ga, c, yv)
        if low <= up + 1e-12 * (1.0 + abs(up)):
            xmax = max(xmax, min(up, _BIG))
            xmin = min(xmin, low)
    return max(xmin, 0.0), xmax


@njit(cache=True)
def _sweep(al, be, ga, nrow, ds, off, fix_lo, fix_hi, a, alive):
    """Backward and forward passes and the row check of every program, in place.

    Program ``b`` owns cells ``off[b]:off[b+1]`` (rows ``al, be, ga`` (M, C), the first
    ``nrow`` of each cell in use) and grid points ``off[b]+b .. off[b+1]+b`` of ``fix_lo``,
    ``fix_hi`` (prescribed ranges) and ``a`` (the profile, written here).
    """
    B = off.size - 1
    for b in range(B):
        if not alive[b]:
            continue
        c0, c1 = off[b], off[b + 1]
        p0 = c0 + b
        n = c1 - c0
        K_lo = fix_lo[p0:p0 + n + 1].copy()
        K_hi = fix_hi[p0:p0 + n + 1].copy()
        ok = True
        for k in range(n - 1, -1, -1):
            cell = c0 + k
            xmin, xmax = _cell_x_range(al[cell], be[cell], ga[cell], nrow[cell],
                                       K_lo[k + 1], K_hi[k + 1])
            lo = max(K_lo[k], xmin)
            hi = min(K_hi[k], xmax)
            if not lo <= hi * (1 + 1e-12) + 1e-15:
                ok = False
                break
            K_lo[k] = lo
            K_hi[k] = max(hi, lo)
        if not ok:
            alive[b] = False
            continue
        x = min(K_hi[0], _BIG)
        a[p0] = max(x, 0.0)
        for k in range(n):
            cell = c0 + k
            up = np.inf
            low = -np.inf
            for r in range(nrow[cell]):
                bb = be[cell, r]
                if bb > 1e-14:
                    up = min(up, (ga[cell, r] - al[cell, r] * x) / bb)
                elif bb < -1e-14:
                    low = max(low, (ga[cell, r] - al[cell, r] * x) / bb)
            y = min(min(up, K_hi[k + 1]), _BIG)
            lowb = max(low, K_lo[k + 1])
            if not y >= lowb - 1e-9 * (1 + abs(y)):
                ok = False
            x = max(min(y, K_hi[k + 1]), max(lowb, 0.0))
            a[p0 + k + 1] = max(x, 0.0)
        if not ok:
            alive[b] = False
            continue
        for k in range(n):
            cell = c0 + k
            x, y = a[p0 + k], a[p0 + k + 1]
            for r in range(nrow[cell]):
                ax, by, g = al[cell, r] * x, be[cell, r] * y, ga[cell, r]
                if ax + by - g > TOL * (1.0 + abs(ax) + abs(by) + abs(g)):
                    ok = False
                    break
            if not ok:
                break
        alive[b] = ok


def reach_cells(al, be, ga, ds, off, fix_lo, fix_hi, scale):
    """Greedy reachability of a ragged batch of programs (the compiled sweep).

    Parameters
    ----------
    al, be, ga : arrays (M, C)
        Half-planes ``al x + be y <= ga`` of every interval (cell) of every program, in the
        scaled variables ``x = a_k / scale``, ``y = a_{k+1} / scale``; rows in use first in
        each cell, then padding ``0 x + 0 y <= g`` (``g >= 0``; ``g < 0`` makes the cell
        empty).
    ds : array (M,)
        Interval lengths in each program's own parameter.
    off : int array (B + 1,)
        Program ``b`` owns cells ``off[b]:off[b+1]`` and grid points
        ``off[b] + b .. off[b+1] + b``.
    fix_lo, fix_hi : arrays (M + B,)
        Prescribed range of ``a / scale`` at every grid point (``0, inf`` where free).
    scale : array (B,)
        Each program's unit of ``a`` (1/s^2 of its own parameter).

    Returns
    -------
    times : array (B,)
        The greedy profile's time (s), an upper bound on each program's optimum; inf where
        none is found (an empty controllable set or a failed row check).
    a : array (M + B,)
        The profile (1/s^2, each program's own parameter); meaningful where ``times`` is
        finite.
    dt : array (M,)
        Time (s) of each interval on that profile.
    """
    al, be, ga = (np.ascontiguousarray(v, dtype=float) for v in (al, be, ga))
    off = np.ascontiguousarray(off, dtype=np.int64)
    B = off.size - 1
    used = (al != 0) | (be != 0)  # rows 0 x + 0 y <= g are padding (g >= 0) or say "empty"
    C = al.shape[1]
    nrow = np.where(used.any(axis=1), C - np.argmax(used[:, ::-1], axis=1), 0).astype(np.int64)
    empty = (~used & (ga < 0)).any(axis=1)
    a = np.zeros(fix_lo.size)
    alive = np.ones(B, bool)
    if empty.any():
        alive[np.unique(np.searchsorted(off, np.flatnonzero(empty), side="right") - 1)] = False
    _sweep(al, be, ga, nrow, np.ascontiguousarray(ds, dtype=float), off,
           np.ascontiguousarray(fix_lo, dtype=float), np.ascontiguousarray(fix_hi, dtype=float),
           a, alive)
    prog = np.repeat(np.arange(B), np.diff(off))  # program of each cell
    scale = np.asarray(scale, dtype=float)
    a = a * np.repeat(scale, np.diff(off) + 1)
    cells = np.arange(off[-1])
    r = np.sqrt(a)
    den = r[cells + prog] + r[cells + prog + 1]
    real = ds > 0
    bad = real & ~(den > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(real, 2 * ds / np.where(real, den, 1.0), 0.0)
    times = np.bincount(prog, weights=dt, minlength=B)
    alive &= ~np.bincount(prog, weights=bad, minlength=B).astype(bool)
    times = np.where(alive, times, np.inf)
    return times, a, dt


def reach_times(discs, profiles: bool = False):
    """Greedy reachability time (s) of each discretization (inf when none is found).

    Each has its prescribed values at grid points ``fixed_index`` (the ends, for windows);
    the programs may have different interval counts (a ragged batch, one compiled sweep:
    :func:`reach_cells`). With ``profiles``, also each one's ``a`` at its grid points (1/s^2,
    its own parameter; None where none is found): ``(times, list of arrays)``.
    """
    if not discs:
        return (np.zeros(0), []) if profiles else np.zeros(0)
    hp = [halfplanes(d) for d in discs]
    C = max(2, max(h[0].shape[1] for h in hp))
    sizes = np.array([d.n_intervals for d in discs])
    off = np.concatenate([[0], np.cumsum(sizes)])
    M = int(off[-1])
    al, be, ga = np.zeros((M, C)), np.zeros((M, C)), np.ones((M, C))
    fix_lo = np.zeros(M + len(discs))
    fix_hi = np.full(M + len(discs), np.inf)
    for b, ((a_, b_, g_), d) in enumerate(zip(hp, discs, strict=True)):
        c = a_.shape[1]
        al[off[b]:off[b + 1], :c], be[off[b]:off[b + 1], :c] = a_, b_
        ga[off[b]:off[b + 1], :c] = g_
        v = np.asarray(d.fixed_value, float) / d.scale
        idx = off[b] + b + np.asarray(d.fixed_index)
        fix_lo[idx] = v
        fix_hi[idx] = v
    ds = np.concatenate([d.grid.ds for d in discs])
    scale = np.array([d.scale for d in discs])
    times, a, _ = reach_cells(al, be, ga, ds, off, fix_lo, fix_hi, scale)
    for b, d in enumerate(discs):
        if d.infeasible:
            times[b] = np.inf
    if not profiles:
        return times
    prof = [a[off[b] + b:off[b + 1] + b + 1].copy() if np.isfinite(times[b]) else None
            for b in range(len(discs))]
    return times, prof


def warm_up() -> None:
    """Compile (or load from numba's on-disk cache) the sweep on a one-interval program, so
    that worker processes started afterwards load it instead of compiling in parallel."""
    one = np.array([[1.0, 0.0], [0.0, 1.0]])
    reach_cells(one[:1], one[1:], np.ones((1, 2)), np.ones(1), np.array([0, 1]),
                np.zeros(2), np.full(2, np.inf), np.ones(1))


__all__ = ["TOL", "halfplanes", "reach_cells", "reach_times", "reach_times_reference"]
