"""Compiled loops of :mod:`toptour.topp.ipm` (numba, on-disk cache).

Everything here works on the *internal* program of :func:`toptour.topp.ipm.solve_ipm`: grid
values ``x`` (N+1,) in internal units, rows ``p_e x_{k_e} + q_e x_{k_e+1} <= r_e`` with the
prescribed values already substituted (``p_e = 0`` where ``x_{k_e}`` is prescribed, likewise
``q_e``) and the rows sorted by interval (``ptr`` (N+1,): rows of interval k are
``ptr[k]:ptr[k+1]``). Without numba the same functions run as plain Python (slow, correct).
"""

from __future__ import annotations

import math

import numpy as np

from ..._util import HAVE_NUMBA, njit  # noqa: F401 - HAVE_NUMBA re-exported

INF = np.inf

# status codes of ipm()
IPM_OPTIMAL = 0
IPM_MAX_ITER = 1
IPM_STALLED = 2
IPM_NUMERICAL = 3


# -- objective ---------------------------------------------------------------------------------
@njit(cache=True)
def _derivatives(x, ds, free, g, hd, ho):
    """Gradient g (N+1,) and tridiagonal Hessian (hd (N+1,), ho (N,)) of T at x (free only).

    With u = sqrt(x_k), v = sqrt(x_{k+1}), w = u + v, the term 2 ds / w has
    dT/dx_k = -ds / (u w^2), d2T/dx_k^2 = ds (w + 2u) / (2 u^3 w^3), d2T/dx_k dx_{k+1} =
    ds / (u v w^3). One square root and one reciprocal per point and per interval.
    """
    N = ds.size
    g[:] = 0.0
    hd[:] = 0.0
    ho[:] = 0.0
    T = 0.0
    u = math.sqrt(x[0])
    iu = 1.0 / u if free[0] else 0.0
    for k in range(N):
        v = math.sqrt(x[k + 1])
        fv = free[k + 1]
        iv = 1.0 / v if fv else 0.0
        w = u + v
        iw = 1.0 / w
        d = ds[k]
        T += 2.0 * d * iw
        diw2 = d * iw * iw
        diw3 = diw2 * iw
        if free[k]:
            g[k] -= diw2 * iu
            hd[k] += 0.5 * diw3 * (w + 2.0 * u) * iu * iu * iu
            if fv:
                ho[k] = diw3 * iu * iv
        if fv:
            g[k + 1] -= diw2 * iv
            hd[k + 1] += 0.5 * diw3 * (w + 2.0 * v) * iv * iv * iv
        u = v
        iu = iv
    return T


@njit(cache=True)
def _ldl(md, mo, dd, ll):
    """LDL^T of the SPD tridiagonal (md (n,), mo (n-1,)): 1/D in dd, unit-lower L in ll."""
    n = md.size
    if not md[0] > 0.0:
        return False
    dd[0] = 1.0 / md[0]
    for i in range(1, n):
        li = mo[i - 1] * dd[i - 1]
        ll[i - 1] = li
        di = md[i] - li * mo[i - 1]
        if not di > 0.0:
            return False
        dd[i] = 1.0 / di
    return True


@njit(cache=True)
def _ldl_solve(dd, ll, b):
    """Solve (L D L^T) x = b in place (dd holds 1/D)."""
    n = dd.size
    for i in range(1, n):
        b[i] -= ll[i - 1] * b[i - 1]
    for i in range(n):
        b[i] *= dd[i]
    for i in range(n - 2, -1, -1):
        b[i] -= ll[i] * b[i + 1]


