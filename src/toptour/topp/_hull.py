"""Compiled forms, for one program, of the hull scheme's assembly, the scaling and the
certificate's check (numba, on-disk cache).

A single order at N = 200 spent more time in numpy's per-call overhead (about a hundred calls on
arrays of a few hundred entries) than in the interior-point method. These loops do the same
arithmetic, in the same order, as their numpy references, which stay the readable definitions
and the batched forms (:mod:`toptour.topp.batch`):

- :func:`hull_arrays` is :func:`toptour.topp.discretization.scheme_arrays` for ``"hull"``;
- :func:`scaled_rows` is :func:`toptour.topp.scaling.scaled_arrays` without batch axes;
- :func:`hull_check` is the scheme-point and dense-point part of
  :func:`toptour.topp.certify.check`.

``tests/topp/test_hull_kernels.py`` holds each equal to its reference, bit for bit. Units and
shapes are those of the references: rows ``lo <= A a + B b <= hi`` (N·m, rad/s^2 and (rad/s)^2
per row family, ``a`` in 1/s^2), arrays (points, columns).
"""

from __future__ import annotations

import numpy as np

from .._util import HAVE_NUMBA, njit  # noqa: F401 - HAVE_NUMBA re-exported

#: :data:`toptour.topp.discretization.NO_BOUND` (repeated: this module must not import it)
NO_BOUND = 1e30


@njit(cache=True)
def _typical_a(A, B, lo, hi, b):
    """:func:`toptour.topp.scaling.typical_a` of program ``b``'s rows (Bt, E, R)."""
    _, E, R = A.shape
    if R == 0:
        return 1.0
    vals = np.empty(E)
    n = 0
    for e in range(E):
        best = np.inf
        for j in range(R):
            margin = min(hi[b, e, j], -lo[b, e, j])
            den = abs(A[b, e, j]) + abs(B[b, e, j])
            est = margin / den if (margin > 0 and den > 0) else np.inf
            if est < best:
                best = est
        if np.isfinite(best) and best > 0:
            vals[n] = best
            n += 1
    if n == 0:
        return 1.0
    v = np.sort(vals[:n])
    h = n // 2
    sigma = v[h] if n % 2 else 0.5 * (v[h - 1] + v[h])
    return sigma if (np.isfinite(sigma) and sigma > 0) else 1.0


@njit(cache=True, inline="always")
def _interval_pairs(A, B, b, el, er, em, j, inv):
    """Column ``j``'s ``(P, Q)`` (``discretization.pairs``) at an interval's left end (alpha
    1), right end (0) and, as the Bernstein middle coefficient, its midpoint (1/2): ``(pl,
    ql, pr, qr, ph, qh)``."""
    pl = 1.0 * A[b, el, j] - B[b, el, j] * inv
    ql = (1 - 1.0) * A[b, el, j] + B[b, el, j] * inv
    pr = 0.0 * A[b, er, j] - B[b, er, j] * inv
    qr = (1 - 0.0) * A[b, er, j] + B[b, er, j] * inv
    pm = 0.5 * A[b, em, j] - B[b, em, j] * inv
    qm = (1 - 0.5) * A[b, em, j] + B[b, em, j] * inv
    return pl, ql, pr, qr, 2 * pm - 0.5 * (pl + pr), 2 * qm - 0.5 * (ql + qr)


