"""A time parameterization with continuous path acceleration: what a jerk limit needs.

The second-order programs keep ``b = sddot`` constant on each grid interval, so joint
accelerations jump at every grid point and jerk is unbounded there. Here ``b`` is continuous:

- **interior intervals** (``QUAD``): ``b`` linear in s between its node values ``b_k``,
  ``b_{k+1}``, so ``a = sdot^2`` is quadratic, ``a(u) = a_k + 2 ds b_k u +
  ds (b_{k+1} - b_k) u^2`` (``u = (s - s_k) / ds`` in [0, 1]), and ``c = db/ds`` is constant;
- **a start from rest** (``START``, ``a_k = b_k = 0``): constant path jerk ``sdddot``,
  ``s - s_k = ds (tau / dt_k)^3``, i.e. ``a(u) = a_{k+1} u^(4/3)``,
  ``b(u) = (2/3) (a_{k+1} / ds) u^(1/3)``, ``sdddot = (2/9) a_{k+1}^(3/2) / ds^2``, lasting
  ``dt_k = 3 ds / sqrt(a_{k+1})``. (A quadratic ``a`` from ``a = b = 0`` would take infinite
  time: ``a ~ s^2`` gives ``s(t) ~ exp(t)``.)
- **a stop** (``END``): the mirror image, ``a(u) = a_k (1 - u)^(4/3)``.

So ``qdd = q' b + q'' a`` is continuous wherever the path's ``q''`` is (a C2 path), and
``qddd = q''' sdot^3 + 3 q'' sdot b + q' sdddot`` is bounded. The node values ``(a, b)`` are
linear in each other on every interval (``a_{k+1} - a_k = ds (b_k + b_{k+1})`` inside,
``b_{k+1} = (2/3) a_{k+1} / ds`` after a start), which is how
:mod:`toptour.topp.sequential` optimises them.

Time: ``t(s)`` integrates ``1 / sqrt(a)`` by 16-point Gauss-Legendre on each interior interval
(``a`` is a positive quadratic there) and in closed form on the start and stop intervals;
sampling at given times inverts it by Newton's method.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .result import Parameterization, Trajectory, position_use

QUAD, START, END = 0, 1, 2
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X = 0.5 * (_GL_X + 1.0)  # nodes on [0, 1]
_GL_W = 0.5 * _GL_W


@dataclass(frozen=True, eq=False)
class SmoothProfile:
    """Node values of a C1 ``a(s)`` (continuous ``b``) on a grid; see the module docstring.

    Attributes
    ----------
    grid : Grid
    a : array (N + 1,)
        ``sdot^2`` at the grid points (1/s^2).
    b : array (N + 1,)
        ``sddot`` at the grid points (1/s^2), continuous in s.
    kind : int array (N,)
        ``QUAD``, ``START`` or ``END`` per interval.
    """

    grid: object
    a: np.ndarray
    b: np.ndarray
    kind: np.ndarray

    def at(self, k, u):
        """``a``, ``b`` and ``sdddot`` (1/s^3) at ``u`` in [0, 1] of intervals ``k``, each (K,)."""
        k = np.asarray(k, dtype=int)
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        ds = self.grid.ds[k]
        a0, a1, b0, b1 = self.a[k], self.a[k + 1], self.b[k], self.b[k + 1]
        kind = self.kind[k]
        aq = a0 + 2 * ds * b0 * u + ds * (b1 - b0) * u**2
        bq = b0 + (b1 - b0) * u
        jq = (b1 - b0) / ds * np.sqrt(np.maximum(aq, 0.0))
        v = np.where(kind == START, u, 1.0 - u)
        peak = np.where(kind == START, a1, a0)  # a at the moving end
        ap = peak * v ** (4.0 / 3.0)
        bp = (2.0 / 3.0) * peak / ds * np.cbrt(v) * np.where(kind == START, 1.0, -1.0)
        jp = (2.0 / 9.0) * peak**1.5 / ds**2
        quad = kind == QUAD
        return np.where(quad, aq, ap), np.where(quad, bq, bp), np.where(quad, jq, jp)

    def _quad_time(self, k, u):
        """Time (s) from ``s_k`` to ``u`` of QUAD intervals ``k`` (Gauss-Legendre)."""
        k = np.asarray(k, dtype=int)
        u = np.asarray(u, dtype=float)
        w = u[:, None] * _GL_X[None, :]
        ds = self.grid.ds[k][:, None]
        a0, b0, b1 = self.a[k][:, None], self.b[k][:, None], self.b[k + 1][:, None]
        aw = a0 + 2 * ds * b0 * w + ds * (b1 - b0) * w**2
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(aw > 0, 1.0 / np.sqrt(np.where(aw > 0, aw, 1.0)), np.inf)
        return ds[:, 0] * u * (f @ _GL_W)

    @cached_property
    def durations(self) -> np.ndarray:
        """Time (s) spent on each interval, (N,); ``inf`` where ``a`` is not positive."""
        N = self.grid.n_intervals
        k = np.arange(N)
        ds = self.grid.ds
        peak = np.where(self.kind == START, self.a[1:], self.a[:-1])
        with np.errstate(divide="ignore"):
            ends = np.where(peak > 0, 3 * ds / np.sqrt(np.maximum(peak, 1e-300)), np.inf)
        quad = self.kind == QUAD
        out = ends.copy()
        if quad.any():
            out[quad] = self._quad_time(k[quad], np.ones(int(quad.sum())))
        return out

    @cached_property
    def t(self) -> np.ndarray:
        """Time (s) at the grid points, (N + 1,), from 0."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def locate(self, times):
        """Interval ``k`` and ``u`` of each time (s) in [0, T]."""
        times = np.asarray(times, dtype=float)
        N = self.grid.n_intervals
        k = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, N - 1)
        tau = np.clip(times - self.t[k], 0.0, None)
        dt = self.durations[k]
        frac = np.clip(tau / dt, 0.0, 1.0)
        kind = self.kind[k]
        u = np.where(kind == START, frac**3, 1.0 - (1.0 - frac) ** 3)
        quad = kind == QUAD
        if quad.any():
            kq, tq, uq = k[quad], tau[quad], frac[quad].copy()
            ds = self.grid.ds[kq]
            for _ in range(30):  # Newton on t(u) = tau, t' = ds / sqrt(a(u))
                a, _, _ = self.at(kq, uq)
                step = (self._quad_time(kq, uq) - tq) * np.sqrt(np.maximum(a, 1e-300)) / ds
                uq = np.clip(uq - step, 0.0, 1.0)
                if np.max(np.abs(step)) < 1e-14:
                    break
            u[quad] = uq
        return k, u

    def dense(self, n_dense: int = 16):
        """Every interval resampled at ``n_dense`` points (ends included):
        (k, u, s, segment, a, b, sdddot), each (N * n_dense,)."""
        N = self.grid.n_intervals
        uu = np.linspace(0.0, 1.0, max(int(n_dense), 2))
        k = np.repeat(np.arange(N), uu.size)
        u = np.tile(uu, N)
        s = np.minimum(self.grid.s[k] + self.grid.ds[k] * u, self.grid.s[k + 1])
        a, b, j = self.at(k, u)
        return k, u, s, self.grid.segment[k], a, b, j