# -- the interior-point method ------------------------------------------------------------------
@njit(cache=True, fastmath={'nsz', 'arcp', 'contract', 'afn', 'reassoc'})
def ipm(ds, free, ptr, p, q, r, x, s, y, z, tol, max_iter, hist):
    """Mehrotra predictor-corrector on  min T(x)  s.t.  G x + s = r, s >= 0, x_free >= 0.

    Rows sorted by interval (``ptr``). ``x, s, y, z`` hold the start (strictly positive where
    they apply) and are updated in place. The Newton system reduced to x is tridiagonal,
    ``(H + G^T (Y/S) G + Z/X) dx = rhs``: one LDL^T per iteration, two solves. Three passes
    over the rows per iteration (assembly, predictor, corrector); the update of s, y is fused
    into the next assembly.

    Returns
    -------
    (status, iterations, T, res_p, res_d, gap)
        Residuals relative: ``max|G x + s - r| / (1 + max|r|)``,
        ``max|grad T + G^T y - z| / (1 + max|grad T|)`` and ``(s.y + x.z) / T``.
        ``hist`` (max_iter + 1, 4) receives (mu, res_p, res_d, alpha) per iteration.
    """
    n1 = x.size
    N = n1 - 1
    L = p.size
    nfree = 0
    for i in range(n1):
        if free[i]:
            nfree += 1
        else:
            z[i] = 0.0
    m = max(L + nfree, 1)
    g = np.empty(n1)
    hd = np.empty(n1)
    ho = np.empty(N)
    md = np.empty(n1)
    mo = np.empty(N)
    dd = np.empty(n1)
    ll = np.empty(N)
    # per-interval sums (index k): left end uses *_p, right end *_q
    sy_p = np.empty(N)
    sy_q = np.empty(N)
    sw_p = np.empty(N)
    sw_q = np.empty(N)
    si_p = np.empty(N)
    si_q = np.empty(N)
    sc_p = np.empty(N)
    sc_q = np.empty(N)
    rp = np.empty(L)
    dv = np.empty(L)
    inv = np.empty(L)
    cc = np.empty(L)
    dsl = np.zeros(L)
    dy = np.zeros(L)
    b = np.empty(n1)
    dx_a = np.empty(n1)
    dz_a = np.empty(n1)
    dx = np.empty(n1)
    dz = np.empty(n1)
    ix = np.zeros(n1)
    rnorm = 0.0
    for e in range(L):
        rnorm = max(rnorm, abs(r[e]))
    status = IPM_MAX_ITER
    it = 0
    T = 0.0
    alpha = 0.0
    res_p = INF
    res_d = INF
    gap = INF
    for it in range(max_iter + 1):
        T = _derivatives(x, ds, free, g, hd, ho)
        # -- pass A: update s, y; residuals; Newton matrix; sums -----------------------
        for i in range(n1):
            if free[i]:
                ix[i] = 1.0 / x[i]
                md[i] = hd[i] + z[i] * ix[i]
            else:
                md[i] = hd[i]
        comp = 0.0
        rpmax = 0.0
        for k in range(N):
            xk = x[k]
            xk1 = x[k + 1]
            a_yp = 0.0
            a_yq = 0.0
            a_pp = 0.0
            a_qq = 0.0
            a_pq = 0.0
            a_wp = 0.0
            a_wq = 0.0
            a_ip = 0.0
            a_iq = 0.0
            for e in range(ptr[k], ptr[k + 1]):
                se = s[e] + alpha * dsl[e]
                ye = y[e] + alpha * dy[e]
                s[e] = se
                y[e] = ye
                pe = p[e]
                qe = q[e]
                rpe = pe * xk + qe * xk1 + se - r[e]
                rp[e] = rpe
                rpmax = max(rpmax, abs(rpe))
                ie = 1.0 / se
                inv[e] = ie
                de = ye * ie
                dv[e] = de
                comp += se * ye
                a_yp += pe * ye
                a_yq += qe * ye
                a_pp += de * pe * pe
                a_qq += de * qe * qe
                a_pq += de * pe * qe
                we = de * rpe
                a_wp += pe * we
                a_wq += qe * we
                a_ip += pe * ie
                a_iq += qe * ie
            sy_p[k] = a_yp
            sy_q[k] = a_yq
            sw_p[k] = a_wp
            sw_q[k] = a_wq
            si_p[k] = a_ip
            si_q[k] = a_iq
            md[k] += a_pp
            md[k + 1] += a_qq
            mo[k] = ho[k] + a_pq
        res_d = 0.0
        gnorm = 0.0
        for i in range(n1):
            if free[i]:
                gty = (sy_p[i] if i < N else 0.0) + (sy_q[i - 1] if i > 0 else 0.0)
                res_d = max(res_d, abs(g[i] + gty - z[i]))
                gnorm = max(gnorm, abs(g[i]))
                comp += x[i] * z[i]
            else:
                md[i] = 1.0
                if i < N:
                    mo[i] = 0.0
                if i > 0:
                    mo[i - 1] = 0.0
        mu = comp / m
        res_p = rpmax / (1.0 + rnorm)
        res_d /= 1.0 + gnorm
        gap = comp / T
        hist[it, 0] = mu
        hist[it, 1] = res_p
        hist[it, 2] = res_d
        if res_p <= tol and res_d <= tol and gap <= tol:
            status = IPM_OPTIMAL
            break
        if it == max_iter:
            break
        if not _ldl(md, mo, dd, ll):
            status = IPM_NUMERICAL
            break
        # -- predictor: M dx = -grad - G^T (D rp) ----------------------------------------
        for i in range(n1):
            if free[i]:
                b[i] = -g[i] - ((sw_p[i] if i < N else 0.0) + (sw_q[i - 1] if i > 0 else 0.0))
            else:
                b[i] = 0.0
        _ldl_solve(dd, ll, b)
        ap = 1.0
        ad = 1.0
        c1 = 0.0
        c2 = 0.0
        for i in range(n1):
            if free[i]:
                dxi = b[i]
                dx_a[i] = dxi
                dzi = -z[i] - z[i] * ix[i] * dxi
                dz_a[i] = dzi
                if dxi < 0.0:
                    ap = min(ap, -x[i] / dxi)
                if dzi < 0.0:
                    ad = min(ad, -z[i] / dzi)
                c1 += x[i] * dzi + dxi * z[i]
                c2 += dxi * dzi
            else:
                dx_a[i] = 0.0
                dz_a[i] = 0.0
        # -- pass B: affine s, y directions ------------------------------------------------
        for k in range(N):
            dxk = dx_a[k]
            dxk1 = dx_a[k + 1]
            a_cp = 0.0
            a_cq = 0.0
            for e in range(ptr[k], ptr[k + 1]):
                dse = -rp[e] - (p[e] * dxk + q[e] * dxk1)
                dye = -y[e] - dv[e] * dse
                if dse < 0.0:
                    ap = min(ap, -s[e] / dse)
                if dye < 0.0:
                    ad = min(ad, -y[e] / dye)
                ce = dse * dye
                cc[e] = ce
                c1 += s[e] * dye + dse * y[e]
                c2 += ce
                ci = ce * inv[e]
                a_cp += p[e] * ci
                a_cq += q[e] * ci
            sc_p[k] = a_cp
            sc_q[k] = a_cq
        a_aff = min(ap, ad)
        mu_a = (comp + a_aff * c1 + a_aff * a_aff * c2) / m
        sigma = min(max(mu_a / mu, 0.0), 1.0) ** 3
        smu = sigma * mu
        # -- corrector ------------------------------------------------------------------------
        for i in range(n1):
            if free[i]:
                lp = i < N
                rq = i > 0
                b[i] = (-g[i]
                        - ((sw_p[i] if lp else 0.0) + (sw_q[i - 1] if rq else 0.0))
                        + ((sc_p[i] if lp else 0.0) + (sc_q[i - 1] if rq else 0.0))
                        - smu * ((si_p[i] if lp else 0.0) + (si_q[i - 1] if rq else 0.0))
                        - (dx_a[i] * dz_a[i] - smu) * ix[i])
            else:
                b[i] = 0.0
        _ldl_solve(dd, ll, b)
        ap = INF
        ad = INF
        for i in range(n1):
            if free[i]:
                dxi = b[i]
                dx[i] = dxi
                dzi = (-(x[i] * z[i] + dx_a[i] * dz_a[i] - smu) - z[i] * dxi) * ix[i]
                dz[i] = dzi
                if dxi < 0.0:
                    ap = min(ap, -x[i] / dxi)
                if dzi < 0.0:
                    ad = min(ad, -z[i] / dzi)
            else:
                dx[i] = 0.0
                dz[i] = 0.0
        # -- pass C: corrected s, y directions ------------------------------------------
        for k in range(N):
            dxk = dx[k]
            dxk1 = dx[k + 1]
            for e in range(ptr[k], ptr[k + 1]):
                dse = -rp[e] - (p[e] * dxk + q[e] * dxk1)
                dye = -y[e] - (cc[e] - smu) * inv[e] - dv[e] * dse
                dsl[e] = dse
                dy[e] = dye
                if dse < 0.0:
                    ap = min(ap, -s[e] / dse)
                if dye < 0.0:
                    ad = min(ad, -y[e] / dye)
        alpha = min(1.0, 0.99 * min(ap, ad))
        hist[it, 3] = alpha
        if not alpha > 1e-12:
            status = IPM_STALLED
            break
        for i in range(n1):
            if free[i]:
                x[i] += alpha * dx[i]
                z[i] += alpha * dz[i]
    return status, it, T, res_p, res_d, gap


