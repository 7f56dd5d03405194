"""Scaling of the inner program: one typical sdot^2, and rows normalised to unit size.

The program is solved in ``a / sigma`` with ``sigma`` a typical ``sdot^2``: at every
evaluation point, the largest ``a`` each limit row allows with ``|b| ~ a`` (first-order rows:
exactly ``hi / A``), the smallest over all limit families at that point (the binding one), and
the median of that over the points. Taking the minimum over the families at each point, not
the median over all rows, keeps a tight limit of one family (a joint speed of 1e-3 rad/s beside
a torque of 140 N·m) from being swamped by the many rows of another. Each row is then divided by
its largest coefficient, so that an interior-point method converges whether ``sdot^2`` is 1e-6
or 1e6. The certificate (:mod:`toptour.topp.certify`) checks every answer in the original
units regardless.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from . import _hull


def median(x) -> float:
    """``np.median`` of a 1-D array (the same value, bit for bit), by ``np.partition``: a
    fifth of its per-call cost on the few hundred values of one program."""
    n = x.size
    h = n // 2
    if n % 2:
        return float(np.partition(x, h)[h])
    part = np.partition(x, (h - 1, h))
    return 0.5 * (float(part[h - 1]) + float(part[h]))


def typical_a(rows):
    """A typical sdot^2 (1/s^2) the rows allow: see the module docstring.

    Parameters
    ----------
    rows : RowSet
        Canonical rows ``lo <= A a + B b <= hi`` at E evaluation points, arrays (E, R), or
        (..., E, R) for a batch of programs (:mod:`toptour.topp.batch`).

    Returns
    -------
    float, or array (...) for batched rows
    """
    lead = rows.A.shape[:-2]
    if rows.n_rows == 0:
        return 1.0 if not lead else np.ones(lead)
    margin = np.minimum(rows.hi, -rows.lo)  # distance of a = b = 0 from the bounds
    den = np.abs(rows.A) + np.abs(rows.B)
    with np.errstate(divide="ignore", invalid="ignore"):
        est = np.where((margin > 0) & (den > 0), margin / den, np.inf)
    per_point = est.min(axis=-1)
    if not lead:
        per_point = per_point[np.isfinite(per_point) & (per_point > 0)]
        if per_point.size == 0:
            return 1.0
        sigma = median(per_point)
        return sigma if np.isfinite(sigma) and sigma > 0 else 1.0
    per_point = np.where(np.isfinite(per_point) & (per_point > 0), per_point, np.nan)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-nan slices: handled below
        sigma = np.nanmedian(per_point, axis=-1)
    return np.where(np.isfinite(sigma) & (sigma > 0), sigma, 1.0)


@dataclass(frozen=True)
class ScaledRows:
    """Finite, normalized one-sided rows ``p a~_k + q a~_{k+1} <= rhs`` (a~ = a / sigma).

    Attributes
    ----------
    k : int array (L,)
        Interval of each row.
    p, q, rhs : arrays (L,)
    sigma : float
        The scale of a (1/s^2).
    weight : array (L,)
        What each row was divided by (its largest coefficient): a multiplier ``y`` of a scaled
        row is ``y / weight`` in the units of the original row ``P a_k + Q a_{k+1} <= hi``
        with ``a`` in 1/s^2 (times ``1 / sigma`` for the variable change).
    source : int array (L,)
        Where each row comes from: ``e * R + j`` for limit row e, column j (upper side),
        ``-(e * R + j) - 1`` for its lower side, ``E * R + i`` for bound row i.
    """

    k: np.ndarray
    p: np.ndarray
    q: np.ndarray
    rhs: np.ndarray
    sigma: float
    weight: np.ndarray
    source: np.ndarray


def row_weight(P, Q, bound):
    """Each row side's divisor: the largest of |P|, |Q| and |bound| (in units where a~ ~ 1),
    so a row whose coefficients are tiny against its bound (a joint that barely moves)
    becomes a harmless row, not one with an enormous right-hand side."""
    with np.errstate(invalid="ignore"):
        w = np.maximum(np.maximum(np.abs(P), np.abs(Q)),
                       np.where(np.isfinite(bound), np.abs(bound), 0.0))
    return np.where(w > 0, w, 1.0)


def scaled_rows(disc, sigma: float | None = None) -> ScaledRows:
    """The rows with finite bounds, scaled by sigma and normalized, as ``... <= rhs``."""
    sigma = disc.scale if sigma is None else float(sigma)
    return scaled_arrays(disc.interval, disc.P, disc.Q, disc.lo, disc.hi, disc.bound_interval,
                         disc.bound_P, disc.bound_Q, disc.bound_hi, sigma)


def scaled_arrays(interval, P, Q, lo, hi, bound_interval, bound_P, bound_Q, bound_hi,
                  sigma) -> ScaledRows:
    """:func:`scaled_rows` of a discretization's arrays: ``P, Q, lo, hi`` (..., E, R), the
    bounds (..., E1), ``sigma`` a float or (B,) for a batch of programs with the same
    structure; the result's ``p, q, rhs, weight`` are then (B, L), ``k`` and ``source``
    (L,). Compiled (:func:`toptour.topp._hull.scaled_rows`) where numba is, else the numpy
    lines below, the readable form (the tests hold the two equal bit for bit)."""
    sig = np.asarray(sigma, dtype=float)
    if _hull.HAVE_NUMBA and P.ndim in (2, 3):
        one = P.ndim == 2
        c = (lambda x: np.ascontiguousarray(x)[None]) if one else np.ascontiguousarray
        k, p, q, rhs, w, src = _hull.scaled_rows(
            np.ascontiguousarray(interval), c(P), c(Q), c(lo), c(hi),
            np.ascontiguousarray(bound_interval), c(bound_P), c(bound_Q), c(bound_hi),
            np.ascontiguousarray(sig.reshape(-1)))
        if one:
            p, q, rhs, w = p[0], q[0], rhs[0], w[0]
        return ScaledRows(k=k, p=p, q=q, rhs=rhs, sigma=float(sig) if one else sig,
                          weight=w, source=src)
    P = P * sig[..., None, None]
    Q = Q * sig[..., None, None]
    *lead, E, R = P.shape
    lead = tuple(lead)
    k = np.broadcast_to(interval[:, None], (E, R))
    src = np.arange(E * R).reshape(E, R)
    fin_hi = np.isfinite(hi.reshape(-1, R)[0]) if R else np.zeros(0, bool)
    fin_lo = np.isfinite(lo.reshape(-1, R)[0]) if R else np.zeros(0, bool)
    w_hi, w_lo = row_weight(P, Q, hi), row_weight(P, Q, lo)

    def flat(x, mask):
        return x[..., mask].reshape(lead + (-1,))

    parts = {"k": [k[:, fin_hi].ravel(), k[:, fin_lo].ravel()],
             "p": [flat(P / w_hi, fin_hi), flat(-P / w_lo, fin_lo)],
             "q": [flat(Q / w_hi, fin_hi), flat(-Q / w_lo, fin_lo)],
             "r": [flat(hi / w_hi, fin_hi), flat(-lo / w_lo, fin_lo)],
             "w": [flat(w_hi, fin_hi), flat(w_lo, fin_lo)],
             "s": [src[:, fin_hi].ravel(), -src[:, fin_lo].ravel() - 1]}
    if bound_hi.shape[-1]:  # merged speed bounds, scaled and normalized the same way
        bp, bq, bh = bound_P * sig[..., None], bound_Q * sig[..., None], bound_hi
        wb = row_weight(bp, bq, bh)
        parts["k"].append(bound_interval)
        parts["p"].append(bp / wb)
        parts["q"].append(bq / wb)
        parts["r"].append(bh / wb)
        parts["w"].append(wb)
        parts["s"].append(E * R + np.arange(bh.shape[-1]))
    cat = {key: np.concatenate(v, axis=-1) for key, v in parts.items()}
    return ScaledRows(k=cat["k"], p=cat["p"], q=cat["q"], rhs=cat["r"],
                      sigma=float(sig) if not lead else sig, weight=cat["w"],
                      source=cat["s"])