@njit(cache=True)
def hull_arrays(A, B, lo, hi, off, first, ds):
    """The ``"hull"`` scheme's rows of ``Bt`` programs on one grid.

    ``A, B, lo, hi, off`` (Bt, 3N, R): the canonical rows at
    :func:`~toptour.topp.discretization.scheme_points` (interval ends interleaved, left then
    right, then the N midpoints); ``first`` (R,) marks the first-order columns; ``ds`` (N,).

    Returns ``(interval, P, Q, lo, hi, bound_interval, bound_P, bound_Q, bound_hi, scale)``
    as :class:`~toptour.topp.discretization.SchemeArrays` holds them with a batch axis:
    ``interval`` (3N,), ``P, Q, lo, hi`` (Bt, 3N, R2) (second-order columns in their order),
    ``bound_interval`` (E1,), the other bounds (Bt, E1) (the N + 1 merged grid-point bounds,
    then one Bernstein middle row per first-order column and interval), ``scale`` (Bt,).
    """
    Bt = A.shape[0]
    N = ds.size
    E = 2 * N
    R = A.shape[2]
    R1 = 0
    for j in range(R):
        if first[j]:
            R1 += 1
    R2 = R - R1
    sec = np.empty(R2, np.int64)
    fo = np.empty(R1, np.int64)
    i1 = 0
    i2 = 0
    for j in range(R):
        if first[j]:
            fo[i1] = j
            i1 += 1
        else:
            sec[i2] = j
            i2 += 1
    inv2ds = 0.5 / ds
    interval = np.empty(3 * N, np.int64)
    for k in range(N):
        interval[2 * k] = k
        interval[2 * k + 1] = k
        interval[2 * N + k] = k
    nb = (N + 1 + N * R1) if R1 else 0
    bi = np.empty(nb, np.int64)
    if R1:
        for g in range(N + 1):
            bi[g] = min(g, N - 1)
        for i in range(R1):
            for k in range(N):
                bi[N + 1 + i * N + k] = k
    scale = np.empty(Bt)
    P = np.empty((Bt, 3 * N, R2))
    Q = np.empty((Bt, 3 * N, R2))
    lo2 = np.empty((Bt, 3 * N, R2))
    hi2 = np.empty((Bt, 3 * N, R2))
    bP = np.empty((Bt, nb))
    bQ = np.empty((Bt, nb))
    bhi = np.empty((Bt, nb))
    at_grid = np.empty(N + 1)
    for b in range(Bt):
        scale[b] = _typical_a(A, B, lo, hi, b)
        # rows at the ends (alpha 1 at the left end, 0 at the right) and the midpoints (1/2)
        for k in range(N):
            inv = inv2ds[k]
            el, er, em = 2 * k, 2 * k + 1, E + k
            for i in range(R2):
                j = sec[i]
                (P[b, el, i], Q[b, el, i], P[b, er, i], Q[b, er, i], P[b, 2 * N + k, i],
                 Q[b, 2 * N + k, i]) = _interval_pairs(A, B, b, el, er, em, j, inv)
                lo2[b, el, i] = lo[b, el, j]
                lo2[b, er, i] = lo[b, er, j]
                hi2[b, el, i] = hi[b, el, j]
                hi2[b, er, i] = hi[b, er, j]
                offh = 2 * off[b, em, j] - 0.5 * (off[b, el, j] + off[b, er, j])
                plo = max(max(lo[b, el, j] + off[b, el, j], lo[b, er, j] + off[b, er, j]),
                          lo[b, em, j] + off[b, em, j])
                phi = min(min(hi[b, el, j] + off[b, el, j], hi[b, er, j] + off[b, er, j]),
                          hi[b, em, j] + off[b, em, j])
                lo2[b, 2 * N + k, i] = plo - offh
                hi2[b, 2 * N + k, i] = phi - offh
        if R1 == 0:
            continue
        # the merged bounds a_k <= MVC(s_k): the least of the speed limits at both sides
        at_grid[:] = np.inf
        for e in range(E):
            mvc = np.inf
            for i in range(R1):
                j = fo[i]
                lim = hi[b, e, j] / A[b, e, j] if A[b, e, j] > 0 else np.inf
                if lim < mvc:
                    mvc = lim
            g = e // 2 + (e % 2)
            if mvc < at_grid[g]:
                at_grid[g] = mvc
        for g in range(N + 1):
            bP[b, g] = 0.0 if g == N else 1.0
            bQ[b, g] = 1.0 if g == N else 0.0
            bhi[b, g] = min(at_grid[g], NO_BOUND)
        # one Bernstein middle row per speed limit and interval
        for i in range(R1):
            j = fo[i]
            for k in range(N):
                inv = inv2ds[k]
                el, er, em = 2 * k, 2 * k + 1, E + k
                r = N + 1 + i * N + k
                bP[b, r], bQ[b, r] = _interval_pairs(A, B, b, el, er, em, j, inv)[4:]
                bhi[b, r] = min(min(min(hi[b, el, j], hi[b, er, j]), hi[b, em, j]), NO_BOUND)
    return interval, P, Q, lo2, hi2, bi, bP, bQ, bhi, scale


@njit(cache=True)
def _weight(p, q, bound):
    w = max(max(abs(p), abs(q)), abs(bound) if np.isfinite(bound) else 0.0)
    return w if w > 0 else 1.0


