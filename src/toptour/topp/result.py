"""One result type for every inner method, and the trajectory it samples."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from functools import cached_property

import numpy as np

from ..errors import NoSolutionError, ProblemError
from .certify import dense_samples

#: the most samples :meth:`Parameterization.sample` returns (about 0.5 GB for a 6-joint arm)
MAX_SAMPLES = 5_000_000


class Status(StrEnum):
    """What an inner result is; the one closed set every solver, searcher and file uses.

    A ``Status`` compares equal to its string (``Status.OPTIMAL == "optimal"``).
    """

    #: the optimum of the discretized problem, certified in the original units
    OPTIMAL = "optimal"
    #: a certified feasible profile, not proven optimal (toppra's greedy pass)
    FEASIBLE = "feasible"
    #: the solver stopped short, or the profile failed the certificate; not to be trusted
    INACCURATE = "inaccurate"
    #: proven infeasible (a certificate, or the data alone)
    INFEASIBLE = "infeasible"
    #: the back end failed
    SOLVER_ERROR = "solver_error"
    #: the order cannot form a path (e.g. two consecutive points coincide)
    INVALID = "invalid"

    def __repr__(self) -> str:
        return repr(self.value)


STATUSES = tuple(Status)
#: statuses trusted as a feasible motion (by the CLI, every searcher and the store)
USABLE = (Status.OPTIMAL, Status.FEASIBLE)
#: statuses with a profile to sample or inspect (the trusted ones and the inaccurate one)
SOLVED = (*USABLE, Status.INACCURATE)


@dataclass(frozen=True)
class SolverStats:
    """What the back end reports: iteration count and times (s)."""

    solver: str
    iterations: int | None = None
    setup_time: float = 0.0
    solve_time: float = 0.0
    total_time: float = 0.0
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A trajectory sampled in time; what a controller consumes.

    Attributes
    ----------
    t : array (K,)
        Time stamps (s), uniform from 0 with the last sample at the duration T.
    s : array (K,)
        Path parameter at each sample.
    q, qd, qdd : arrays (K, n)
        Joint positions (rad), velocities (rad/s), accelerations (rad/s^2).
    tau : array (K, n)
        Joint torques from the robot's inverse dynamics (N·m).
    tool_speed : array (K,)
        Tool linear speed (m/s).
    qddd : array (K, n) or None
        Joint jerks (rad/s^3), for profiles with continuous acceleration
        (:class:`~toptour.topp.smooth.SmoothParameterization`); None where the acceleration
        jumps (piecewise-constant ``sddot``).
    tau_rate : array (K, n) or None
        Joint torque rates d tau / dt (N·m/s), likewise.
    """

    t: np.ndarray
    s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    tool_speed: np.ndarray
    qddd: np.ndarray | None = None
    tau_rate: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Parameterization:
    """A time parameterization s(t) of one path, from any inner method.

    Attributes
    ----------
    status : Status
        ``"optimal"`` (certified optimum of the discretized problem), ``"feasible"``
        (certified, not proven optimal), ``"inaccurate"`` (not to be trusted: the solver
        stopped short or the certificate failed; the message names the worst violation),
        ``"infeasible"``, ``"solver_error"`` or ``"invalid"``.
    duration : float
        Traversal time T (s); ``inf`` without a solution.
    s : array (N + 1,)
        The grid.
    a : array (N + 1,) or None
        ``sdot^2`` at the grid points (1/s^2).
    b : array (N,) or None
        ``sddot`` on each interval (1/s^2), constant on ``[s_k, s_{k+1}]``.
    t : array (N + 1,) or None
        Time (s) at which the grid points are reached.
    method, scheme : str
    message : str
    stats : SolverStats
    discretization : Discretization
        The rows the solver saw (with the certificate's added rows, if any).
    certificate : Certificate or None
        The a-posteriori check in the original units (:mod:`toptour.topp.certify`).
    order, configs : list of int or None
        The visiting order (and configuration per point) this path was built from, when it
        came from a :class:`~toptour.TraversalProblem`.
    extra : dict
        Method-specific details (read-only by convention).
    """

    status: Status
    duration: float
    s: np.ndarray
    a: np.ndarray | None
    b: np.ndarray | None
    t: np.ndarray | None
    method: str
    scheme: str
    message: str
    stats: SolverStats
    discretization: object = field(repr=False, default=None)
    certificate: object = field(repr=False, default=None)
    order: list | None = None
    configs: list | None = None
    extra: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "status", Status(self.status))

    @property
    def success(self) -> bool:
        """True for a trusted motion: status "optimal" or "feasible"."""
        return self.status in USABLE

    @property
    def has_profile(self) -> bool:
        """True when there is a profile to sample (also for "inaccurate", for diagnosis)."""
        return self.status in SOLVED and self.a is not None

    def _require(self):
        if not self.has_profile:
            raise NoSolutionError(
                f"no solution to use: status {self.status!r} ({self.message})")

    @property
    def timing(self):
        return self.discretization.timing

    @property
    def path(self):
        """The joint path this profile times (``knots`` are the task points' parameters)."""
        return self.discretization.timing.path

    @cached_property
    def tau(self) -> np.ndarray:
        """Joint torques (N·m) at the grid points, shape (N + 1, n).

        ``tau[k]`` is the torque just after ``s_k`` (with ``b_k``, on the interval's segment);
        ``tau[N]`` just before ``s_N``. Torque is discontinuous where b jumps.
        """
        self._require()
        grid = self.discretization.grid
        seg = np.append(grid.segment, grid.segment[-1])
        b = np.append(self.b, self.b[-1])
        m, c, g = self.timing.path_data(self.s, seg).dynamics
        return m * b[:, None] + c * self.a[:, None] + g

    def tool_speed(self) -> np.ndarray:
        """Tool linear speed (m/s) at the grid points, shape (N + 1,)."""
        self._require()
        return self.timing.tool_speed_factor(self.s) * np.sqrt(self.a)

    def sample(self, dt: float) -> Trajectory:
        """The trajectory on a uniform time grid of step ``dt`` (s), ending at T."""
        self._require()
        dt = float(dt)
        if not np.isfinite(dt) or dt <= 0:
            raise ProblemError(f"dt: must be a positive time step, got {dt}")
        T = self.duration
        count = T / dt
        if count > MAX_SAMPLES:
            raise ProblemError(
                f"dt: {dt} s over T = {T:.6g} s is {count:.3g} samples, more than "
                f"{MAX_SAMPLES}; use a larger step (at least {T / MAX_SAMPLES:.3g} s)")
        times = np.arange(int(np.floor(count)) + 1) * dt
        if times[-1] < T - 1e-12 * max(T, 1.0):
            times = np.append(times, T)
        return self.sample_at(times)

    def sample_at(self, times) -> Trajectory:
        """The trajectory at given times (s) in [0, T]."""
        self._require()
        times = np.asarray(times, dtype=float)
        grid = self.discretization.grid
        N = grid.n_intervals
        k = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, N - 1)
        tau_ = times - self.t[k]
        v0 = np.sqrt(self.a[k])
        bk = self.b[k]
        sdot = np.maximum(v0 + bk * tau_, 0.0)
        s = np.minimum(self.s[k] + v0 * tau_ + 0.5 * bk * tau_**2, self.s[k + 1])
        s = np.clip(s, 0.0, 1.0)
        seg = grid.segment[k]
        path = self.timing.path
        robot = self.timing.robot
        q, dq, ddq = path.evaluate(s, segment=seg)
        qd = dq * sdot[:, None]
        qdd = dq * bk[:, None] + ddq * (sdot**2)[:, None]
        tau = robot.inverse_dynamics(q, qd, qdd)
        speed = np.linalg.norm(robot.tool_velocity(q, qd), axis=1)
        return Trajectory(t=times, s=s, q=q, qd=qd, qdd=qdd, tau=tau, tool_speed=speed)

    def limit_ratios(self, n_dense: int = 16) -> dict[str, float]:
        """Worst use of each limit family on a dense resampling of the profile.

        Each interval is resampled at ``n_dense`` points (ends included) with
        ``a(s) = a_k + 2 b_k (s - s_k)`` and ``b_k``, the path evaluated on the interval's own
        segment. 1.0 means at the limit; above 1 the limit is violated. Returns
        ``{family: ratio}`` and ``"worst"``.
        """
        self._require()
        _, _, s, seg, a, b = dense_samples(self.discretization.grid, self.a, self.b, n_dense)
        data = self.timing.path_data(s, seg)
        rows = self.timing.limits.rows(data)
        r = rows.ratios(a, b)
        out = {}
        for fam in dict.fromkeys(rows.families):
            cols = [j for j, f in enumerate(rows.families) if f == fam]
            out[fam] = float(r[:, cols].max())
        pos = position_use(self.timing, data.q)
        if pos is not None:
            out["position"] = float(pos.max())
        out["worst"] = max(out.values()) if out else 0.0
        return out

    @cached_property
    def worst_limit_ratio(self) -> float:
        """``limit_ratios()["worst"]``: the largest limit use on dense resampling."""
        return self.limit_ratios()["worst"]

    def summary(self) -> dict:
        """Plain-python summary (for JSON)."""
        return {
            "status": self.status,
            "duration": self.duration if np.isfinite(self.duration) else None,
            "method": self.method,
            "scheme": self.scheme,
            "n_grid": int(self.s.size - 1),
            "message": self.message,
            "iterations": self.stats.iterations,
            "solve_time": self.stats.solve_time,
            "total_time": self.stats.total_time,
            "worst_limit_use": (None if self.certificate is None
                                else self.certificate.worst_ratio),
        }


