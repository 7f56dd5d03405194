"""The a-posteriori certificate: every profile checked in the original units before it is trusted.

A solver works on scaled, normalised rows (:mod:`toptour.topp.scaling`); its tolerances are
relative to that scaling, and a poor scale (limits of very different sizes) can leave a limit
broken several times over while the solver reports success. So every profile is checked here,
in N·m, rad/s, m/s:

- at the scheme's own evaluation points (where the discretized problem puts its rows), every
  limit's use must be at most ``1 + grid_tol``;
- for the schemes that promise the limits between grid points too (``"hull"``), between the
  grid points, at most ``1 + dense_tol``. ``"hull"`` bounds the quadratic interpolant of every
  row through u = 0, 1/2, 1 of each interval; what it leaves is the remainder, whose leading
  (cubic) term ``u (u - 1/2) (u - 1)`` peaks at ``u = 1/2 +- 1/(2 sqrt 3)``: the check is made
  there (:data:`DENSE_U`), two points per interval, the ones the scheme can miss. (The
  user-facing :meth:`~toptour.topp.result.Parameterization.limit_ratios` resamples 16 points
  per interval; the property tests hold certified profiles to 0.5% on it.)

What fails the dense check can be mended: the rows at a dense point are linear in
``(a_k, a_{k+1})`` like every other row of that interval, so :func:`dense_rows` returns them,
the solver adds them and solves again (:func:`toptour.topp.registry.solve`); what fails at the
grid is re-solved with the scale of the binding limit, and otherwise reported "inaccurate"
with the worst violation in the message.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constraints.base import FIRST_ORDER
from . import _hull
from .discretization import DENSE_SCHEMES, DENSE_U, interval_points, pairs, scheme_points

#: allowed limit use at the scheme's own points (solver tolerance, relative to the limit)
GRID_TOL = 1e-6
#: allowed limit use on the dense resampling of the schemes that promise it
DENSE_TOL = 5e-3
#: resampling points per interval (ends included) of ``limit_ratios()``
N_DENSE = 16


@dataclass(frozen=True)
class Certificate:
    """What the check found, in the original units.

    Attributes
    ----------
    ok : bool
        Every checked limit use within its tolerance.
    worst_grid : float
        Largest limit use at the scheme's own evaluation points (1 = at the limit).
    worst_dense : float or None
        Largest limit use on the dense resampling (None where the scheme does not promise it).
    worst_name : str
        The row of the largest violation (or use), e.g. ``"torque[0]"``.
    worst_s : float
        Its path parameter.
    grid_tol, dense_tol : float
    dense_points : float
        Points per interval of the dense check (on average: 2, plus 16 on the intervals too
        coarse for the quadratic model).
    refinements : int
        Rounds of dense rows added before this check.
    """

    ok: bool
    worst_grid: float
    worst_dense: float | None
    worst_name: str
    worst_s: float
    grid_tol: float = GRID_TOL
    dense_tol: float = DENSE_TOL
    dense_points: float = len(DENSE_U)
    refinements: int = 0

    @property
    def worst_ratio(self) -> float:
        return max(self.worst_grid, self.worst_dense or 0.0)

    @property
    def grid_ok(self) -> bool:
        return self.worst_grid <= 1 + self.grid_tol

    def describe(self) -> str:
        where = "dense resampling" if (self.worst_dense or 0) > self.worst_grid else "grid"
        return (f"{self.worst_name} at s = {self.worst_s:.6g} uses {self.worst_ratio:.6g} of "
                f"its limit ({where})")


def dense_samples(grid, a, b, n_dense: int = N_DENSE, u=None):
    """Points resampling every interval: (interval k, u, s, segment, a, b), each (N * n,):
    ``n_dense`` points per interval, ends included, or the fractions ``u`` of each."""
    u = np.linspace(0.0, 1.0, max(int(n_dense), 2)) if u is None else np.asarray(u, float)
    k, uu, s, seg = interval_points(grid, tuple(float(x) for x in u.ravel()))
    a_d = np.maximum(a[k] + (a[k + 1] - a[k]) * uu, 0.0)
    return k, uu, s, seg, a_d, b[k]


def _worst(ratios, names, s):
    if ratios.size == 0:
        return 0.0, "", 0.0
    e, j = np.unravel_index(int(np.argmax(ratios)), ratios.shape)
    return float(ratios[e, j]), names[j], float(s[e])


#: a cubic remainder above this share of a limit marks an interval for the full resampling
REMAINDER_TOL = 1e-3
#: ... if that row could reach its limit: its use plus this many times its remainder reaches
#: 1 - 1e-2 (a row with more headroom than ten times its observed deviation from the
#: quadratic model is not resampled; on the six-axis example this leaves 0-5 of 17-31 coarse
#: intervals, and the true maximum on 64 points per interval stayed within 2e-6 of 1)
HEADROOM_FACTOR = 10.0


def _values(rows, a, b):
    """Physical values of the rows (..., E, R) and each row's tightest finite limit size."""
    v = rows.A * a[..., None] + rows.B * b[..., None] + rows.offset
    with np.errstate(invalid="ignore"):
        lim = np.fmin(np.where(np.isfinite(rows.hi), np.abs(rows.hi + rows.offset), np.nan),
                      np.where(np.isfinite(rows.lo), np.abs(rows.lo + rows.offset), np.nan))
    return v, np.where(np.isfinite(lim) & (lim > 0), lim, np.inf)