@njit(cache=True)
def scaled_rows(interval, P, Q, lo, hi, bound_interval, bound_P, bound_Q, bound_hi, sigma):
    """:func:`toptour.topp.scaling.scaled_arrays` of ``Bt`` programs of one structure:
    ``P, Q, lo, hi`` (Bt, E, R), the bounds (Bt, E1), ``sigma`` (Bt,). Returns ``(k, p, q,
    rhs, weight, source)``: ``k``, ``source`` (L,), the others (Bt, L): the rows' finite upper
    sides, then their finite lower sides, then the bounds, each point by point and column by
    column (which sides are finite is read from the first row of the first program)."""
    Bt, E, R = P.shape
    fin_hi = np.zeros(R, np.bool_)
    fin_lo = np.zeros(R, np.bool_)
    n_hi = 0
    n_lo = 0
    if E and Bt:
        for j in range(R):
            fin_hi[j] = np.isfinite(hi[0, 0, j])
            fin_lo[j] = np.isfinite(lo[0, 0, j])
            n_hi += fin_hi[j]
            n_lo += fin_lo[j]
    nb = bound_hi.shape[1]
    L = E * (n_hi + n_lo) + nb
    k = np.empty(L, np.int64)
    src = np.empty(L, np.int64)
    p = np.empty((Bt, L))
    q = np.empty((Bt, L))
    r = np.empty((Bt, L))
    w = np.empty((Bt, L))
    n = 0
    for e in range(E):
        for j in range(R):
            if fin_hi[j]:
                k[n], src[n] = interval[e], e * R + j
                n += 1
    for e in range(E):
        for j in range(R):
            if fin_lo[j]:
                k[n], src[n] = interval[e], -(e * R + j) - 1
                n += 1
    for i in range(nb):
        k[n], src[n] = bound_interval[i], E * R + i
        n += 1
    for b in range(Bt):
        sig = sigma[b]
        n = 0
        for e in range(E):
            for j in range(R):
                if fin_hi[j]:
                    pe, qe = P[b, e, j] * sig, Q[b, e, j] * sig
                    we = _weight(pe, qe, hi[b, e, j])
                    p[b, n], q[b, n], r[b, n], w[b, n] = pe / we, qe / we, hi[b, e, j] / we, we
                    n += 1
        for e in range(E):
            for j in range(R):
                if fin_lo[j]:
                    pe, qe = P[b, e, j] * sig, Q[b, e, j] * sig
                    we = _weight(pe, qe, lo[b, e, j])
                    p[b, n], q[b, n], r[b, n], w[b, n] = (-pe / we, -qe / we, -lo[b, e, j] / we,
                                                          we)
                    n += 1
        for i in range(nb):
            pe, qe, he = bound_P[b, i] * sig, bound_Q[b, i] * sig, bound_hi[b, i]
            we = _weight(pe, qe, he)
            p[b, n], q[b, n], r[b, n], w[b, n] = pe / we, qe / we, he / we, we
            n += 1
    return k, p, q, r, w, src


@njit(cache=True)
def _ratio(value, lo, hi, squared):
    """:meth:`toptour.constraints.base.RowSet.ratios` of one value (``lo``, ``hi`` with the
    offset added)."""
    if value >= 0:
        if hi > 0:
            rr = value / hi
        else:
            rr = np.inf if value > hi else 0.0
    else:
        if lo < 0:
            rr = value / lo
        else:
            rr = np.inf if value < lo else 0.0
    if np.isnan(rr):
        rr = 0.0
    if squared:
        return np.sqrt(max(rr, 0.0))
    return rr


@njit(cache=True)
def _limit_size(lo, hi, off):
    """The tightest finite limit size of a row (``certify._values``), inf if none."""
    x = abs(hi + off) if np.isfinite(hi) else np.nan
    y = abs(lo + off) if np.isfinite(lo) else np.nan
    if np.isnan(x):
        lim = y
    elif np.isnan(y):
        lim = x
    else:
        lim = min(x, y)
    return lim if (np.isfinite(lim) and lim > 0) else np.inf


