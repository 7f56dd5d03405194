"""Third-order limits (jerk, torque rate) by a sequence of convex restrictions: ``"sequential"``.

The profile is a :class:`~toptour.topp.smooth.SmoothProfile` (continuous ``b = sddot``, exact
constant-jerk start from rest and stop); its node values ``x = (a_0..a_N, b_0..b_N)`` are the
variables. At every evaluation point (each interval's ends and midpoint to begin with)
``a``, ``b`` and ``c = db/ds`` are linear in ``x``, so every first- and second-order limit is a
linear row, and the traversal time, ``T = sum 3 ds / sqrt(a)`` on the start and stop intervals
and ``ds / (sqrt(a_k) + sqrt(a_m)) + ds / (sqrt(a_m) + sqrt(a_{k+1}))`` on the halves of the
others (``a_m`` the interval's midpoint value), is convex: without third-order limits this is
one second-order cone program, solved once (status ``"optimal"``).

A third-order row reads ``sqrt(V x) (W x + w) <= hi`` (and ``>= lo``, ``lo < 0 < hi``;
:mod:`toptour.constraints.third_order`), i.e. ``W x + w <= hi / sqrt(V x)``, an affine function
below a convex one: not a convex set. Its tangent at any ``v^ > 0``,
``hi v^^(-1/2) (3/2 - V x / (2 v^))``, lies below ``hi / sqrt(V x)``, so replacing the right
side by the tangent gives a *convex restriction* (a linear row): every point that satisfies it
satisfies the true limit. The method (the convex-concave procedure):

0. solve the program without third-order rows (the continuous-acceleration optimum, ``T0``);
   scale it in time (``a, b`` by ``1 / kappa^2``) by the smallest ``kappa`` that brings every
   third-order limit within bounds on a dense resampling: a feasible reference;
1. linearize every third-order row at the reference (anchors below), solve the restricted
   program; the reference itself satisfies the restriction, so T never increases;
2. check the new profile in the original units on a dense resampling (16 points per interval,
   every limit, jerk and torque rate from their exact formulas); a point over a limit by more
   than 1e-4 becomes an evaluation point and the step is solved again;
3. the checked profile is the new reference; stop when a step improves T by less than
   ``rtol`` (converged) or after ``max_iter`` steps (not converged, still certified).

Every reference is certified, so the result is ``"feasible"`` in either case; ``message``,
``extra["converged"]`` and ``extra["history"]`` (T per step) say how it ended. It is a local
method: a stationary point of the discretized program, not a proven optimum.

Anchors (option ``anchor``): ``"reference"`` (default) takes ``v^ = V x_ref`` (exact at the
reference; ``a`` can then grow at most 3x per step where the row holds), ``"active"`` the
``v^ >= V x_ref`` at which the row would be active at the reference's ``W x_ref + w`` (as
copp-py's TOPP3), capped at ``cap`` times ``V x_ref``: slack rows let ``a`` grow faster, but
leave less room where the row is slack. Measured in ``validation/executable.py`` (Panda with
Franka's limits, UR5 with a jerk limit, random orders): the same T within 2e-5, and
``"reference"`` needs as few or fewer solves, so it is the default.

Needs: a path with continuous ``q''`` (``path="cubic"``) when third-order limits are given,
rest at both ends, no prescribed interior speeds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import clarabel
import numpy as np

from .._util import lazy_module
from .._validate import as_choice, as_int, as_positive_float
from ..constraints.base import FIRST_ORDER
from ..constraints.third_order import q2_jump, third_order_rows
from ..errors import ProblemError
from .certify import DENSE_TOL, GRID_TOL, N_DENSE, Certificate
from .discretization import bare_discretization
from .grid import Grid, make_grid
from .registry import InnerSolver, register
from .result import SolverStats, Status
from .scaling import typical_a
from .smooth import END, QUAD, START, SmoothParameterization, SmoothProfile, dense_ratios

sp = lazy_module("scipy.sparse")

#: a dense point over a limit by more than this becomes an evaluation point
MEND_TOL = 1e-4
#: rounds of added evaluation points per step
MAX_MEND = 4


@dataclass(frozen=True)
class SequentialOptions:
    """Options of the sequential method.

    Attributes
    ----------
    max_iter : int
        Most restricted programs solved after the start (each one certified).
    rtol : float
        Converged when one step lowers T by less than ``rtol`` (relative).
    anchor : {"active", "reference"}
        Where each third-order row is linearized (module docstring).
    cap : float
        The largest anchor, as a multiple of the reference's ``a`` (``"active"`` only).
    n_eval : int
        Evaluation points per interval to begin with (ends included; 3 = ends and midpoint).
    end_refine : int
        The first and last grid intervals are split ``end_refine`` times geometrically
        (halving towards the rest end), so the constant-jerk start and stop last
        ``ds / 2^end_refine``: over a whole interval they would cost ``O(sqrt(ds))`` of T
        where no jerk limit asks for them (measured on the Panda, N = 200: 4.1% over the
        piecewise-constant optimum with 0 halvings). 0 keeps the grid as it is.
    tol : float, optional
        Clarabel's tolerances (default Clarabel's 1e-8).
    """

    max_iter: int = 40
    rtol: float = 1e-4
    anchor: str = "reference"
    cap: float = 8.0
    n_eval: int = 3
    end_refine: int = 6
    tol: float | None = None

    def __post_init__(self):
        as_int("max_iter", self.max_iter, minimum=0)
        as_positive_float("rtol", self.rtol)
        as_choice("anchor", self.anchor, ("active", "reference"))
        if as_positive_float("cap", self.cap) < 1:
            raise ProblemError(f"cap: must be >= 1, got {self.cap}")
        as_int("n_eval", self.n_eval, minimum=2, maximum=33)
        as_int("end_refine", self.end_refine, minimum=0, maximum=20)
        if self.tol is not None:
            as_positive_float("tol", self.tol)


def refined_grid(grid, levels: int):
    """``grid`` with its first and last intervals split at ``ds 2^-j`` (j = 1..levels) from
    the path's ends."""
    if levels == 0:
        return grid
    s, seg, ki = grid.s, grid.segment, grid.knot_index
    frac = 2.0 ** -np.arange(levels, 0, -1)  # 2^-L .. 1/2
    head = s[0] + (s[1] - s[0]) * frac
    tail = (s[-1] - (s[-1] - s[-2]) * frac)[::-1]
    new_s = np.concatenate([[s[0]], head, s[1:-1], tail, [s[-1]]])
    new_seg = np.concatenate([np.full(levels, seg[0]), seg, np.full(levels, seg[-1])])
    new_ki = ki + levels
    new_ki[0] = 0
    new_ki[-1] = new_s.size - 1
    return Grid(s=new_s, segment=new_seg, knot_index=new_ki)