def _dense(disc, a, b, v_scheme, dense_u):
    """The points examined between grid points, their rows and (a, b) there.

    Every interval at ``dense_u`` (the extrema of the hull's cubic remainder); an interval
    where a row differs from its quadratic interpolant through u = 0, 1/2, 1 by more than
    :data:`REMAINDER_TOL` of its limit (a grid too coarse for the quadratic model) and could
    reach that limit (:data:`HEADROOM_FACTOR`) is also resampled at :data:`N_DENSE` points, so
    higher-order terms cannot hide a violation.
    """
    grid, timing = disc.grid, disc.timing
    N = grid.n_intervals
    k, u, s, seg, a_d, b_d = dense_samples(grid, a, b, u=dense_u)
    if disc.dense_rows is not None and np.array_equal(dense_u, DENSE_U):
        rows = disc.dense_rows  # evaluated with the scheme's rows (discretize_on)
    else:
        rows = timing.rows_at(s, seg)
    v, lim = _values(rows, a_d, b_d)
    coarse = coarse_intervals(v_scheme, v, lim, k, u, N)
    if coarse.any():
        kk, uf, sf, rows_f, af, bf = _resampled(disc, a, b, coarse)
        rows = rows.stack(rows_f)
        k, u, s = (np.concatenate([x, y]) for x, y in ((k, kk), (u, uf), (s, sf)))
        a_d, b_d = np.concatenate([a_d, af]), np.concatenate([b_d, bf])
    return k, u, s, rows, a_d, b_d, int(coarse.sum())


def _resampled(disc, a, b, coarse):
    """The coarse intervals (bool (N,)) at :data:`N_DENSE` points each: (interval, u, s, rows,
    a, b) there."""
    k, u, s, seg, a_f, b_f = dense_samples(disc.grid, a, b, N_DENSE)
    sel = coarse[k]
    return k[sel], u[sel], s[sel], disc.timing.rows_at(s[sel], seg[sel]), a_f[sel], b_f[sel]


def coarse_intervals(v_scheme, v, lim, k, u, N: int) -> np.ndarray:
    """The intervals to resample at :data:`N_DENSE` points (``_dense``), bool (..., N).

    ``v_scheme`` (..., 3N, R): row values at the interval ends (interleaved) and midpoints;
    ``v``, ``lim`` (..., D, R) values and limit sizes at the dense points, which lie in
    intervals ``k`` (D,) at fractions ``u`` (D,), ``D / N`` points per interval in order.
    """
    v0 = v_scheme[..., 0:2 * N:2, :][..., k, :]
    v1 = v_scheme[..., 1:2 * N:2, :][..., k, :]
    vm = v_scheme[..., 2 * N:, :][..., k, :]
    uu = u[:, None]
    quad = v0 * (1 - uu) * (1 - 2 * uu) + vm * 4 * uu * (1 - uu) + v1 * uu * (2 * uu - 1)
    rem = np.abs(v - quad) / lim
    near = np.abs(v) / lim + HEADROOM_FACTOR * rem >= 1 - 1e-2
    flag = ((rem > REMAINDER_TOL) & near).any(axis=-1)
    if flag.shape[-1] == 0:
        return np.zeros(flag.shape[:-1] + (N,), bool)
    return flag.reshape(flag.shape[:-1] + (N, -1)).any(axis=-1)


