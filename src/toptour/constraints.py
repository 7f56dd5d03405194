"""Limits and their reduction to the canonical per-point form ``lo <= A a + B b <= hi``.

With ``a = sdot^2`` and ``b = sddot`` along a path q(s) (``qd = q' sdot``,
``qdd = q' b + q'' a``), every limit toptour knows is linear in (a, b) at a point:

================  =====================  ======  ===================  =================
family            A                      B       lo                   hi
================  =====================  ======  ===================  =================
torque (n rows)   c = M q'' + C(q,q') q'  m = M q'  tau_lo - g           tau_hi - g
velocity (n)      q'^2                   0       -inf                 qd_max^2
acceleration (n)  q''                    q'      qdd_lo               qdd_hi
tool speed (1)    |J(q) q'|^2            0       -inf                 v_max^2
================  =====================  ======  ===================  =================

``m, c, g`` come from the robot's inverse dynamics (:meth:`toptour.robots.Robot.path_dynamics`).
Every inner solver and every diagnostic reads these same arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import as_float_array, as_positive_float
from .errors import ProblemError

FAMILIES = ("torque", "velocity", "acceleration", "tool_speed")


def _bound_pair(name: str, value, n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Parse a limit: scalar or ``(n,)`` for symmetric ``[-v, v]``, ``(2, n)`` for [lower; upper].

    ``inf`` means no limit on that side.
    """
    if value is None:
        return None
    arr = as_float_array(name, value, allow_inf=True)
    if arr.ndim == 0 or arr.shape == (n,):
        v = np.broadcast_to(arr, (n,)).astype(float)
        bad = np.flatnonzero(v <= 0)
        if bad.size:
            j = int(bad[0])
            raise ProblemError(f"{name}[{j}]: a symmetric limit must be > 0, got {v[j]}")
        return -v, v.copy()
    if arr.shape == (2, n):
        lo, hi = arr[0].copy(), arr[1].copy()
        bad = np.flatnonzero(lo >= hi)
        if bad.size:
            j = int(bad[0])
            raise ProblemError(
                f"{name}[:, {j}]: lower limit {lo[j]} must be below upper limit {hi[j]}")
        return lo, hi
    raise ProblemError(
        f"{name}: expected a scalar, shape ({n},) or shape (2, {n}) (lower; upper), "
        f"got shape {arr.shape}")


@dataclass(frozen=True, eq=False)
class Limits:
    """Robot limits in SI units; ``None`` means not constrained.

    Attributes
    ----------
    torque : (lower (n,), upper (n,)) or None
        Joint torque bounds (N·m); asymmetric bounds allowed.
    velocity : array (n,) or None
        Joint speed bounds ``|qd_j| <= velocity[j]`` (rad/s).
    acceleration : (lower (n,), upper (n,)) or None
        Joint acceleration bounds (rad/s^2).
    tool_speed : float or None
        Bound on the tool's linear speed ``|J(q) qd|`` (m/s).
    """

    n_dof: int
    torque: tuple[np.ndarray, np.ndarray] | None = None
    velocity: np.ndarray | None = None
    acceleration: tuple[np.ndarray, np.ndarray] | None = None
    tool_speed: float | None = None

    @classmethod
    def create(cls, n_dof: int, torque=None, velocity=None, acceleration=None,
               tool_speed=None) -> Limits:
        """Build limits from user values.

        ``torque`` and ``acceleration``: a scalar or ``(n,)`` array for symmetric bounds, or a
        ``(2, n)`` array of [lower; upper]. ``velocity``: a scalar or ``(n,)`` array of positive
        speeds. ``tool_speed``: a positive scalar.
        """
        vel = _bound_pair("velocity_limit", velocity, n_dof)
        return cls(
            n_dof=n_dof,
            torque=_bound_pair("torque_limit", torque, n_dof),
            velocity=None if vel is None else vel[1],
            acceleration=_bound_pair("acceleration_limit", acceleration, n_dof),
            tool_speed=None if tool_speed is None else as_positive_float(
                "tool_speed_limit", tool_speed, allow_inf=True),
        )

    @property
    def needs_tool_jacobian(self) -> bool:
        return self.tool_speed is not None and np.isfinite(self.tool_speed)