def interval_kinds(N: int) -> np.ndarray:
    """Rest to rest: a constant-jerk start, quadratic-a intervals, a constant-jerk stop."""
    kind = np.full(N, QUAD)
    kind[0], kind[-1] = START, END
    return kind


def functionals(grid, kind, k, u):
    """Each point's ``a``, ``b`` and third-order terms as linear functions of three variables.

    ``x = (a_0..a_N, b_0..b_N)``; a point of interval ``k`` at ``u`` involves ``idx`` (E, 3):
    ``a = Fa . x[idx]``, ``b = Fb . x[idx]``; a third-order row with coefficients
    ``(A, B, C, D)`` is ``sqrt(V . x[idx]) * ((A GA + B GB + C GC) . x[idx] + D hD)``.
    """
    N1 = grid.n_intervals + 1
    k = np.asarray(k, dtype=int)
    u = np.asarray(u, dtype=float)
    ds = grid.ds[k]
    kd = kind[k]
    E = k.size
    z = np.zeros(E)
    quad, start = kd == QUAD, kd == START
    v = np.where(start, u, 1.0 - u)  # distance from the rest end (start / stop intervals)
    sgn = np.where(start, 1.0, -1.0)
    ia = np.where(start, k + 1, k)
    idx = np.column_stack([ia, N1 + k, N1 + k + 1])

    def pick(q_cols, p_cols):
        return np.where(quad[:, None], np.column_stack(q_cols), np.column_stack(p_cols))

    Fa = pick([np.ones(E), ds * (2 * u - u**2), ds * u**2], [v ** (4 / 3), z, z])
    Fb = pick([z, 1 - u, u], [sgn * (2 / 3) * np.cbrt(v) / ds, z, z])
    GA = pick([np.ones(E), ds * (2 * u - u**2), ds * u**2], [v**2, z, z])
    GB = pick([z, 1 - u, u], [sgn * (2 / 3) * v / ds, z, z])
    GC = pick([z, -1 / ds, 1 / ds], [(2 / 9) / ds**2, z, z])
    hD = np.where(quad, 1.0, v ** (2 / 3))
    V = pick([np.ones(E), ds * (2 * u - u**2), ds * u**2], [np.ones(E), z, z])
    return idx, Fa, Fb, GA, GB, GC, hD, V