def _examine(disc, a, b, points, dense, dense_u):
    timing = disc.timing
    interval, alpha, s_eval, seg_eval = scheme_points(disc.grid, disc.scheme)
    if points is not None:
        interval, alpha, s_eval, seg_eval = (x[points] for x in (interval, alpha, s_eval,
                                                                 seg_eval))
    a_e = alpha * a[interval] + (1 - alpha) * a[interval + 1]
    rows = disc.scheme_rows if disc.scheme_rows is not None else timing.rows_at(s_eval,
                                                                                seg_eval)
    if points is not None and disc.scheme_rows is not None:
        rows = rows.take(points)
    grid_part = (rows, rows.ratios(a_e, b[interval]), s_eval)
    if dense is None:
        dense = disc.scheme in DENSE_SCHEMES and points is None
    if not dense:
        return grid_part, None
    v_scheme, _ = _values(rows, a_e, b[interval])
    return grid_part, _dense(disc, a, b, v_scheme, dense_u)


def hull_checks(rows, dense, grid, a, b):
    """The checks of ``"hull"`` profiles at the scheme's points and at :data:`DENSE_U` of
    every interval, for B programs on one grid: rows (B, 3N, R) at
    :func:`~toptour.topp.discretization.scheme_points`, ``dense`` (B, 2N, R) at
    :func:`~toptour.topp.discretization.interval_points`, ``a`` (B, N+1), ``b`` (B, N).

    Returns ``(worst_grid, e_grid, j_grid, worst_dense, e_dense, j_dense, coarse)``, each (B,)
    but ``coarse`` (B, N): per program the largest limit use, the point and column where it
    is first reached, and the intervals to resample at :data:`N_DENSE` points
    (:func:`coarse_intervals`). Compiled (:func:`toptour.topp._hull.hull_check`) where numba
    is, else these numpy lines, the readable form (the tests hold the two equal)."""
    interval, alpha, _, _ = scheme_points(grid, "hull")
    kd, ud, _, _ = interval_points(grid, DENSE_U)
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    if _hull.HAVE_NUMBA:  # C-contiguous arrays: one compiled signature (the warm-up's)
        c = np.ascontiguousarray
        return _hull.hull_check(c(rows.A), c(rows.B), c(rows.lo), c(rows.hi), c(rows.offset),
                                rows.squared, interval, alpha, c(dense.A), c(dense.B),
                                c(dense.lo), c(dense.hi), c(dense.offset), kd, ud, a, b,
                                REMAINDER_TOL, HEADROOM_FACTOR)
    N = grid.n_intervals
    a_e = alpha * a[:, interval] + (1 - alpha) * a[:, interval + 1]
    v_s, _ = _values(rows, a_e, b[:, interval])
    a_d = np.maximum(a[:, kd] + (a[:, kd + 1] - a[:, kd]) * ud, 0.0)
    v, lim = _values(dense, a_d, b[:, kd])
    out = []
    for r in (rows.ratios(a_e, b[:, interval]), dense.ratios(a_d, b[:, kd])):
        B, E, R = r.shape
        if E * R == 0:
            out += [np.zeros(B), np.zeros(B, int), np.zeros(B, int)]
            continue
        i = r.reshape(B, -1).argmax(axis=1)
        out += [r.reshape(B, -1)[np.arange(B), i], i // R, i % R]
    return (*out, coarse_intervals(v_s, v, lim, kd, ud, N))


def _hull_check(disc, a, b):
    """:func:`_examine` and the two ``_worst`` of a ``"hull"`` profile, from the rows the
    discretization kept (:func:`hull_checks`); the coarse intervals' resampling goes through
    :meth:`TimingProblem.rows_at`. Returns ``(worst_grid, name, s, worst_dense, dense name,
    dense s, coarse intervals)``."""
    grid = disc.grid
    rows, dense = disc.scheme_rows, disc.dense_rows
    _, _, s_eval, _ = scheme_points(grid, "hull")
    _, _, s_d, _ = interval_points(grid, DENSE_U)
    wg, eg, jg, wd, ed, jd, coarse = (x[0] for x in hull_checks(
        rows.batched(1), dense.batched(1), grid, np.asarray(a)[None], np.asarray(b)[None]))
    names = rows.names
    out_d = [float(wd), names[jd] if names else "", float(s_d[ed]) if s_d.size else 0.0]
    n_coarse = int(coarse.sum())
    if n_coarse:  # resample the coarse intervals at N_DENSE points, as _dense does
        _, _, sf, rows_f, af, bf = _resampled(disc, a, b, coarse)
        w, nm, sw = _worst(rows_f.ratios(af, bf), names, sf)
        if w > out_d[0]:
            out_d = [w, nm, sw]
    return (float(wg), names[jg] if names else "", float(s_eval[eg]) if names else 0.0,
            *out_d, n_coarse)


def check(disc, a, b, *, points=None, dense_u=DENSE_U, dense: bool | None = None,
          grid_tol: float = GRID_TOL, dense_tol: float = DENSE_TOL,
          refinements: int = 0) -> Certificate:
    """Check a profile (``a`` (N+1,) in 1/s^2, ``b`` (N,)) against every limit of ``disc``.

    ``points`` restricts the grid check to some of the scheme's evaluation points (a bool mask
    over them; the RBF method uses its solve grid's points). ``dense`` defaults to whether the
    scheme promises the limits between grid points.
    """
    if (points is None and dense in (None, True) and disc.scheme == "hull"
            and disc.dense_rows is not None and disc.scheme_rows is not None
            and _hull.HAVE_NUMBA and np.array_equal(dense_u, DENSE_U)):  # the compiled checks
        worst_grid, name, s_w, worst_dense, name_d, s_d, n_coarse = _hull_check(disc, a, b)
    else:
        (rows, r_grid, s_eval), found = _examine(disc, a, b, points, dense, dense_u)
        worst_grid, name, s_w = _worst(r_grid, rows.names, s_eval)
        worst_dense = None
        if found is not None:
            k, u, s, rows_d, a_d, b_d, n_coarse = found
            worst_dense, name_d, s_d = _worst(rows_d.ratios(a_d, b_d), rows_d.names, s)
    n_points = 0
    if worst_dense is not None:
        n_points = len(dense_u) + (N_DENSE * n_coarse) / max(disc.n_intervals, 1)
        if worst_dense > worst_grid:
            name, s_w = name_d, s_d
    ok = worst_grid <= 1 + grid_tol and (worst_dense is None or worst_dense <= 1 + dense_tol)
    return Certificate(ok=bool(ok), worst_grid=worst_grid, worst_dense=worst_dense,
                       worst_name=name, worst_s=s_w, grid_tol=grid_tol, dense_tol=dense_tol,
                       dense_points=n_points, refinements=refinements)


def dense_rows(disc, a, b, dense_u=DENSE_U, threshold: float = 1e-4):
    """The rows at the examined dense points where some limit's use exceeds ``1 + threshold``.

    Returns ``(rows, bounds)`` for :meth:`Discretization.with_rows` and
    :meth:`Discretization.with_bounds` (second- and first-order limits), or None if no
    dense point is over.
    """
    _, found = _examine(disc, a, b, None, True, dense_u)
    k, u, _, rows, a_d, b_d, _ = found
    over = (rows.ratios(a_d, b_d) > 1 + threshold).any(axis=1)
    if not over.any():
        return None
    rows = rows.take(over)
    k, u = k[over], u[over]
    inv2ds = 0.5 / disc.grid.ds[k]
    first = rows.orders == FIRST_ORDER
    second = rows.columns(~first)
    P, Q = pairs(second, 1 - u, inv2ds)
    new_rows = (k, P, Q, second.lo, second.hi)
    new_bounds = None
    if first.any():
        fo = rows.columns(first)
        Pb, Qb = pairs(fo, 1 - u, inv2ds)  # B = 0: P = (1 - u) A, Q = u A
        rep = lambda x: x.T.ravel()  # noqa: E731 - one row per (column, point)
        new_bounds = (np.tile(k, fo.n_rows), rep(Pb), rep(Qb), rep(fo.hi))
    return new_rows, new_bounds


__all__ = ["Certificate", "DENSE_TOL", "DENSE_U", "GRID_TOL", "N_DENSE", "check", "dense_rows",
           "dense_samples", "hull_checks"]