def position_use(timing, q) -> np.ndarray | None:
    """Use of the joint position limits at path points ``q`` (K, n): per point, the largest
    over the joints of ``|q - middle| / half range`` (1 at a limit, 0 in the middle; one-sided
    limits: ``q / bound`` on the bounded side). None when the problem has no position limit.
    """
    c = timing.limits.get("position")
    if c is None:
        return None
    lo, hi = c.lower, c.upper
    both = np.isfinite(lo) & np.isfinite(hi)
    mid = np.where(both, 0.5 * (lo + hi), 0.0)
    half = np.where(both, 0.5 * (hi - lo), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        two = np.abs(q - mid) / half
        up = np.where(np.isfinite(hi) & (hi > 0), np.maximum(q, 0.0) / hi, 0.0)
        dn = np.where(np.isfinite(lo) & (lo < 0), np.minimum(q, 0.0) / lo, 0.0)
    use = np.where(both, two, np.maximum(up, dn))
    return np.nan_to_num(use, nan=0.0).max(axis=1)


def interval_times(s, a) -> np.ndarray:
    """Time stamps (s) at grid points for ``a = sdot^2`` linear in s on each interval.

    ``dt_k = 2 ds_k / (sqrt(a_k) + sqrt(a_{k+1}))``; shape (N + 1,), starting at 0.
    """
    root = np.sqrt(np.maximum(a, 0.0))
    den = root[:-1] + root[1:]
    with np.errstate(divide="ignore"):
        dt = np.where(den > 0, 2 * np.diff(s) / np.where(den > 0, den, 1.0), np.inf)
    return np.concatenate([[0.0], np.cumsum(dt)])


def make_result(disc, a, status: str, stats: SolverStats, method: str, message: str = "",
                b=None, extra: dict | None = None, scheme: str | None = None,
                certificate=None) -> Parameterization:
    """Assemble a :class:`Parameterization` from a solver's ``a`` (None without solution)."""
    s = disc.grid.s
    scheme = disc.scheme if scheme is None else scheme
    if a is None or status not in SOLVED:
        return Parameterization(status=status, duration=float("inf"), s=s, a=None, b=None,
                                t=None, method=method, scheme=scheme, message=message,
                                stats=stats, discretization=disc, certificate=certificate,
                                extra=extra or {})
    a = np.maximum(np.asarray(a, dtype=float), 0.0)
    if b is None:
        b = np.diff(a) / (2 * disc.grid.ds)
    t = interval_times(s, a)
    duration = float(t[-1])
    if not np.isfinite(duration):  # a = 0 on a whole interval: not a traversal
        return Parameterization(
            status=Status.SOLVER_ERROR, duration=float("inf"), s=s, a=None, b=None, t=None,
            method=method, scheme=scheme, stats=stats, discretization=disc,
            certificate=certificate, extra=extra or {},
            message=f"{message}; the profile stops (a = 0 on a whole grid interval)")
    return Parameterization(status=status, duration=duration, s=s, a=a,
                            b=np.asarray(b, dtype=float), t=t, method=method,
                            scheme=scheme, message=message, stats=stats,
                            discretization=disc, certificate=certificate, extra=extra or {})