# -- controllable sets (exact feasibility) ----------------------------------------------------
# A "line" j of a level is row j divided by |p_j|: (+-x) + A_j t <= B_j, the sign + for rows
# with p > 0 (upper bounds on x), - for p < 0 (lower bounds); index -1 is x >= 0 (A = B = 0).
# t-bound provenance kinds:
T_BOUND = 0  # the bound of C[k+1] itself
T_ROW = 1    # a row with p = 0
T_PAIR = 2   # x eliminated from an upper row and a lower row (or x >= 0)
T_NONE = 3   # t prescribed (substituted): no t in the rows


@njit(cache=True)
def _max_min_lines(js, nj, A, B, T1, T2):
    """max over t in [T1, T2] of h(t) = min_j (B_j - A_j t), lines ``js[:nj]``.

    Returns (value, mode, j1, j2): mode 0 crossing of j1 (A > 0) and j2 (A <= 0); 1 the end
    T2 with j1 (A <= 0); 2 the end T1 with j1 (A > 0); 3 T2 = inf and a flat j1; 4 unbounded.
    """
    if nj == 0:
        return INF, 4, -1, -1
    if T2 == INF:
        cur = js[0]
        for jj in range(1, nj):
            j = js[jj]
            if A[j] > A[cur] or (A[j] == A[cur] and B[j] < B[cur]):
                cur = j
        if A[cur] < 0.0:
            return INF, 4, -1, -1
        if A[cur] == 0.0:
            return B[cur], 3, cur, -1
        t = INF
    else:
        t = T2
        cur = js[0]
        vcur = B[cur] - A[cur] * t
        for jj in range(1, nj):
            j = js[jj]
            v = B[j] - A[j] * t
            if v < vcur or (v == vcur and A[j] < A[cur]):
                cur = j
                vcur = v
        if A[cur] <= 0.0:
            return vcur, 1, cur, -1
    prev = -1
    for _ in range(nj + 1):
        # cur has A > 0: h increases to the left; next breakpoint to the left
        best = -INF
        nxt = -1
        for jj in range(nj):
            j = js[jj]
            if A[j] < A[cur]:
                tc = (B[cur] - B[j]) / (A[cur] - A[j])
                if tc > best or (tc == best and nxt >= 0 and A[j] < A[nxt]):
                    best = tc
                    nxt = j
        if nxt < 0 or best <= T1:
            return B[cur] - A[cur] * T1, 2, cur, -1
        prev = cur
        cur = nxt
        t = min(best, t)
        if A[cur] <= 0.0:
            return B[cur] - A[cur] * t, 0, prev, cur
    return B[cur] - A[cur] * t, 0, prev, cur