def trajectory_at(timing, s, seg, sdot, sddot, sdddot, times) -> Trajectory:
    """Joint trajectory from the path at ``s`` (on ``seg``) and the path speed and its time
    derivatives there; the torque rate by a central difference in time of inverse dynamics."""
    from ..constraints.third_order import path_derivatives

    q, dq, ddq, dddq = path_derivatives(timing.path, s, seg)
    sd = sdot[:, None]
    qd = dq * sd
    qdd = dq * sddot[:, None] + ddq * sd**2
    qddd = dq * sdddot[:, None] + 3 * ddq * sd * sddot[:, None] + dddq * sd**3
    robot = timing.robot
    tau = robot.inverse_dynamics(q, qd, qdd)
    h = 1e-6  # s: d tau / dt = d/dh ID(q + h qd, qd + h qdd, qdd + h qddd)
    up = robot.inverse_dynamics(q + h * qd, qd + h * qdd, qdd + h * qddd)
    dn = robot.inverse_dynamics(q - h * qd, qd - h * qdd, qdd - h * qddd)
    speed = np.linalg.norm(robot.tool_velocity(q, qd), axis=1)
    return Trajectory(t=np.asarray(times, float), s=s, q=q, qd=qd, qdd=qdd, tau=tau,
                      tool_speed=speed, qddd=qddd, tau_rate=(up - dn) / (2 * h))


