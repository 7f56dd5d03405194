"""Why an inner problem is infeasible: name a prescribed speed the limits next to it rule out."""

from __future__ import annotations

import numpy as np


def explain_fixed(disc) -> str | None:
    """Name a prescribed speed that the limits next to it rule out, if there is one.

    A cheap, local and exact test, run after an infeasible solve: for each interval
    beside a prescribed ``a``, is there any ``a`` at the interval's other end (>= 0, or
    its own prescribed value) that satisfies every row of the interval? Infeasibility that
    only shows over several intervals is not named (returns None).
    """
    N = disc.n_intervals
    fixed = np.full(N + 1, np.nan)
    fixed[disc.fixed_index] = disc.fixed_value
    name = dict(zip(disc.fixed_index.tolist(), disc.fixed_names, strict=False))
    fin_lo = np.isfinite(disc.lo[0]) if disc.lo.size else np.zeros(0, bool)
    fin_hi = np.isfinite(disc.hi[0]) if disc.hi.size else np.zeros(0, bool)
    for g in disc.fixed_index.tolist():
        for k in (g - 1, g):
            if not 0 <= k < N:
                continue
            rows = disc.interval == k
            P = np.concatenate([disc.P[rows][:, fin_hi].ravel(),
                                -disc.P[rows][:, fin_lo].ravel(),
                                disc.bound_P[disc.bound_interval == k]])
            Q = np.concatenate([disc.Q[rows][:, fin_hi].ravel(),
                                -disc.Q[rows][:, fin_lo].ravel(),
                                disc.bound_Q[disc.bound_interval == k]])
            H = np.concatenate([disc.hi[rows][:, fin_hi].ravel(),
                                -disc.lo[rows][:, fin_lo].ravel(),
                                disc.bound_hi[disc.bound_interval == k]])
            # rows read P a_k + Q a_{k+1} <= H; one end is prescribed (a = fixed[g])
            if g == k:
                coef_fixed, coef_free, other = P, Q, k + 1
            else:
                coef_fixed, coef_free, other = Q, P, k
            rhs = H - coef_fixed * fixed[g]
            scale = np.maximum(np.abs(H), 1e-12)
            lo_x, hi_x = 0.0, np.inf
            if not np.isnan(fixed[other]):
                lo_x = hi_x = fixed[other]
            pos, neg = coef_free > 0, coef_free < 0
            zero = ~(pos | neg)
            if np.any(rhs[zero] < -1e-9 * scale[zero]):
                return _named(disc, name[g], g)
            if pos.any():
                hi_x = min(hi_x, float(np.min(rhs[pos] / coef_free[pos])))
            if neg.any():
                lo_x = max(lo_x, float(np.max(rhs[neg] / coef_free[neg])))
            if lo_x > hi_x * (1 + 1e-9) + 1e-12:
                return _named(disc, name[g], g)
    return None

def _static_violation(disc, g: int) -> str | None:
    """At a rest point: a limit already broken with the arm standing still (a = b = 0)."""
    grid = disc.grid
    for seg in sorted({int(grid.segment[min(g, grid.n_intervals - 1)]),
                       int(grid.segment[max(g - 1, 0)])}):
        rows = disc.timing.rows_at(grid.s[[g]], [seg])
        r = rows.ratios(np.zeros(1), np.zeros(1))[0]
        if r.size and r.max() > 1.0:
            j = int(np.argmax(r))
            return (f"{rows.names[j]} at rest (gravity alone) is {r[j]:.6g} times its limit "
                    f"at s = {grid.s[g]:.6g}")
    return None


def _named(disc, name: str, g: int) -> str:
    value = disc.fixed_value[list(disc.fixed_index).index(g)]
    speed = np.sqrt(value) * float(disc.timing.tool_speed_factor(disc.grid.s[[g]])[0])
    if value == 0:
        static = _static_violation(disc, g)
        if static:
            return (f"infeasible: the arm cannot stand still at {name} (a rest point): "
                    f"{static}")
    return (f"infeasible: {name} = {speed:.6g} m/s cannot be met: no motion on the "
            f"neighbouring grid interval respects the limits at that speed")


def explain_static(disc) -> str | None:
    """After an infeasible solve: the grid points where a limit is broken by the arm at rest
    (gravity alone: a = b = 0), which is the usual cause (a torque limit below the load)."""
    grid = disc.grid
    seg = np.append(grid.segment, grid.segment[-1])
    rows = disc.timing.rows_at(grid.s, seg)
    if rows.n_rows == 0:
        return None
    r = rows.ratios(np.zeros(grid.s.size), np.zeros(grid.s.size))
    bad = r.max(axis=1) > 1.0
    if not bad.any():
        return None
    e, j = np.unravel_index(int(np.argmax(r)), r.shape)
    return (f"infeasible: no motion along this path respects the limits; even standing still, "
            f"a limit is broken at {int(bad.sum())} of {grid.s.size} grid points (worst: "
            f"{rows.names[j]} is {r[e, j]:.4g} times its limit at s = {grid.s[e]:.4g}, the "
            f"load of gravity)")