@njit(cache=True)
def _level(k, ptr, p, q, r, x_free, t_free, tl, tu, margin, A, B, up, lw):
    """One level of the backward pass: the projection on x = a_k of the interval's polygon.

    Constraints: rows of interval k (substituted), t = a_{k+1} in [tl, tu] (if ``t_free``),
    x >= 0 (if ``x_free``; else x is substituted and absent). ``A, B`` (L,) and ``up, lw``
    (scratch index arrays) are work space. A t-range empty by less than ``margin`` (relative)
    is taken as the single point between (rounding, not a proof).

    Returns (ok, T1, T2, k1, e11, e12, k2, e21, e22, lo, lo_mode, lo_j1, lo_j2, hi, hi_mode,
    hi_j1, hi_j2): ok False when the t-range is empty (T1 > T2) or a pair of rows contradicts
    (then k1 = -1, e11, e12 the pair). (k, e1, e2) is the provenance of T1 and T2.
    """
    if t_free:
        T1, T2 = tl, tu
        k1, k2 = T_BOUND, T_BOUND
    else:
        T1, T2 = 0.0, 0.0
        k1, k2 = T_NONE, T_NONE
    e11 = e12 = e21 = e22 = -1
    nu = 0
    nl = 0
    for e in range(ptr[k], ptr[k + 1]):
        pe = p[e]
        qe = q[e]
        if pe > 0.0:
            A[e] = qe / pe
            B[e] = r[e] / pe
            up[nu] = e
            nu += 1
        elif pe < 0.0:
            A[e] = -qe / pe
            B[e] = -r[e] / pe
            lw[nl] = e
            nl += 1
        elif qe > 0.0:
            v = r[e] / qe
            if v < T2:
                T2, k2, e21, e22 = v, T_ROW, e, -1
        elif qe < 0.0:
            v = r[e] / qe
            if v > T1:
                T1, k1, e11, e12 = v, T_ROW, e, -1
    if x_free:
        # pairs: x <= B_u - A_u t  and  x >= -B_l + A_l t  (lines of lw are -x + A t <= B)
        for ii in range(nu):
            u = up[ii]
            for jj in range(nl + 1):
                if jj < nl:
                    l = lw[jj]
                    c = A[u] + A[l]
                    d = B[u] + B[l]
                else:
                    l = -1
                    c = A[u]
                    d = B[u]
                if c > 0.0:
                    if d < T2 * c:
                        T2, k2, e21, e22 = d / c, T_PAIR, u, l
                elif c < 0.0:
                    if d < T1 * c:
                        T1, k1, e11, e12 = d / c, T_PAIR, u, l
                elif d < -margin * (abs(B[u]) + (abs(B[l]) if l >= 0 else 0.0)):
                    return (False, T1, T2, -1, u, l, -1, -1, -1,
                            0.0, 4, -1, -1, 0.0, 4, -1, -1)
    if not T1 <= T2:
        if T1 - T2 <= margin * max(abs(T1), abs(T2)):
            T1 = T2 = 0.5 * (T1 + T2)
        else:
            return (False, T1, T2, k1, e11, e12, k2, e21, e22, 0.0, 4, -1, -1, 0.0, 4, -1, -1)
    if not x_free:
        return (True, T1, T2, k1, e11, e12, k2, e21, e22, 0.0, 4, -1, -1, 0.0, 4, -1, -1)
    hi, hm, h1, h2 = _max_min_lines(up, nu, A, B, T1, T2)
    # lower bound: max of (-x) over the lines of lw and x >= 0 (index -1 stands for it)
    nlo, lm, l1, l2 = _max_min_lines(lw, nl, A, B, T1, T2)
    if nl == 0 or nlo > 0.0:
        lo, lm, l1, l2 = 0.0, 3, -1, -1
    else:
        lo = -nlo
    if lo > hi:  # rounding: the polygon is a point
        lo = hi
    return (True, T1, T2, k1, e11, e12, k2, e21, e22, lo, lm, l1, l2, hi, hm, h1, h2)