@njit(cache=True)
def hull_check(A, B, lo, hi, off, squared, interval, alpha, Ad, Bd, lod, hid, offd, kd, ud,
               a, b, remainder_tol, headroom):
    """The certificate's checks of ``Bt`` ``"hull"`` profiles ``a`` (Bt, N+1), ``b`` (Bt, N).

    Scheme-point rows ``A, ...`` (Bt, 3N, R) at ``interval``, ``alpha`` (3N,)
    (:func:`~toptour.topp.discretization.scheme_points`); dense rows ``Ad, ...`` (Bt, D, R) at
    intervals ``kd`` and fractions ``ud`` (D,), ``D / N`` points per interval in order.

    Returns ``(worst_grid, e_grid, j_grid, worst_dense, e_dense, j_dense, coarse)``, each
    (Bt,) but ``coarse`` (Bt, N): per program the largest limit use and where (first in
    point-then-column order), at the scheme's points and at the dense ones, and the intervals
    to resample (``certify.coarse_intervals``).
    """
    Bt, E, R = A.shape
    N = b.shape[1]
    D = kd.size
    wg = np.zeros(Bt)
    eg = np.zeros(Bt, np.int64)
    jg = np.zeros(Bt, np.int64)
    wd = np.zeros(Bt)
    ed = np.zeros(Bt, np.int64)
    jd = np.zeros(Bt, np.int64)
    coarse = np.zeros((Bt, N), np.bool_)
    v_s = np.empty((E, R))
    for p in range(Bt):
        w_, e_, j_ = -np.inf, 0, 0
        for e in range(E):
            i = interval[e]
            al = alpha[e]
            ae = al * a[p, i] + (1 - al) * a[p, i + 1]
            be = b[p, i]
            for j in range(R):
                v = A[p, e, j] * ae + B[p, e, j] * be + off[p, e, j]
                v_s[e, j] = v
                rr = _ratio(v, lo[p, e, j] + off[p, e, j], hi[p, e, j] + off[p, e, j],
                            squared[j])
                if rr > w_:
                    w_, e_, j_ = rr, e, j
        if E * R:
            wg[p], eg[p], jg[p] = w_, e_, j_
        w_, e_, j_ = -np.inf, 0, 0
        for d in range(D):
            k = kd[d]
            u = ud[d]
            ad = max(a[p, k] + (a[p, k + 1] - a[p, k]) * u, 0.0)
            bd = b[p, k]
            flag = False
            for j in range(R):
                v = Ad[p, d, j] * ad + Bd[p, d, j] * bd + offd[p, d, j]
                rr = _ratio(v, lod[p, d, j] + offd[p, d, j], hid[p, d, j] + offd[p, d, j],
                            squared[j])
                if rr > w_:
                    w_, e_, j_ = rr, d, j
                lim = _limit_size(lod[p, d, j], hid[p, d, j], offd[p, d, j])
                v0 = v_s[2 * k, j]
                v1 = v_s[2 * k + 1, j]
                vm = v_s[2 * N + k, j]
                quad = v0 * (1 - u) * (1 - 2 * u) + vm * 4 * u * (1 - u) + v1 * u * (2 * u - 1)
                rem = abs(v - quad) / lim
                near = abs(v) / lim + headroom * rem >= 1 - 1e-2
                if rem > remainder_tol and near:
                    flag = True
            if flag:
                coarse[p, k] = True
        if D * R:
            wd[p], ed[p], jd[p] = w_, e_, j_
    return wg, eg, jg, wd, ed, jd, coarse


#: the kernels :func:`warm_up` compiles
ENTRY_KERNELS = ("hull_arrays", "scaled_rows", "hull_check")


def _frozen(a):
    a.flags.writeable = False
    return a


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels on a one-interval program, with the
    argument types of the real calls (the grid's arrays and cached layouts are read-only)."""
    A = np.ones((3, 1))
    z = np.zeros((3, 1))
    first = np.zeros(1, np.bool_)
    ds = _frozen(np.ones(1))
    out = hull_arrays(A[None], z[None], -A[None], A[None], z[None], first, ds)
    scaled_rows(*out[:9], np.ones(1))
    interval = _frozen(np.zeros(3, np.int64))
    alpha = _frozen(np.array([1.0, 0.0, 0.5]))
    kd = _frozen(np.zeros(2, np.int64))
    ud = _frozen(np.array([0.25, 0.75]))
    A, z = A[None], z[None]
    hull_check(A, z, -A, A, z, first, interval, alpha, A[:, :2], z[:, :2], -A[:, :2],
               A[:, :2], z[:, :2], kd, ud, np.ones((1, 2)), np.zeros((1, 1)), 1e-3, 10.0)