@dataclass(frozen=True, eq=False)
class SmoothParameterization(Parameterization):
    """A :class:`~toptour.topp.Parameterization` whose profile is a :class:`SmoothProfile`.

    ``a`` and ``b`` hold the node values (both (N + 1,); ``b`` is continuous, not per
    interval); ``sample()``, ``tau`` and ``limit_ratios()`` follow the smooth profile, and
    trajectories carry the joint jerk ``qddd`` and the torque rate ``tau_rate``.
    """

    profile: object = field(default=None, repr=False)

    @cached_property
    def tau(self) -> np.ndarray:
        """Joint torques (N·m) at the grid points, shape (N + 1, n) (continuous in s)."""
        self._require()
        grid = self.discretization.grid
        seg = np.append(grid.segment, grid.segment[-1])
        m, c, g = self.timing.path_data(self.s, seg).dynamics
        return m * self.b[:, None] + c * self.a[:, None] + g

    def sample_at(self, times) -> Trajectory:
        self._require()
        times = np.asarray(times, dtype=float)
        prof = self.profile
        k, u = prof.locate(times)
        a, b, j = prof.at(k, u)
        grid = prof.grid
        s = np.clip(np.minimum(grid.s[k] + grid.ds[k] * u, grid.s[k + 1]), 0.0, 1.0)
        return trajectory_at(self.timing, s, grid.segment[k], np.sqrt(np.maximum(a, 0.0)), b, j,
                             times)

    def limit_ratios(self, n_dense: int = 16) -> dict[str, float]:
        """Worst use of every limit family on a dense resampling of the smooth profile
        (``n_dense`` points per interval), third-order limits and joint positions included."""
        self._require()
        return dense_ratios(self.timing, self.profile, n_dense)[0]


def dense_ratios(timing, profile: SmoothProfile, n_dense: int = 16, third: bool = True):
    """Per-family worst use on the dense resampling, and the per-point worst use (for mending).

    Returns ``(ratios, point_worst, points)``: ``ratios`` as ``limit_ratios()`` (with
    ``"worst"``), ``point_worst`` (K,) the largest use of any limit at each dense point
    (``inf`` where ``a < 0``), ``points`` the (k, u) of those points. ``third=False`` leaves the
    third-order limits out of ``point_worst`` (they are still reported).
    """
    from ..constraints.third_order import third_order_rows

    k, u, s, seg, a, b, j = profile.dense(n_dense)
    data = timing.path_data(s, seg)
    rows = timing.limits.rows(data)
    parts = {}
    worst = np.zeros(s.size)
    if rows.n_rows:
        r = rows.ratios(a, b)
        worst = np.maximum(worst, r.max(axis=1))
        for fam in dict.fromkeys(rows.families):
            cols = [i for i, f in enumerate(rows.families) if f == fam]
            parts[fam] = float(r[:, cols].max())
    rows3 = third_order_rows(timing.limits.constraints, data)
    if rows3.n_rows:
        r3 = rows3.ratios(a, b, j)
        if third:
            worst = np.maximum(worst, r3.max(axis=1))
        for fam in dict.fromkeys(rows3.families):
            cols = [i for i, f in enumerate(rows3.families) if f == fam]
            parts[fam] = float(r3[:, cols].max())
    pos = position_use(timing, data.q)
    if pos is not None:
        parts["position"] = float(pos.max())
    neg = a < -1e-12 * max(float(np.abs(profile.a).max()), 1e-300)
    worst = np.where(neg, np.inf, worst)
    ratios = dict(parts)
    ratios["worst"] = max(parts.values()) if parts else 0.0
    return ratios, worst, (k, u)


__all__ = ["END", "QUAD", "START", "SmoothParameterization", "SmoothProfile", "dense_ratios",
           "trajectory_at"]