@njit(cache=True)
def backward(ptr, p, q, r, free, fval, clo, chi, margin, reduce, eps, keep):
    """Controllable sets C[k] = [clo[k], chi[k]]: the a_k from which the rows of intervals
    k..N-1 can be met. Returns the interval at which a set became empty (-1: feasible).

    With ``reduce``, each interval's rows are first reduced (:func:`_reduce_interval`,
    with a_k >= 0 and a_{k+1} in C[k+1], which depends on later intervals only) and its
    set is computed from the rows kept, accepted only if a point of the reduced polygon
    meets every row of the interval (then the polygon is not empty and the reduction
    exact); otherwise all rows are kept and used. ``keep`` (L,) receives the marks.
    See :func:`_level` for ``margin``.
    """
    n1 = free.size
    N = n1 - 1
    L = p.size
    A = np.empty(L)
    B = np.empty(L)
    up = np.empty(L + 1, np.int64)
    lw = np.empty(L + 1, np.int64)
    mmax = 0
    for k in range(N):
        mmax = max(mmax, ptr[k + 1] - ptr[k])
    un = np.empty(mmax)
    vn = np.empty(mmax)
    wn = np.empty(mmax)
    idx = np.empty(mmax + 1, np.int64)
    kp = np.empty(mmax)
    kq = np.empty(mmax)
    kr = np.empty(mmax)
    kptr = np.zeros(2, np.int64)
    if free[N]:
        clo[N], chi[N] = 0.0, INF
    else:
        clo[N], chi[N] = fval[N], fval[N]
    for k in range(N - 1, -1, -1):
        a0 = ptr[k]
        m = ptr[k + 1] - a0
        done = False
        if reduce and free[k] and m > 0:
            tf = free[k + 1]
            tlo = clo[k + 1] if tf else -INF
            thi = chi[k + 1] if tf else INF
            nk = _reduce_interval(a0, m, p, q, r, 0.0, tlo, thi, eps, un, vn, wn, idx, keep)
            n = 0
            for j in range(a0, a0 + m):
                if keep[j]:
                    kp[n], kq[n], kr[n] = p[j], q[j], r[j]
                    n += 1
            kptr[1] = nk
            res = _level(0, kptr, kp, kq, kr, True, tf, clo[k + 1], chi[k + 1], margin,
                         A, B, up, lw)
            if res[0]:
                # a witness point of the reduced polygon: t = T1, x within its range there
                tw = res[1] if tf else 0.0
                xl = 0.0
                xh = INF
                for j in range(nk):
                    if kp[j] > 0.0:
                        xh = min(xh, (kr[j] - kq[j] * tw) / kp[j])
                    elif kp[j] < 0.0:
                        xl = max(xl, (kr[j] - kq[j] * tw) / kp[j])
                xw = xl if xh == INF else 0.5 * (xl + xh)
                ok = xl <= xh + 1e-12 * (abs(xl) + abs(xh))
                for j in range(a0, a0 + m):
                    if not ok:
                        break
                    lhs = p[j] * xw + q[j] * tw
                    ok = lhs - r[j] <= 1e-12 * (abs(r[j]) + abs(p[j] * xw) + abs(q[j] * tw))
                done = ok
        if not done:
            if reduce:
                for j in range(a0, a0 + m):
                    keep[j] = True
            res = _level(k, ptr, p, q, r, free[k], free[k + 1], clo[k + 1], chi[k + 1],
                         margin, A, B, up, lw)
            if not res[0]:
                return k
        if free[k]:
            clo[k], chi[k] = res[9], res[13]
        else:
            clo[k], chi[k] = fval[k], fval[k]
    return -1


@njit(cache=True)
def _add_line(y, j, p, mult):
    """y += mult * row j / |p_j| (nothing for j = -1, the bound x >= 0)."""
    if j >= 0:
        y[j] += mult / abs(p[j])


@njit(cache=True)
def _add_tbound(y, kind, e1, e2, A, p, q, mult, upper):
    """y += mult * (the rows behind a t-bound); returns True if it is C[k+1]'s own bound."""
    if kind == T_BOUND:
        return True
    if kind == T_ROW:
        y[e1] += mult / abs(q[e1])
    elif kind == T_PAIR:
        c = A[e1] + (A[e2] if e2 >= 0 else 0.0)
        f = mult / abs(c)
        _add_line(y, e1, p, f)
        _add_line(y, e2, p, f)
    return False


@njit(cache=True)
def farkas(ptr, p, q, r, free, clo, chi, k_fail, margin, y):
    """A Farkas vector y >= 0 (L,) for an empty C[k_fail]: combining the rows with y gives
    ``0 <= (negative number)`` up to terms in a >= 0 (so G_free^T y >= 0, r^T y < 0).

    Built from the failing level's two contradicting t-bounds, each traced through the
    levels k_fail + 1, ... that produced the bounds of C it used.
    """
    L = p.size
    A = np.empty(L)
    B = np.empty(L)
    up = np.empty(L + 1, np.int64)
    lw = np.empty(L + 1, np.int64)
    y[:] = 0.0
    k = k_fail
    res = _level(k, ptr, p, q, r, free[k], free[k + 1], clo[k + 1], chi[k + 1], margin,
                 A, B, up, lw)
    if res[3] == -1:  # a contradicting pair of rows
        _add_line(y, res[4], p, 1.0)
        _add_line(y, res[5], p, 1.0)
        return
    # (t <= T2) + (-t <= -T1): 0 <= T2 - T1 < 0; chains: (level, side: 1 hi / 0 lo, mult)
    chains_k = np.array([k + 1, k + 1])
    chains_side = np.array([1, 0])
    chains_mult = np.zeros(2)
    if _add_tbound(y, res[6], res[7], res[8], A, p, q, 1.0, True):
        chains_mult[0] = 1.0
    if _add_tbound(y, res[3], res[4], res[5], A, p, q, 1.0, False):
        chains_mult[1] = 1.0
    for c in range(2):
        j = chains_k[c]
        side = chains_side[c]
        mult = chains_mult[c]
        while mult > 0.0 and j < free.size - 1 and free[j]:
            res = _level(j, ptr, p, q, r, True, free[j + 1], clo[j + 1], chi[j + 1], margin,
                         A, B, up, lw)
            if side == 1:
                mode, j1, j2 = res[14], res[15], res[16]
            else:
                mode, j1, j2 = res[10], res[11], res[12]
            tmult = 0.0
            tside = 1
            if mode == 0:
                a1, a2 = A[j1], (A[j2] if j2 >= 0 else 0.0)
                _add_line(y, j1, p, mult * (-a2) / (a1 - a2))
                _add_line(y, j2, p, mult * a1 / (a1 - a2))
            elif mode == 1:  # end T2 with line j1: mult * (line + (-A) (t <= T2))
                _add_line(y, j1, p, mult)
                a1 = A[j1] if j1 >= 0 else 0.0
                if -a1 > 0.0 and _add_tbound(y, res[6], res[7], res[8], A, p, q,
                                              mult * (-a1), True):
                    tmult, tside = mult * (-a1), 1
            elif mode == 2:  # end T1 with line j1: mult * (line + A (-t <= -T1))
                _add_line(y, j1, p, mult)
                a1 = A[j1] if j1 >= 0 else 0.0
                if a1 > 0.0 and _add_tbound(y, res[3], res[4], res[5], A, p, q,
                                             mult * a1, False):
                    tmult, tside = mult * a1, 0
            elif mode == 3:
                _add_line(y, j1, p, mult)
            j += 1
            side = tside
            mult = tmult