class _Program:
    """COO assembly of one cone program: zero-cone rows, then nonnegative rows, then SOCs."""

    def __init__(self, n_var):
        self.n_var = n_var
        self.parts = {"zero": [], "nonneg": [], "soc": []}

    def add(self, cone, cols, vals, rhs):
        """Rows ``vals . x[cols] + s = rhs`` (each (M, w) / (M,)), ``s`` in the cone."""
        self.parts[cone].append((np.asarray(cols), np.asarray(vals, float),
                                 np.asarray(rhs, float)))

    def build(self):
        R, C, Vv, b = [], [], [], []
        cones = []
        r0 = 0
        for cone in ("zero", "nonneg", "soc"):
            count = 0
            for cols, vals, rhs in self.parts[cone]:
                M = rhs.size
                cols = cols.reshape(M, -1)
                vals = vals.reshape(M, -1)
                rr = np.repeat(np.arange(r0, r0 + M), cols.shape[1])
                R.append(rr)
                C.append(cols.ravel())
                Vv.append(vals.ravel())
                b.append(rhs)
                r0 += M
                count += M
            if cone == "zero" and count:
                cones.append(clarabel.ZeroConeT(count))
            elif cone == "nonneg" and count:
                cones.append(clarabel.NonnegativeConeT(count))
            elif cone == "soc":
                cones += [clarabel.SecondOrderConeT(3)] * (count // 3)
        A = sp.csc_matrix((np.concatenate(Vv), (np.concatenate(R), np.concatenate(C))),
                          shape=(r0, self.n_var))
        return A, np.concatenate(b), cones


def _normalize(vals, rhs):
    w = np.maximum(np.abs(vals).max(axis=1), np.abs(rhs))
    w = np.where(w > 0, w, 1.0)
    return vals / w[:, None], rhs / w


class _Solver:
    """The restricted programs of one timing problem (grid, kinds, evaluation points)."""

    def __init__(self, timing, grid, options: SequentialOptions):
        self.timing = timing
        self.grid = grid
        self.options = options
        self.N = grid.n_intervals
        self.kind = interval_kinds(self.N)
        u = np.linspace(0.0, 1.0, options.n_eval)
        self.k = np.repeat(np.arange(self.N), u.size)
        self.u = np.tile(u, self.N)
        self.sigma = None
        self.n_solves = 0
        self.iterations = 0
        self._load_points()

    def add_points(self, k, u):
        key = set(zip(self.k.tolist(), np.round(self.u, 12).tolist(), strict=True))
        new = [(int(a), float(b)) for a, b in zip(k, u, strict=True)
               if (int(a), round(float(b), 12)) not in key]
        if not new:
            return False
        kk, uu = zip(*dict.fromkeys(new), strict=True)
        self.k = np.concatenate([self.k, kk])
        self.u = np.concatenate([self.u, uu])
        self._load_points()
        return True

    def _load_points(self):
        g = self.grid
        s = np.minimum(g.s[self.k] + g.ds[self.k] * self.u, g.s[self.k + 1])
        data = self.timing.path_data(s, g.segment[self.k])
        self.rows = self.timing.limits.rows(data)
        self.rows3 = third_order_rows(self.timing.limits.constraints, data)
        self.fun = functionals(g, self.kind, self.k, self.u)
        if self.sigma is None:
            self.sigma = typical_a(self.rows.columns(self.rows.orders != FIRST_ORDER)
                                   if self.rows.n_rows else self.rows)
            if self.rows.n_rows and (self.rows.orders == FIRST_ORDER).any():
                fo = self.rows.columns(self.rows.orders == FIRST_ORDER)
                with np.errstate(divide="ignore", invalid="ignore"):
                    mvc = np.where(fo.A > 0, fo.hi / fo.A, np.inf).min(axis=1)
                mvc = mvc[np.isfinite(mvc) & (mvc > 0)]
                if mvc.size:
                    self.sigma = min(self.sigma, float(np.median(mvc)))

    # -- one program ------------------------------------------------------------------------
    def solve(self, ref=None, anchors=None):
        """Solve the program (with third-order rows linearized at ``ref``, node values
        ``(a, b)`` in original units); returns (a, b) or None, and Clarabel's status."""
        N, N1 = self.N, self.N + 1
        sig = self.sigma
        kind = self.kind
        n_r = N - 1  # r_i <= sqrt(a_i) at interior nodes 1..N-1
        quad = np.flatnonzero(kind == QUAD)
        n_m = quad.size  # r_m <= sqrt(a_m) at the midpoints of quad intervals
        n_d = 2 * n_m + int((kind != QUAD).sum())
        o_r, o_m, o_d = 2 * N1, 2 * N1 + n_r, 2 * N1 + n_r + n_m
        prog = _Program(o_d + n_d)
        ds = self.grid.ds
        # fixed rest: a_0 = b_0 = a_N = b_N = 0
        fixed = np.array([0, N1, N, N1 + N])
        prog.add("zero", fixed[:, None], np.ones((4, 1)), np.zeros(4))
        # links between node values
        kq = quad
        prog.add("zero", np.column_stack([kq + 1, kq, N1 + kq, N1 + kq + 1]),
                 np.column_stack([np.ones(kq.size), -np.ones(kq.size), -ds[kq], -ds[kq]]) * sig,
                 np.zeros(kq.size))
        for kk in np.flatnonzero(kind == START):  # b_{k+1} = (2/3) a_{k+1} / ds
            prog.add("zero", np.array([[N1 + kk + 1, kk + 1]]),
                     np.array([[1.0, -2 / (3 * ds[kk])]]) * sig, np.zeros(1))
        for kk in np.flatnonzero(kind == END):  # b_k = -(2/3) a_k / ds
            prog.add("zero", np.array([[N1 + kk, kk]]),
                     np.array([[1.0, 2 / (3 * ds[kk])]]) * sig, np.zeros(1))
        idx, Fa, Fb, GA, GB, GC, hD, V = self.fun
        E = idx.shape[0]
        # a >= 0 at every evaluation point
        prog.add("nonneg", idx, -Fa * sig, np.zeros(E))
        # first- and second-order rows
        rows = self.rows
        if rows.n_rows:
            coef = (rows.A[:, :, None] * Fa[:, None, :] + rows.B[:, :, None] * Fb[:, None, :])
            coef = coef * sig
            cols = np.broadcast_to(idx[:, None, :], coef.shape)
            for sign, bound in ((1.0, rows.hi), (-1.0, rows.lo)):
                ok = np.isfinite(bound)
                if ok.any():
                    vals, rhs = _normalize(sign * coef[ok], sign * bound[ok])
                    prog.add("nonneg", cols[ok], vals, rhs)
        # third-order rows, linearized at the reference
        r3 = self.rows3
        if ref is not None and r3.n_rows:
            W = (r3.A[:, :, None] * GA[:, None, :] + r3.B[:, :, None] * GB[:, None, :]
                 + r3.C[:, :, None] * GC[:, None, :])  # (E, R3, 3), original units
            w0 = r3.D * hD[:, None]
            xr = np.concatenate(ref)
            v0 = np.einsum("ej,ej->e", V, xr[idx])
            v0 = np.maximum(v0, 1e-12 * max(float(np.max(ref[0])), 1e-300))[:, None]
            L0 = np.einsum("erj,ej->er", W, xr[idx]) + w0
            cols = np.broadcast_to(idx[:, None, :], W.shape)
            for bound, sign in ((r3.hi, 1.0), (r3.lo, -1.0)):
                ok = np.isfinite(bound)
                if not ok.any():
                    continue
                vh = self._anchor(v0, L0, bound, sign)
                # sign * (W x + w0) <= sign * bound * vh^-1/2 (3/2 - V x / (2 vh))
                lin = sign * W + (sign * bound * vh ** -1.5 / 2)[:, :, None] * V[:, None, :]
                rhs = sign * (1.5 * bound * vh ** -0.5 - w0)
                vals, rhs = _normalize(lin[ok] * sig, rhs[ok])
                prog.add("nonneg", cols[ok], vals, rhs)
        # objective cones (scaled units): r^2 <= a (nodes, midpoints), d * (r + r') >= 1
        inode = np.arange(1, N)
        self._soc_sqrt(prog, inode[:, None], np.ones((n_r, 1)), o_r + inode - 1)
        if n_m:
            fm = functionals(self.grid, kind, quad, np.full(n_m, 0.5))
            self._soc_sqrt(prog, fm[0], fm[1], o_m + np.arange(n_m))
        # halves of the quad intervals: d (r_k + r_m) >= 1 and d (r_m + r_{k+1}) >= 1, cost
        # ds each; start and stop intervals: d r >= 1 (r at their moving end), cost 3 ds
        i = np.arange(n_m)
        rl, rr, rm = o_r + quad - 1, o_r + quad, o_m + i
        ends = np.flatnonzero(kind != QUAD)
        node = np.where(kind[ends] == START, ends + 1, ends)
        r_a = np.concatenate([rl, rm, o_r + node - 1])
        r_b = np.concatenate([rm, rr, o_r + node - 1])
        w_b = np.concatenate([np.ones(2 * n_m), np.zeros(ends.size)])
        dv = o_d + np.arange(r_a.size)
        self._soc_inv(prog, np.column_stack([r_a, r_b, dv]), w_b)
        cost = np.zeros(prog.n_var)
        cost[dv] = np.concatenate([ds[quad], ds[quad], 3 * ds[ends]])
        A, b, cones = prog.build()
        st = clarabel.DefaultSettings()
        st.verbose = False
        if self.options.tol is not None:
            st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = self.options.tol
        P = sp.csc_matrix((prog.n_var, prog.n_var))
        sol = clarabel.DefaultSolver(P, cost, A, b, cones, st).solve()
        self.n_solves += 1
        self.iterations += int(sol.iterations)
        raw = str(sol.status).split(".")[-1]
        if raw not in ("Solved", "AlmostSolved"):
            return None, raw
        x = np.asarray(sol.x)
        a = np.maximum(x[:N1] * sig, 0.0)
        bb = x[N1:2 * N1] * sig
        a[[0, N]] = 0.0
        bb[[0, N]] = 0.0
        return (a, bb), raw

    def _anchor(self, v0, L0, bound, sign):
        """The tangent point of each third-order row side, (E, R3)."""
        v0 = np.broadcast_to(v0, L0.shape)
        if self.options.anchor == "reference":
            return v0
        cap = self.options.cap * v0
        with np.errstate(divide="ignore", invalid="ignore"):
            act = np.where(sign * L0 > 0, (bound / L0) ** 2, np.inf)
        return np.clip(np.nan_to_num(act, nan=np.inf, posinf=np.inf), v0, cap)

    def _soc_sqrt(self, prog, idx, fa, rvar):
        """r^2 <= a with a = fa . x[idx] (scaled units): s = (a + 1, a - 1, 2 r)."""
        M = idx.shape[0]
        rows = [(idx, -fa, np.ones(M)), (idx, -fa, -np.ones(M)),
                (np.asarray(rvar)[:, None], np.full((M, 1), -2.0), np.zeros(M))]
        self._interleave(prog, rows)

    def _soc_inv(self, prog, cols, w_b):
        """``d (r_a + w_b r_b) >= 1`` per row of ``cols = (r_a, r_b, d)``:
        s = (w + d, w - d, 2) with ``w = r_a + w_b r_b``."""
        M = cols.shape[0]
        one = np.ones(M)
        rows = [(cols, np.column_stack([-one, -w_b, -one]), np.zeros(M)),
                (cols, np.column_stack([-one, -w_b, one]), np.zeros(M)),
                (cols, np.zeros((M, 3)), np.full(M, 2.0))]
        self._interleave(prog, rows)

    @staticmethod
    def _interleave(prog, rows):
        """Three row blocks (M rows each) as M cones of dimension 3, in cone order."""
        M = rows[0][2].size
        width = max(r[0].shape[1] for r in rows)
        cols = np.zeros((M, 3, width), dtype=int)
        vals = np.zeros((M, 3, width))
        rhs = np.zeros((M, 3))
        for j, (c, v, r) in enumerate(rows):
            cols[:, j, :c.shape[1]] = c
            vals[:, j, :v.shape[1]] = v
            rhs[:, j] = r
        prog.add("soc", cols.reshape(3 * M, width), vals.reshape(3 * M, width),
                 rhs.ravel())

    # -- checks -----------------------------------------------------------------------------
    def profile(self, x) -> SmoothProfile:
        return SmoothProfile(self.grid, x[0], x[1], self.kind)

    def check(self, x, third: bool = True):
        """(per-family ratios, worst at eval points, worst dense, dense over-points, s of the
        worst dense point); ``third=False`` leaves the third-order limits out."""
        prof = self.profile(x)
        ratios, worst, (k, u) = dense_ratios(self.timing, prof, N_DENSE, third=third)
        ev = _EvalProfile(prof, self.k, self.u)
        _, worst_ev, _ = dense_ratios(self.timing, ev, 0, third=third)
        over = worst > 1 + MEND_TOL
        i = int(np.argmax(worst))
        s_w = float(self.grid.s[k[i]] + self.grid.ds[k[i]] * u[i])
        return ratios, float(worst_ev.max()), float(worst.max()), (k[over], u[over]), s_w

    def solve_checked(self, ref=None):
        """Solve, adding evaluation points where the dense check fails; (x, check) or None."""
        third = ref is not None
        for _ in range(MAX_MEND + 1):
            x, raw = self.solve(ref)
            if x is None:
                return None, raw
            chk = self.check(x, third)
            if chk[2] <= 1 + MEND_TOL:
                return (x, chk), raw
            if not self.add_points(*chk[3]):
                return (x, chk), raw
        return (x, chk), raw


class _EvalProfile:
    """The profile at the evaluation points only (for :func:`dense_ratios`)."""

    def __init__(self, prof, k, u):
        self.prof, self.k, self.u = prof, k, u
        self.a = prof.a

    def dense(self, _n):
        g = self.prof.grid
        s = np.minimum(g.s[self.k] + g.ds[self.k] * self.u, g.s[self.k + 1])
        a, b, j = self.prof.at(self.k, self.u)
        return self.k, self.u, s, g.segment[self.k], a, b, j


def _kappa(timing, prof: SmoothProfile) -> float:
    """The smallest time scale >= 1 (found by bisection on a monotone bound) that brings every
    third-order limit within 0.999 of its bound on the dense resampling."""
    k, u, s, seg, a, b, j = prof.dense(N_DENSE)
    rows3 = third_order_rows(timing.limits.constraints, timing.path_data(s, seg))
    r = np.sqrt(np.maximum(a, 0.0))[:, None]
    X = np.abs(r * (rows3.A * a[:, None] + rows3.B * b[:, None]) + rows3.C * j[:, None])
    Y = np.abs(r * rows3.D)
    lim = np.minimum(rows3.hi, -rows3.lo)

    def use(kap):
        return float(np.max((X / kap**3 + Y / kap) / lim))

    lo, hi = 1.0, 1.0
    if use(1.0) <= 0.999:
        return 1.0
    while use(hi) > 0.999:
        hi *= 2.0
        if hi > 1e8:
            return np.inf
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if use(mid) > 0.999 else (lo, mid)
    return hi


def _certificate(chk, grid_tol=GRID_TOL, dense_tol=DENSE_TOL) -> Certificate:
    ratios, w_ev, w_dense, _, s_w = chk
    fam = max((f for f in ratios if f != "worst"), key=lambda f: ratios[f], default="")
    ok = w_ev <= 1 + grid_tol and w_dense <= 1 + dense_tol
    return Certificate(ok=bool(ok), worst_grid=w_ev, worst_dense=w_dense, worst_name=fam,
                       worst_s=s_w, grid_tol=grid_tol, dense_tol=dense_tol,
                       dense_points=N_DENSE)


def solve_sequential(timing, n_grid: int, scheme: str, options: SequentialOptions):
    """The sequential method (module docstring) on one timing problem.

    Returns
    -------
    SmoothParameterization
        Certified: "optimal" without third-order limits (one convex program), "feasible"
        with them (``extra["converged"]``, ``extra["history"]``, ``extra["T0"]``: the
        continuous-acceleration optimum without the third-order limits, ``extra["kappa"]``),
        "infeasible" when even that program is, "inaccurate" if a profile fails its check.
    """
    t0 = time.perf_counter()
    if any(v != 0 for v in timing.boundary_speed):
        raise ProblemError(f"boundary_speed: method 'sequential' starts and ends at rest, got "
                           f"{list(timing.boundary_speed)} m/s")
    third = bool(timing.limits.of_order(3))
    if third:
        jump = q2_jump(timing.path)
        if jump > 1e-9:
            raise ProblemError(
                "path: third-order limits (jerk, torque rate) need a path with continuous q'' "
                f"(path='cubic'); this path's q'' jumps at its knots (by {jump:.3g} of its "
                "largest |q''|), so the joint accelerations would jump there")
    grid = refined_grid(make_grid(timing.path.knots, n_grid), options.end_refine)
    disc = bare_discretization(timing, grid, scheme)
    if grid.n_intervals < 3:
        raise ProblemError(f"n_grid: method 'sequential' needs at least 3 intervals, got "
                           f"{grid.n_intervals}")

    def result(status, message, x=None, chk=None, extra=None):
        stats = SolverStats(solver="clarabel", iterations=solver.iterations,
                            total_time=time.perf_counter() - t0,
                            solve_time=time.perf_counter() - t0,
                            extra={"solves": solver.n_solves,
                                   "evaluation_points": int(solver.k.size)})
        if x is None:
            return SmoothParameterization(
                status=status, duration=float("inf"), s=grid.s, a=None, b=None, t=None,
                method="sequential", scheme=scheme, message=message, stats=stats,
                discretization=disc, extra=extra or {})
        prof = solver.profile(x)
        cert = _certificate(chk)
        T = prof.duration
        if not np.isfinite(T):
            return result(Status.SOLVER_ERROR, f"{message}; the profile stops inside the path")
        if not cert.ok:
            status = Status.INACCURATE
            message = f"{message}; not certified: {cert.describe()}"
        return SmoothParameterization(
            status=status, duration=T, s=grid.s, a=prof.a, b=prof.b, t=prof.t,
            method="sequential", scheme=scheme, message=message, stats=stats,
            discretization=disc, certificate=cert, extra=extra or {}, profile=prof)

    solver = _Solver(timing, grid, options)
    if disc.infeasible:
        return result(Status.INFEASIBLE, disc.infeasible)
    first, raw = solver.solve_checked(None)
    if first is None:
        status = Status.INFEASIBLE if "Infeasible" in raw else Status.SOLVER_ERROR
        return result(status, f"{status.value}: no continuous-acceleration motion along this "
                              f"path within the limits (Clarabel: {raw})")
    x, chk = first
    T0 = solver.profile(x).duration
    if not third:
        return result(Status.OPTIMAL, "optimal", x, chk, {"T0": T0})
    kap = _kappa(timing, solver.profile(x))
    if not np.isfinite(kap):
        return result(Status.INFEASIBLE, "infeasible: no time scaling of the continuous-"
                      "acceleration optimum meets the third-order limits", extra={"T0": T0})
    x = (x[0] / kap**2, x[1] / kap**2)
    chk = solver.check(x)
    history = [solver.profile(x).duration]
    converged = False
    steps = 0
    for steps in range(1, options.max_iter + 1):  # noqa: B007 - steps is reported
        got, raw = solver.solve_checked(x)
        if got is None:
            break
        x_new, chk_new = got
        if chk_new[2] > 1 + MEND_TOL:
            break  # could not be mended: keep the certified reference
        T_new = solver.profile(x_new).duration
        if not T_new < history[-1]:
            converged = True
            break
        improvement = (history[-1] - T_new) / history[-1]
        x, chk = x_new, chk_new
        history.append(T_new)
        if improvement < options.rtol:
            converged = True
            break
    T = history[-1]
    how = "converged" if converged else "not converged"
    message = (f"feasible: {how} after {steps} sequential steps (T {history[0]:.6g} s at the "
               f"time-scaled start, {T:.6g} s; {T0:.6g} s without the third-order limits)")
    extra = {"converged": converged, "history": history, "T0": T0, "kappa": kap,
             "steps": steps, "anchor": options.anchor}
    return result(Status.FEASIBLE, message, x, chk, extra)


ENTRY = register(InnerSolver(
    name="sequential", options=SequentialOptions, schemes=("hull",), default_scheme="hull",
    exact=False, optimal=True, duals=False, knot_speeds=False, third_order=True,
    solve_timing=solve_sequential,
    description="continuous path acceleration; jerk and torque-rate limits by a sequence of "
                "convex restrictions (convex-concave procedure), each step certified"))