@dataclass(frozen=True, eq=False)
class RowSet:
    """Canonical constraint rows at ``E`` evaluation points: ``lo <= A a + B b <= hi``.

    Attributes
    ----------
    A, B, lo, hi : arrays, shape (E, R)
        Coefficients of a = sdot^2 (units of the row per (1/s^2)), of b = sddot, and bounds.
        ``lo``/``hi`` may be ``-inf``/``inf`` (a one-sided row).
    offset : array, shape (E, R)
        What was moved into the bounds: the physical quantity is ``A a + B b + offset``
        (``g`` for torque rows, 0 otherwise).
    squared : bool array, shape (R,)
        Rows whose physical quantity is the square root of the row value (velocity, tool speed).
    names : tuple of str, length R
        ``"torque[0]"``, ``"velocity[1]"``, ``"tool_speed"``, ...
    families : tuple of str, length R
    """

    A: np.ndarray
    B: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    offset: np.ndarray
    squared: np.ndarray
    names: tuple[str, ...]
    families: tuple[str, ...]

    @property
    def n_rows(self) -> int:
        return len(self.names)

    def columns(self, mask) -> RowSet:
        """A subset of the limit columns (``mask`` over axis 1)."""
        mask = np.asarray(mask, dtype=bool)
        return RowSet(A=self.A[:, mask], B=self.B[:, mask], lo=self.lo[:, mask],
                      hi=self.hi[:, mask], offset=self.offset[:, mask],
                      squared=self.squared[mask],
                      names=tuple(n for n, m in zip(self.names, mask, strict=True) if m),
                      families=tuple(f for f, m in zip(self.families, mask, strict=True) if m))

    def take(self, index) -> RowSet:
        """The rows at a subset of the evaluation points (``index`` into axis 0)."""
        return RowSet(A=self.A[index], B=self.B[index], lo=self.lo[index], hi=self.hi[index],
                      offset=self.offset[index], squared=self.squared, names=self.names,
                      families=self.families)

    def ratios(self, a, b) -> np.ndarray:
        """Each row's use of its limit, shape (E, R): 1.0 is at the limit, > 1 violates it.

        For a two-sided row the ratio is taken against the bound on the side the value lies;
        for squared rows (speeds) it is the ratio of speeds, not of their squares.
        """
        a = np.asarray(a, dtype=float)[:, None]
        b = np.asarray(b, dtype=float)[:, None]
        value = self.A * a + self.B * b + self.offset
        hi = self.hi + self.offset
        lo = self.lo + self.offset
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(hi > 0, value / hi, np.where(value > hi, np.inf, 0.0))
            down = np.where(lo < 0, value / lo, np.where(value < lo, np.inf, 0.0))
        r = np.where(value >= 0, up, down)
        r = np.where(np.isnan(r), 0.0, r)
        return np.where(self.squared, np.sqrt(np.maximum(r, 0.0)), r)


def build_rows(limits: Limits, dq, ddq, m, c, g, tool_dq=None) -> RowSet:
    """Canonical rows from path derivatives and path-dynamics coefficients.

    Parameters
    ----------
    dq, ddq : arrays, shape (E, n)
        q'(s) and q''(s) at the evaluation points.
    m, c, g : arrays, shape (E, n)
        Path-dynamics coefficients (N·m), see :meth:`Robot.path_dynamics`.
    tool_dq : array, shape (E, d), optional
        ``J(q) q'`` (m per unit s); needed when ``limits.tool_speed`` is set.
    """
    E, n = dq.shape
    cols: list[tuple] = []  # (A, B, lo, hi, offset, squared, name, family) per row

    def add(family, j, A, B, lo, hi, offset, squared):
        if np.all(np.isinf(lo)) and np.all(np.isinf(hi)):
            return
        name = family if j is None else f"{family}[{j}]"
        cols.append((A, B, lo, hi, offset, squared, name, family))

    zeros = np.zeros(E)
    if limits.torque is not None:
        tlo, thi = limits.torque
        for j in range(n):
            add("torque", j, c[:, j], m[:, j], tlo[j] - g[:, j], thi[j] - g[:, j], g[:, j],
                False)
    if limits.velocity is not None:
        for j in range(n):
            add("velocity", j, dq[:, j] ** 2, zeros, -np.inf, limits.velocity[j] ** 2, zeros,
                True)
    if limits.acceleration is not None:
        alo, ahi = limits.acceleration
        for j in range(n):
            add("acceleration", j, ddq[:, j], dq[:, j], alo[j], ahi[j], zeros, False)
    if limits.needs_tool_jacobian:
        if tool_dq is None:
            raise ProblemError("tool_speed_limit: needs the tool Jacobian term J(q) q'")
        add("tool_speed", None, np.sum(tool_dq**2, axis=1), zeros, -np.inf,
            limits.tool_speed**2, zeros, True)

    def stack(i):
        return np.column_stack([np.broadcast_to(col[i], (E,)) for col in cols]) if cols \
            else np.zeros((E, 0))

    return RowSet(
        A=stack(0), B=stack(1), lo=stack(2), hi=stack(3), offset=stack(4),
        squared=np.array([col[5] for col in cols], dtype=bool),
        names=tuple(col[6] for col in cols), families=tuple(col[7] for col in cols))