@njit(cache=True)
def kkt(ds, free, k, p, q, r, a, y, z):
    """T and relative KKT residuals of (a, y, z) for rows in any order (substituted).

    Returns (T, primal, dual, gap) as documented on :class:`toptour.topp.ipm.IpmResult`.
    """
    n1 = a.size
    N = n1 - 1
    g = np.empty(n1)
    hd = np.empty(n1)
    ho = np.empty(N)
    T = _derivatives(a, ds, free, g, hd, ho)
    rnorm = 0.0
    viol = 0.0
    comp = 0.0
    for e in range(k.size):
        ke = k[e]
        g[ke] += p[e] * y[e]
        g[ke + 1] += q[e] * y[e]
        rnorm = max(rnorm, abs(r[e]))
        res = p[e] * a[ke] + q[e] * a[ke + 1] - r[e]
        viol = max(viol, res)
        comp += y[e] * abs(res)
    gmax = 0.0
    dual = 0.0
    g0 = np.empty(n1)
    _derivatives(a, ds, free, g0, hd, ho)
    for i in range(n1):
        if free[i]:
            dual = max(dual, abs(g[i] - z[i]))
            gmax = max(gmax, abs(g0[i]))
            comp += a[i] * z[i]
    return T, viol / (1.0 + rnorm), dual / (1.0 + gmax), comp / T


# -- the whole solve, one call ------------------------------------------------------------------
CORE_IPM = 0        # nothing proved yet: run the IPM
CORE_ROW = 1        # a row with both ends prescribed fails (info: the row)
CORE_REST = 2       # an interval with both ends prescribed at rest (info: the interval)
CORE_EMPTY = 3      # a controllable set is empty (info: the interval)


@njit(cache=True)
def input_error(ds, k, p, q, r, fixed_value):
    """What is wrong with :func:`prepare`'s inputs (shapes checked by the caller): 0 nothing,
    1 an interval ``ds <= 0`` (or NaN), 2 a row interval outside 0..N-1, 3 a prescribed value
    below 0 (or NaN), 4 a non-finite ``p``, ``q``, ``r`` or prescribed value."""
    N = ds.size
    for i in range(N):
        if not ds[i] > 0.0:
            return 1
    for e in range(k.size):
        if k[e] < 0 or k[e] >= N:
            return 2
    for j in range(fixed_value.size):
        if fixed_value[j] < 0.0:
            return 3
    for e in range(p.size):
        if not (np.isfinite(p[e]) and np.isfinite(q[e]) and np.isfinite(r[e])):
            return 4
    for j in range(fixed_value.size):
        if not np.isfinite(fixed_value[j]):
            return 4
    return 0


@njit(cache=True)
def prepare(ds, k, p, q, r, fixed_index, fixed_value, margin):
    """Substitute the prescribed values and sort the remaining rows by interval.

    Returns (code, info, free, af, p2, q2, r2, order, ptr, ps, qs, rs): ``p2, q2, r2`` (L,)
    the substituted rows in the given order; ``order`` the rows that still hold a free
    value, sorted by interval (counting sort), ``ptr`` (N+1,) their interval pointers and
    ``ps, qs, rs`` their values. ``code`` CORE_ROW / CORE_REST flag a proof found here.
    """
    N = ds.size
    n1 = N + 1
    L = k.size
    free = np.ones(n1, np.bool_)
    af = np.zeros(n1)
    for j in range(fixed_index.size):
        free[fixed_index[j]] = False
        af[fixed_index[j]] = fixed_value[j]
    p2 = np.empty(L)
    q2 = np.empty(L)
    r2 = np.empty(L)
    counts = np.zeros(n1 + 1, np.int64)
    code = CORE_IPM
    info = -1
    for e in range(L):
        ke = k[e]
        pe, qe, re = p[e], q[e], r[e]
        sc = abs(re)
        if not free[ke]:
            re -= pe * af[ke]
            sc += abs(pe * af[ke])
            pe = 0.0
        if not free[ke + 1]:
            re -= qe * af[ke + 1]
            sc += abs(qe * af[ke + 1])
            qe = 0.0
        p2[e], q2[e], r2[e] = pe, qe, re
        if pe == 0.0 and qe == 0.0:
            if re < -margin * sc and code == CORE_IPM:
                code, info = CORE_ROW, e
        else:
            counts[ke + 1] += 1
    ptr = np.empty(n1, np.int64)
    acc = 0
    for i in range(n1):
        acc += counts[i]
        ptr[i] = acc
    La = ptr[N]
    order = np.empty(La, np.int64)
    fill = ptr.copy()
    for e in range(L):
        if p2[e] != 0.0 or q2[e] != 0.0:
            order[fill[k[e]]] = e
            fill[k[e]] += 1
    if code == CORE_IPM:
        for j in range(N):
            if not free[j] and not free[j + 1] and af[j] == 0.0 and af[j + 1] == 0.0:
                code, info = CORE_REST, j
                break
    ps = np.empty(La)
    qs = np.empty(La)
    rs = np.empty(La)
    for j in range(La):
        e = order[j]
        ps[j], qs[j], rs[j] = p2[e], q2[e], r2[e]
    return code, info, free, af, p2, q2, r2, order, ptr, ps, qs, rs


@njit(cache=True)
def setup(ptr, ps, qs, rs, free, af, chi, fixed_value):
    """Scale (geometric mean of the finite controllable maxima), normalized rows, the start.

    Rows ``ps, qs, rs`` are normalized in place (row e divided by ``wn[e]``, the largest of
    its scaled |p|, |q|, |r|). Returns (scale, wn, x, s, y, z): the start x = 1 at free
    points (units of scale), s = max(r - G x, 1), y = 1, z = 1.
    """
    n1 = free.size
    N = n1 - 1
    La = ps.size
    nh = 0
    acc = 0.0
    for i in range(n1):
        if free[i] and chi[i] < INF and chi[i] > 0.0:
            acc += math.log(chi[i])
            nh += 1
    if nh == 0:
        for j in range(fixed_value.size):
            if fixed_value[j] > 0.0:
                acc += math.log(fixed_value[j])
                nh += 1
    scale = math.exp(acc / nh) if nh > 0 else 1.0
    wn = np.empty(La)
    x = np.empty(n1)
    z = np.zeros(n1)
    for i in range(n1):
        if free[i]:
            x[i] = 1.0
            z[i] = 1.0
        else:
            x[i] = af[i] / scale
    s = np.empty(La)
    for kk in range(N):
        for j in range(ptr[kk], ptr[kk + 1]):
            pn = ps[j] * scale
            qn = qs[j] * scale
            w = max(abs(pn), abs(qn), abs(rs[j]))
            if not w > 0.0:
                w = 1.0
            wn[j] = w
            ps[j] = pn / w
            qs[j] = qn / w
            rs[j] = rs[j] / w
            s[j] = max(rs[j] - ps[j] * x[kk] - qs[j] * x[kk + 1], 1.0)
    return scale, wn, x, s, np.ones(La), z


@njit(cache=True)
def finish(free, af, order, wn, scale, x, y, z, L):
    """Back to the given units: a = x * scale, y_e = y / (w_e sqrt(scale)), z / scale^1.5."""
    n1 = free.size
    a = np.empty(n1)
    za = np.zeros(n1)
    for i in range(n1):
        if free[i]:
            a[i] = x[i] * scale
            za[i] = z[i] / scale ** 1.5
        else:
            a[i] = af[i]
    ya = np.zeros(L)
    f = 1.0 / math.sqrt(scale)
    for j in range(order.size):
        ya[order[j]] = y[j] / wn[j] * f
    return a, ya, za


@njit(cache=True)
def _reduce_interval(a0, m, ps, qs, rs, xlo, tlo, thi, eps, un, vn, wn, idx, keep):
    """Mark in ``keep`` the rows a0..a0+m-1 of one interval not implied by the others and by
    x >= xlo, t in [tlo, thi] (given the polygon is not empty); returns how many.

    Row j is kept iff its line p x + q t = r meets the polygon of the others in a segment
    of length > -eps (relative), so rows that only touch a vertex are kept too: dropping is
    conservative. Exact parallels: the tighter one stays (the lower index among equals).
    If the polygon is empty the marks mean nothing: the caller checks a witness point.
    """
    for jj in range(m):
        j = a0 + jj
        big = max(abs(ps[j]), abs(qs[j]))
        if big > 0.0:  # scaled first: no underflow of p^2 + q^2 for tiny coefficients
            pb, qb = ps[j] / big, qs[j] / big
            nrm = 1.0 / (big * math.sqrt(pb * pb + qb * qb))
        else:  # a row 0 <= r on this interval: no line; handled below
            nrm = 0.0
        un[jj] = ps[j] * nrm
        vn[jj] = qs[j] * nrm
        wn[jj] = rs[j] * nrm if big > 0.0 else rs[j]
    # the inner loop tries first the row closest to the origin and the rows kept so far:
    # they drop most others; then all rows
    imin = 0
    for i2 in range(1, m):
        if wn[i2] < wn[imin]:
            imin = i2
    nk = 0
    idx[0] = imin
    for jj in range(m):
        keep[a0 + jj] = False
        pj, qj, rj = un[jj], vn[jj], wn[jj]
        if pj == 0.0 and qj == 0.0:  # 0 <= r: implied if r >= 0, else the row that empties it
            if rj < 0.0:
                keep[a0 + jj] = True
                nk += 1
                idx[nk] = jj
            continue
        x0, t0 = rj * pj, rj * qj  # closest point of the line to the origin
        dx, dt = -qj, pj  # unit direction
        lo, hi = -INF, INF
        if dx > 0.0:
            lo = max(lo, (xlo - x0) / dx)
        elif dx < 0.0:
            hi = min(hi, (xlo - x0) / dx)
        elif x0 < xlo:
            hi = -INF
        if dt > 0.0:
            lo = max(lo, (tlo - t0) / dt)
            hi = min(hi, (thi - t0) / dt)
        elif dt < 0.0:
            lo = max(lo, (thi - t0) / dt)
            hi = min(hi, (tlo - t0) / dt)
        elif t0 < tlo or t0 > thi:
            hi = -INF
        tol = -eps * (1.0 + abs(rj))
        for i2 in range(nk + 1 + m):
            if not hi - lo > tol:
                break
            ii = idx[i2] if i2 <= nk else i2 - nk - 1
            if ii == jj:
                continue
            pi, qi = un[ii], vn[ii]
            c = pi * dx + qi * dt
            v = wn[ii] - (pi * x0 + qi * t0)
            if c > 1e-15:
                if v < hi * c:  # divide only when the bound tightens
                    hi = v / c
            elif c < -1e-15:
                if v < lo * c:
                    lo = v / c
            elif v < 0.0 or (v == 0.0 and ii < jj and pi * pj + qi * qj > 0.0):
                hi = -INF
        if hi - lo > tol:
            keep[a0 + jj] = True
            nk += 1
            idx[nk] = jj
    return nk


@njit(cache=True)
def compact(ptr, ps, qs, rs, order, keep):
    """The rows with ``keep``: (ptr, ps, qs, rs, order) compacted."""
    n1 = ptr.size
    N = n1 - 1
    n = 0
    for j in range(ps.size):
        if keep[j]:
            n += 1
    ptr2 = np.empty(n1, np.int64)
    ps2 = np.empty(n)
    qs2 = np.empty(n)
    rs2 = np.empty(n)
    order2 = np.empty(n, np.int64)
    m = 0
    ptr2[0] = 0
    for k in range(N):
        for j in range(ptr[k], ptr[k + 1]):
            if keep[j]:
                ps2[m], qs2[m], rs2[m], order2[m] = ps[j], qs[j], rs[j], order[j]
                m += 1
        ptr2[k + 1] = m
    return ptr2, ps2, qs2, rs2, order2


@njit(cache=True)
def solve_many(ds, k, P, Q, R, fixed_index, FV, run, tol, max_iter, margin, reduce, A, ok,
               iters, proved):
    """:func:`toptour.topp.solvers.ipm.solve_ipm` for B programs of one structure, one call.

    Rows ``P[b], Q[b], R[b]`` (B, L) on intervals ``k`` (L,), prescribed values ``FV[b]``
    (B, F) at ``fixed_index`` (F,), for each ``b`` with ``run[b]``. Sets ``ok[b]`` where the
    result is "optimal" by solve_ipm's rule (the kernel converged and the primal, dual and gap
    residuals recomputed from ``a, y, z`` are each within ``10 tol``), with ``A[b]`` its grid
    values (N + 1,) and ``iters[b]`` its iterations. ``proved[b]`` is the :func:`prepare` or
    :func:`backward` code where those found the program infeasible (CORE_ROW, CORE_REST,
    CORE_EMPTY; CORE_IPM otherwise): a lead, not a proof, which solve_ipm turns into one
    (a checked Farkas vector) or the caller into another.
    """
    B = P.shape[0]
    N = ds.size
    L = k.size
    hist = np.zeros((max_iter + 1, 4))
    clo = np.empty(N + 1)
    chi = np.empty(N + 1)
    lim = 10.0 * tol
    for b in range(B):
        ok[b] = False
        iters[b] = 0
        proved[b] = CORE_IPM
        if not run[b]:
            continue
        fv = FV[b].copy()
        code, info, free, af, p2, q2, r2, order, ptr, ps, qs, rs = prepare(
            ds, k, P[b].copy(), Q[b].copy(), R[b].copy(), fixed_index, fv, margin)
        if code != CORE_IPM:
            proved[b] = code
            continue
        keep = np.ones(ps.size, np.bool_)
        info = backward(ptr, ps, qs, rs, free, af, clo, chi, margin, reduce, 1e-12, keep)
        if info >= 0:
            proved[b] = CORE_EMPTY
            continue
        if reduce:
            ptr, ps, qs, rs, order = compact(ptr, ps, qs, rs, order, keep)
        scale, wn, x, s, yv, zv = setup(ptr, ps, qs, rs, free, af, chi, fv)
        st, it, _, _, _, _ = ipm(ds, free, ptr, ps, qs, rs, x, s, yv, zv, tol, max_iter, hist)
        iters[b] = it
        a, ya, za = finish(free, af, order, wn, scale, x, yv, zv, L)
        T, res_p, res_d, gap = kkt(ds, free, k, p2, q2, r2, a, ya, za)
        if st == IPM_OPTIMAL and res_p <= lim and res_d <= lim and gap <= lim:
            A[b, :] = a
            ok[b] = True
