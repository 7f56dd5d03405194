"""The free-path minimum-time optimal control problem through the task points: a lower bound.

toptour fixes a path (a cubic Hermite spline through the joint points in a visiting order) and
times it optimally. No path through the same points in the same order can be faster than the
optimum of the free-path problem solved here (the paper's problem (4) for a fixed order)::

    min T = t_{n_c-1}   over q(t), phase durations t_{i+1} - t_i > 0
    s.t. q(t_i) = P_i                        (every point, in the order; P_i in rad)
         tau_lo <= ID(q, qd, qdd) <= tau_hi  (torque, N·m)
         |qd_j| <= qd_max_j,  qdd_lo <= qdd <= qdd_hi,  |J(q) qd| <= v_max   (where limited)
         |J(q(t_i)) qd(t_i)| = v_i at interior points if ``knot_speed`` is set (m/s; the
         direction of qd is free), and at the two ends the boundary speeds (0: qd = 0).

These are the limits of toptour's inner problem (``prob.limits``), so the two times compare
like for like; joint position limits are not part of the inner problem and are off by default
(``position_limits=True`` adds the robot's).

Transcription (direct, multiple phases): each phase (point P_i to P_{i+1}) has ``M`` equal
intervals of length ``h_i = (t_{i+1} - t_i) / M``, its duration a decision variable. States
(q, qd) at every node; the control is the joint acceleration, integrated exactly (a double
integrator: no integration error, and q(t_i) = P_i are simple bounds):

``scheme="constant"`` (default)
    qdd constant on each interval; ``q_{k+1} = q_k + h qd_k + h^2 u_k / 2``,
    ``qd_{k+1} = qd_k + h u_k``. Torque and tool speed bounded at ``n_check`` evenly spaced
    points of every interval (default 3: both ends and the middle), each with that interval's
    qdd, so a torque jump, as in a bang-bang solution, costs nothing at a node. Joint speed
    and acceleration limits hold exactly between nodes (qd is linear, qdd constant).
``scheme="linear"``
    qdd continuous and piecewise linear (node values); q is cubic between nodes. Torque and
    tool speed at the ``n_check`` points, joint speed exactly (a Bernstein bound on the
    quadratic qd).

Measured (``validation/ocp_reference.md``, "Transcription schemes"): on the paper's arm T
converges at first order in M for "constant" and at second order for "linear", so "linear" is
the more accurate at equal M there; but its torque between check points exceeds the limit by
0.4-1.4 % on that arm, and on the six-axis arm its qdd oscillates from node to node and the
tool speed exceeds its limit between check points by 1-2 %. "constant" with 3 check points
stays within 0.25 % of every limit on both robots at M >= 10, so it is the default, and
:func:`free_path_bound` extrapolates (observed orders 0.9-1.5). With 2 check points (the
interval ends only) the torque between them exceeded the limit by up to 1.2 %.

Limits between the check points are not enforced; :meth:`OcpResult.limit_ratios` measures them
on a dense resampling of the exact trajectory with the robot's own numeric inverse dynamics.
IPOPT (``casadi.nlpsol``, exact Hessians assembled interval by interval, MUMPS) solves the
program from a warm start: toptour's own solution along the Hermite path, a feasible point of
the continuous problem, so the OCP's (local) optimum is at most toptour's time up to
discretization error. The program is not convex (the dynamics, and the knot speed equalities
``|J qd| = v`` with free direction): with prescribed knot speeds, starting a fine grid directly
from the Hermite solution found different local optima, and once a false "infeasible";
:func:`free_path_bound` therefore refines from a coarse grid, each resolution warm-started
from the previous one.

Needs CasADi (``pip install 'casadi>=3.6'``, the extra ``[ocp]``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ProblemError
from ..topp.result import Parameterization, Trajectory
from ..tour.problem import TraversalProblem, check_order
from .casadi_dynamics import casadi_module, symbolic_robot

#: qdd parameterizations (see the module docstring)
OCP_SCHEMES = ("constant", "linear")

#: IPOPT return statuses and what they mean here
_STATUS = {
    "Solve_Succeeded": "optimal",
    "Solved_To_Acceptable_Level": "inaccurate",
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_Iterations_Exceeded": "max_iter",
    "Maximum_CpuTime_Exceeded": "max_iter",
    "Maximum_WallTime_Exceeded": "max_iter",
}

#: shortest phase the program allows (s); keeps h > 0
_MIN_PHASE = 1e-6


@dataclass(frozen=True, eq=False)
class OcpResult:
    """The free-path OCP's solution.

    ``K = (n_c - 1) M + 1`` nodes, ``n`` joints; node ``i M`` is task point ``i`` of the order.

    Attributes
    ----------
    status : str
        ``"optimal"``, ``"inaccurate"`` (IPOPT's "acceptable level"), ``"infeasible"``,
        ``"max_iter"`` or ``"solver_error"``. The arrays hold IPOPT's last iterate either way;
        use them only when :attr:`success`.
    duration : float
        Total time T (s).
    knot_times : array (n_c,)
        Arrival time at each point of the order (s); ``knot_times[0] = 0``.
    t : array (K,)
        Node times (s).
    q, qd : arrays (K, n)
        Joint positions (rad) and velocities (rad/s) at the nodes.
    qdd : array (K, n)
        Joint accelerations (rad/s^2): for ``scheme="constant"`` row k is the constant value
        on ``[t_k, t_{k+1})`` (the last row repeats the last interval's); for ``"linear"`` the
        node values.
    tau : array (K, n)
        ``ID(q, qd, qdd)`` at the nodes from the robot's numeric inverse dynamics (N·m); for
        "constant", the value just after each node (just before, at the last one).
    controls : array (K - 1, n) or (K, n)
        The control values as solved (the interval or node accelerations, rad/s^2).
    iterations : int
        IPOPT iterations.
    solve_time : float
        IPOPT wall time (s); ``build_time`` is the time to build the NLP (symbolic dynamics,
        derivatives) and the warm start.
    n_per_phase : int
        Intervals per phase M.
    scheme : str
    ipopt_status : str
        IPOPT's own return status.
    order : int array (n_c,)
    points : array (n_c, n)
        The joint points in visiting order (rad).
    warm_start : str
        What the initial guess was.
    """

    status: str
    duration: float
    knot_times: np.ndarray
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    controls: np.ndarray
    iterations: int
    solve_time: float
    build_time: float
    n_per_phase: int
    scheme: str
    ipopt_status: str
    order: np.ndarray
    points: np.ndarray
    warm_start: str
    problem: TraversalProblem = field(repr=False)
    extra: dict = field(default_factory=dict, repr=False)

    @property
    def success(self) -> bool:
        return self.status in ("optimal", "inaccurate")

    @property
    def phase_durations(self) -> np.ndarray:
        """Duration of each phase (s), shape (n_c - 1,)."""
        return np.diff(self.knot_times)

    # -- the exact trajectory between nodes -------------------------------------------------
    def _interval(self, times):
        K = self.t.size
        k = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, K - 2)
        return k, times - self.t[k], self.t[k + 1] - self.t[k]

    def state_at(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (each (len(times), n)) at ``times`` (s) from the nodes by the scheme's
        exact integration (right-continuous qdd for ``"constant"``)."""
        times = np.asarray(times, dtype=float)
        k, s, h = self._interval(times)
        s, h = s[:, None], h[:, None]
        q0, v0 = self.q[k], self.qd[k]
        if self.scheme == "constant":
            u = self.controls[k]
            return q0 + v0 * s + 0.5 * u * s**2, v0 + u * s, u.copy()
        u0, u1 = self.controls[k], self.controls[k + 1]
        du = (u1 - u0) / h
        return (q0 + v0 * s + 0.5 * u0 * s**2 + du * s**3 / 6, v0 + u0 * s + 0.5 * du * s**2,
                u0 + du * s)

    def sample_at(self, times) -> Trajectory:
        """The trajectory at ``times`` (s, in [0, T]) as a :class:`~toptour.Trajectory`.

        Torque and tool speed come from the robot's numeric ``inverse_dynamics`` and
        ``jacobian``; ``s`` holds the normalized time ``t / T`` (a free path has no path
        parameter).
        """
        times = np.asarray(times, dtype=float)
        q, qd, qdd = self.state_at(times)
        robot = self.problem.robot
        tau = robot.inverse_dynamics(q, qd, qdd)
        speed = np.linalg.norm(robot.tool_velocity(q, qd), axis=1)
        return Trajectory(t=times, s=times / self.duration, q=q, qd=qd, qdd=qdd, tau=tau,
                          tool_speed=speed)

    def dense_times(self, n_dense: int = 16) -> np.ndarray:
        """``n_dense`` times per interval, both ends included, shape ((K - 1) n_dense,);
        interval ends are nudged inwards by 1e-12 of the interval so that each sample is
        evaluated with its own interval's control."""
        u = np.linspace(0.0, 1.0, max(int(n_dense), 2))
        u[0], u[-1] = 1e-12, 1 - 1e-12
        t0, dt = self.t[:-1], np.diff(self.t)
        return (t0[:, None] + dt[:, None] * u[None, :]).ravel()

    def integrate(self) -> tuple[np.ndarray, np.ndarray]:
        """Re-integrate the controls from the initial state (q_0, qd_0) over every interval.

        Returns node positions and velocities (K, n) computed only from the controls and the
        interval lengths, not from the solved node states: their distance from ``q, qd``
        measures how well the program's dynamics equations were met.
        """
        K = self.t.size
        q = np.empty_like(self.q)
        v = np.empty_like(self.qd)
        q[0], v[0] = self.q[0], self.qd[0]
        h = np.diff(self.t)
        for k in range(K - 1):
            if self.scheme == "constant":
                u = self.controls[k]
                q[k + 1] = q[k] + h[k] * v[k] + 0.5 * h[k] ** 2 * u
                v[k + 1] = v[k] + h[k] * u
            else:
                u0, u1 = self.controls[k], self.controls[k + 1]
                q[k + 1] = q[k] + h[k] * v[k] + h[k] ** 2 * (2 * u0 + u1) / 6
                v[k + 1] = v[k] + 0.5 * h[k] * (u0 + u1)
        return q, v

    def limit_ratios(self, n_dense: int = 16) -> dict[str, float]:
        """Worst use of each limit on a dense resampling (``n_dense`` points per interval).

        Torque from the robot's numeric inverse dynamics on the exact q, qd, qdd between
        nodes. 1.0 is at the limit; above 1 violates it. Returns ``{family: ratio}`` for the
        limited families and ``"worst"``.
        """
        tr = self.sample_at(self.dense_times(n_dense))
        lim = self.problem.limits
        out = {}
        if lim.torque is not None:
            out["torque"] = _two_sided_ratio(tr.tau, *lim.torque)
        if lim.velocity is not None:
            out["velocity"] = _two_sided_ratio(tr.qd, *lim.velocity)
        if lim.acceleration is not None:
            out["acceleration"] = _two_sided_ratio(tr.qdd, *lim.acceleration)
        if lim.tool_speed is not None:
            out["tool_speed"] = float(np.max(tr.tool_speed) / lim.tool_speed)
        out["worst"] = max(out.values()) if out else 0.0
        return out

    def tool_speed_at_knots(self) -> np.ndarray:
        """Tool speed |J(q) qd| (m/s) at each point of the order, shape (n_c,)."""
        idx = np.arange(self.points.shape[0]) * self.n_per_phase
        return np.linalg.norm(self.problem.robot.tool_velocity(self.q[idx], self.qd[idx]),
                              axis=1)

    def summary(self) -> dict:
        """Plain-python summary (for JSON)."""
        return {
            "status": self.status, "ipopt_status": self.ipopt_status,
            "duration": float(self.duration), "knot_times": self.knot_times.tolist(),
            "n_per_phase": self.n_per_phase, "scheme": self.scheme,
            "iterations": self.iterations, "solve_time": self.solve_time,
            "build_time": self.build_time, "warm_start": self.warm_start,
            "order": self.order.tolist(),
        }


def _two_sided_ratio(x, lo, hi) -> float:
    """Largest use of ``lo <= x <= hi`` (columns), against the bound on each value's side."""
    lo = np.broadcast_to(np.asarray(lo, dtype=float), x.shape)
    hi = np.broadcast_to(np.asarray(hi, dtype=float), x.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(hi > 0, x / hi, np.where(x > hi, np.inf, 0.0))
        down = np.where(lo < 0, x / lo, np.where(x < lo, np.inf, 0.0))
    r = np.where(x >= 0, up, down)
    r = np.where(np.isnan(r), 0.0, r)
    return float(r.max()) if r.size else 0.0


# -- warm starts ---------------------------------------------------------------------------
def _node_times(knot_times: np.ndarray, M: int) -> np.ndarray:
    u = np.arange(M) / M
    t = (knot_times[:-1, None] + np.diff(knot_times)[:, None] * u[None, :]).ravel()
    return np.append(t, knot_times[-1])


def _guess_from_parameterization(par: Parameterization, M: int):
    knot_times = par.t[par.discretization.grid.knot_index]
    t = _node_times(knot_times, M)
    tr = par.sample_at(t)
    return knot_times, tr.q, tr.qd, tr.qdd


def _guess_from_result(res: OcpResult, M: int):
    t = _node_times(res.knot_times, M)
    q, qd, qdd = res.state_at(t)
    q[::M] = res.points  # exact at the knots
    return res.knot_times.copy(), q, qd, qdd


def _guess_linear(points: np.ndarray, M: int):
    """Straight joint-space segments at constant speed (1 rad/s in the joint moving most)."""
    steps = np.diff(points, axis=0)
    dur = np.maximum(np.abs(steps).max(axis=1) / 1.0, 1e-3)
    knot_times = np.concatenate([[0.0], np.cumsum(dur)])
    u = np.arange(M) / M
    q = (points[:-1, None, :] + steps[:, None, :] * u[None, :, None]).reshape(-1, points.shape[1])
    q = np.vstack([q, points[-1]])
    qd = np.repeat(steps / dur[:, None], M, axis=0)
    qd = np.vstack([qd, qd[-1]])
    return knot_times, q, qd, np.zeros_like(q)


# -- the program ---------------------------------------------------------------------------
def _speed_targets(prob: TraversalProblem, order, configs) -> np.ndarray:
    """Tool speed (m/s) prescribed at each point of the order, NaN where free; (n_c,)."""
    timing = prob.timing(order, configs)
    v = np.full(prob.n_points, np.nan)
    v[0], v[-1] = timing.boundary_speed
    if timing.knot_speed is not None:
        v[1:-1] = timing.knot_speed
    return v


@dataclass(frozen=True, eq=False)
class _IntervalModel:
    """One interval's constraints ``lo <= g(y, hs, sc) <= hi`` and their derivatives.

    ``y`` (L,): the interval's scaled variables ``[q0, v0, q1, v1, ua, (ub,) h]`` (blocks of
    n; ``ub`` only for "linear"); physical ``qd = sV y``, ``qdd = sU y``, ``h = hs y`` with
    ``sc = [sV; sU]`` (2n,). ``J`` returns the nonzeros of dg/dy (triplets ``jr, jc``), ``H``
    those of the Hessian of ``lam . g`` in y (``hr, hc``); all three are SX functions (compiled
    if ``jit``), mapped over the intervals by the caller.
    """

    L: int
    lo: np.ndarray
    hi: np.ndarray
    F: object
    J: object
    H: object
    jr: np.ndarray
    jc: np.ndarray
    hr: np.ndarray
    hc: np.ndarray


def _limit_key(lim) -> tuple:
    def b(x):
        return None if x is None else np.asarray(x, dtype=float).tobytes()

    return (b(None if lim.torque is None else np.stack(lim.torque)),
            b(None if lim.velocity is None else np.stack(lim.velocity)),
            b(None if lim.acceleration is None else np.stack(lim.acceleration)),
            lim.tool_speed if lim.tool_speed is not None else None)


#: interval models by (robot, limits, scheme, n_check, jit): compiled code is reused across
#: resolutions and orders of one problem
_MODEL_CACHE: dict = {}
_MODEL_CACHE_SIZE = 8


def _interval_model(ca, robot, sym, lim, scheme: str, n_check: int, jit: bool) -> _IntervalModel:
    try:
        key = (robot, _limit_key(lim), scheme, n_check, jit)
        hash(key)
    except TypeError:  # an unhashable robot: no caching
        key = None
    if key is not None and key in _MODEL_CACHE:
        return _MODEL_CACHE[key]
    n = sym.n_dof
    tlo = thi = t_scale = None
    t_rows = np.zeros(0, dtype=int)
    if lim.torque is not None:
        tlo, thi = (np.asarray(v, dtype=float) for v in lim.torque)
        t_rows = np.flatnonzero(np.isfinite(tlo) | np.isfinite(thi))
        t_scale = np.maximum(np.where(np.isfinite(tlo), np.abs(tlo), 0.0),
                             np.where(np.isfinite(thi), np.abs(thi), 0.0))[t_rows]
        t_scale = np.where(t_scale > 0, t_scale, 1.0)
    vmax = float(lim.tool_speed) if lim.tool_speed is not None else None
    vel = None if lim.velocity is None else np.asarray(lim.velocity, dtype=float)  # (2, n)
    cs = np.linspace(0.0, 1.0, n_check)
    n_blocks = 6 if scheme == "linear" else 5
    L = n_blocks * n + 1
    y = ca.SX.sym("y", L)
    hs = ca.SX.sym("hs")
    sc = ca.SX.sym("sc", 2 * n)
    sV, sU = sc[:n], sc[n:]
    blk = [y[b * n:(b + 1) * n] for b in range(n_blocks)]
    q0, q1 = blk[0], blk[2]
    v0, v1 = sV * blk[1], sV * blk[3]
    ua = sU * blk[4]
    ub = sU * blk[5] if scheme == "linear" else ua
    h = hs * y[L - 1]

    def state(c):
        """q, qd, qdd at fraction c of the interval (exact for the scheme)."""
        s_ = c * h
        if scheme == "constant":
            return q0 + v0 * s_ + 0.5 * ua * s_**2, v0 + ua * s_, ua
        return (q0 + v0 * s_ + 0.5 * ua * s_**2 + (ub - ua) * c * s_**2 / 6,
                v0 + ua * s_ + 0.5 * (ub - ua) * c * s_, ua + (ub - ua) * c)

    rows, los, his = [], [], []

    def row(expr, lo, hi):
        rows.append(expr)
        los.append(np.broadcast_to(np.asarray(lo, dtype=float), (expr.shape[0],)))
        his.append(np.broadcast_to(np.asarray(hi, dtype=float), (expr.shape[0],)))

    # dynamics: exact integration of the acceleration parameterization
    if scheme == "constant":
        row(q1 - q0 - h * v0 - 0.5 * h**2 * ua, 0.0, 0.0)
        row((v1 - v0 - h * ua) / sV, 0.0, 0.0)
    else:
        row(q1 - q0 - h * v0 - h**2 * (2 * ua + ub) / 6, 0.0, 0.0)
        row((v1 - v0 - 0.5 * h * (ua + ub)) / sV, 0.0, 0.0)
    # torque at the check points (constant: both ends with the interval's qdd; linear: the
    # left node and the interior points; the last node is added by the caller)
    if t_rows.size:
        for c in (cs if scheme == "constant" else cs[:-1]):
            q_, v_, a_ = (q1, v1, ua) if c == 1.0 else state(c)
            tau = sym.inverse_dynamics(q_, v_, a_)[t_rows.tolist()]
            row(tau / ca.DM(t_scale), tlo[t_rows] / t_scale, thi[t_rows] / t_scale)
    # tool speed at the check points but the right end (the next interval's left end)
    if vmax is not None:
        for c in cs[:-1]:
            q_, v_, _ = state(c)
            row(ca.sumsqr(sym.tool_velocity(q_, v_)) / vmax**2, -np.inf, 1.0)
    if vel is not None and scheme == "linear":
        # qd is quadratic on the interval, with Bernstein coefficients v0, v0 + ua h / 2, v1:
        # bounding the middle one (the ends are bounded as variables) bounds qd everywhere
        vs = np.maximum(np.abs(vel[0]), np.abs(vel[1]))  # (n,) scale of each joint's limit
        row((v0 + 0.5 * h * ua) / ca.DM(vs), vel[0] / vs, vel[1] / vs)
    g = ca.vertcat(*rows)
    lam = ca.SX.sym("lam", g.shape[0])
    Jy = ca.jacobian(g, y)
    Hy = ca.hessian(ca.dot(lam, g), y)[0]
    opts = {}
    if jit:
        opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"]}}
    try:
        F = ca.Function("ocp_interval", [y, hs, sc], [g], opts)
        J = ca.Function("ocp_interval_jac", [y, hs, sc], [ca.vertcat(*Jy.nonzeros())], opts)
        H = ca.Function("ocp_interval_hess", [y, hs, sc, lam], [ca.vertcat(*Hy.nonzeros())],
                        opts)
    except RuntimeError as exc:
        from ..errors import SolverError

        raise SolverError(f"jit: CasADi could not compile the interval functions ({exc}); "
                          "use jit=False") from None
    jr, jc = (np.asarray(v, dtype=np.int64) for v in Jy.sparsity().get_triplet())
    hr, hc = (np.asarray(v, dtype=np.int64) for v in Hy.sparsity().get_triplet())
    model = _IntervalModel(L=L, lo=np.concatenate(los), hi=np.concatenate(his), F=F, J=J, H=H,
                           jr=jr, jc=jc, hr=hr, hc=hc)
    if key is not None:
        if len(_MODEL_CACHE) >= _MODEL_CACHE_SIZE:
            _MODEL_CACHE.pop(next(iter(_MODEL_CACHE)))
        _MODEL_CACHE[key] = model
    return model


def _ccs(ca, nrow: int, ncol: int, rows, cols):
    """CasADi sparsity from (row, column) pairs already in column-major order."""
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    colind = np.searchsorted(cols, np.arange(ncol + 1))
    return ca.Sparsity(int(nrow), int(ncol), colind.tolist(), rows.tolist())


def _structured_derivatives(ca, model: _IntervalModel, x, g, g_extra, Y, HS, SC,
                            gidx) -> dict:
    """``jac_g`` and ``hess_lag`` Functions for IPOPT that exploit the interval structure.

    Interval k's constraints depend only on its L local variables ``x[gidx[:, k]]``; their
    Jacobian and the Hessian of ``lambda_k . g`` are formed per interval (mapped SX functions)
    and scattered into the global sparse matrices by constant index maps, Hessian entries
    summed where intervals share a variable (the node between them, the phase duration).
    CasADi's own MX derivatives of the mapped function give the same matrices (a test
    checks: ``derivatives="casadi"``) at several times the cost per call, as they colour the
    whole Hessian. The few constraints outside the intervals are differentiated by CasADi.
    """
    import scipy.sparse as sps

    L, n_int = gidx.shape
    m = model.lo.size
    nz = x.shape[0]
    ng_int = m * n_int
    # Jacobian: entry (r, c) of interval k goes to row k m + r, column gidx[c, k]; distinct
    rows = (np.arange(n_int)[None, :] * m + model.jr[:, None]).ravel(order="F")
    cols = gidx[model.jc, :].ravel(order="F")
    perm = np.lexsort((rows, cols))  # column-major (CCS) order
    J_nz = ca.vec(model.J.map(n_int)(Y, HS, SC))[perm.tolist()]
    J = ca.vertcat(ca.MX(_ccs(ca, ng_int, nz, rows[perm], cols[perm]), J_nz),
                   ca.jacobian(g_extra, x))
    # Hessian, upper triangle: local (a, b) -> global (gidx[a, k], gidx[b, k]) with row <= col
    ga = gidx[model.hr, :].ravel(order="F")
    gb = gidx[model.hc, :].ravel(order="F")
    keep = ga <= gb
    src = np.flatnonzero(keep)
    pair = gb[keep] * nz + ga[keep]
    uniq, inv = np.unique(pair, return_inverse=True)  # sorted by column, then row: CCS
    A = sps.csc_matrix((np.ones(src.size), (inv, src)), shape=(uniq.size, ga.size))
    A_dm = ca.DM(ca.Sparsity(A.shape[0], A.shape[1], A.indptr.tolist(), A.indices.tolist()),
                 A.data)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g.shape[0])
    Lam = ca.reshape(lam_g[:ng_int], m, n_int)
    H_nz = ca.mtimes(A_dm, ca.vec(model.H.map(n_int)(Y, HS, SC, Lam)))
    H = ca.MX(_ccs(ca, nz, nz, uniq % nz, uniq // nz), H_nz)
    if g_extra.shape[0]:
        H = H + ca.triu(ca.hessian(ca.dot(lam_g[ng_int:], g_extra), x)[0])
    p = ca.MX.sym("p", 0, 1)
    return {"jac_g": ca.Function("nlp_jac_g", [x, p], [g, J]),
            "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [H])}


def free_path_ocp(prob: TraversalProblem, order, n_per_phase: int = 20, *, configs=None,
                  warm_start="hermite", scheme: str = "constant", tol: float = 1e-8,
                  max_iter: int = 3000, n_check: int = 3, position_limits: bool = False,
                  n_grid: int = 200, jit: bool = False, derivatives: str = "structured",
                  ipopt_options: dict | None = None) -> OcpResult:
    """Minimum-time free-path motion through the points of ``prob`` in ``order``.

    Parameters
    ----------
    prob : TraversalProblem
        Robot (with symbolic dynamics: :class:`~toptour.model.PlanarTwoLink`,
        :class:`~toptour.model.UrdfRobot`, or registered), points, limits, boundary and knot
        speeds (m/s).
    order : sequence of int (n_c,)
        Visiting order, a permutation of ``0 .. n_c - 1``.
    n_per_phase : int
        Intervals M per phase (between consecutive points).
    configs : sequence of int (n_c,), optional
        Configuration index per point (see :class:`~toptour.TraversalProblem`).
    warm_start : {"hermite", "linear"}, OcpResult or Parameterization
        Initial guess: ``"hermite"`` toptour's convex solution along its path
        (``prob.evaluate(order, n_grid=n_grid)``; falls back to ``"linear"`` if that order is
        infeasible for toptour); ``"linear"`` straight joint segments at constant speed (a cold
        start); an earlier :class:`OcpResult` of the same order (any resolution) or a toptour
        :class:`~toptour.Parameterization` of the same order.
    scheme : {"constant", "linear"}
        The acceleration parameterization (module docstring).
    tol : float
        IPOPT's ``tol``; ``constr_viol_tol`` is ``tol / 100`` in the program's units (rad,
        rad/s / scale, torque / limit).
    max_iter : int
    n_check : int
        Points per interval, evenly spaced with both ends, at which torque and tool speed are
        bounded (>= 2).
    position_limits : bool
        Also bound q by the robot's joint position limits (not part of toptour's inner
        problem, so off by default).
    n_grid : int
        toptour's grid for the ``"hermite"`` warm start.
    jit : bool
        Compile the per-interval functions with the system C compiler (CasADi's "shell"
        compiler): about 15 x faster derivatives for a six-axis robot, for a one-off
        compilation of 10-20 s (cached per robot, limits and scheme in this process).
    derivatives : {"structured", "casadi"}
        Exact Jacobian and Hessian assembled interval by interval (default), or CasADi's
        automatic ones on the whole program (the same numbers, slower; for checking).
    ipopt_options : dict, optional
        Extra IPOPT options (``{"print_level": 5}``, ...).

    Returns
    -------
    OcpResult
        ``status`` "optimal" when IPOPT converged; infeasibility and failure are statuses, not
        exceptions.

    Raises
    ------
    SolverError
        CasADi is not installed (or ``jit`` cannot compile).
    ProblemError
        Bad input (the message names the field).
    """
    ca = casadi_module()
    if not isinstance(prob, TraversalProblem):
        raise ProblemError(f"prob: expected a TraversalProblem, got {type(prob).__name__}")
    order = check_order(order, prob.n_points)
    for name, val, low in (("n_per_phase", n_per_phase, 1), ("n_check", n_check, 2),
                           ("max_iter", max_iter, 1), ("n_grid", n_grid, 1)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < low:
            raise ProblemError(f"{name}: expected an integer >= {low}, got {val!r}")
    if scheme not in OCP_SCHEMES:
        raise ProblemError(f"scheme: unknown value {scheme!r}; choose one of {OCP_SCHEMES}")
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < 1:
        raise ProblemError(f"tol: expected a number in (0, 1), got {tol!r}")
    if derivatives not in ("structured", "casadi"):
        raise ProblemError(f"derivatives: unknown value {derivatives!r}; choose 'structured' "
                           "or 'casadi'")
    M, n_check = int(n_per_phase), int(n_check)
    t_build = time.perf_counter()
    points = prob.config_points(configs)[order]
    n_c, n = points.shape
    K = (n_c - 1) * M + 1
    n_u = K - 1 if scheme == "constant" else K
    sym = symbolic_robot(prob.robot)
    lim = prob.limits
    target = _speed_targets(prob, order, configs)

    # ---- warm start
    knot0, q0, v0, a0, ws_name = _warm_start(prob, order, configs, points, M, warm_start,
                                             n_grid)
    T0 = np.maximum(np.diff(knot0), 10 * _MIN_PHASE)
    u0 = np.diff(v0, axis=0) / np.repeat(T0 / M, M)[:, None] if scheme == "constant" else a0

    # ---- scales: decision variables x are of order one
    sT = T0.copy()
    sV = np.maximum(np.abs(v0).max(axis=0), 0.1)
    sU = np.maximum(np.abs(u0).max(axis=0), 1.0)
    model = _interval_model(ca, prob.robot, sym, lim, scheme, n_check, bool(jit))

    # ---- layout of x: [T (n_c - 1), q (n, K), qd / sV (n, K), qdd / sU (n, n_u)]
    oX = n_c - 1
    oV = oX + n * K
    oU = oV + n * K
    nz = oU + n * n_u
    k_ = np.arange(K - 1)
    jj = np.arange(n)[:, None]
    blocks = [oX + k_ * n + jj, oV + k_ * n + jj, oX + (k_ + 1) * n + jj,
              oV + (k_ + 1) * n + jj, oU + k_ * n + jj]
    if scheme == "linear":
        blocks.append(oU + (k_ + 1) * n + jj)
    blocks.append((k_ // M)[None, :])
    gidx = np.vstack(blocks)  # (L, K - 1): global index of each interval's local variables

    x = ca.MX.sym("x", nz)
    Y = ca.reshape(x[gidx.ravel(order="F").tolist()], model.L, K - 1)
    HS = ca.DM(np.repeat(sT / M, M)[None, :])
    SC = ca.DM(np.concatenate([sV, sU]))
    G_int = model.F.map(K - 1)(Y, HS, SC)

    # the few constraints outside the intervals
    Xm = ca.reshape(x[oX:oV], n, K)
    Vm = ca.repmat(ca.DM(sV), 1, K) * ca.reshape(x[oV:oU], n, K)
    Um = ca.repmat(ca.DM(sU), 1, n_u) * ca.reshape(x[oU:nz], n, n_u)
    ge, ge_lo, ge_hi = [], [], []

    def add(expr, lo, hi):
        ge.append(expr)
        ge_lo.append(np.broadcast_to(np.asarray(lo, dtype=float), (expr.shape[0],)))
        ge_hi.append(np.broadcast_to(np.asarray(hi, dtype=float), (expr.shape[0],)))

    qK, vK = Xm[:, -1], Vm[:, -1]
    if scheme == "linear" and lim.torque is not None:  # torque at the last node
        tlo, thi = (np.asarray(v, dtype=float) for v in lim.torque)
        rows = np.flatnonzero(np.isfinite(tlo) | np.isfinite(thi))
        if rows.size:
            sc_ = np.maximum(np.where(np.isfinite(tlo), np.abs(tlo), 0.0),
                             np.where(np.isfinite(thi), np.abs(thi), 0.0))[rows]
            sc_ = np.where(sc_ > 0, sc_, 1.0)
            add(sym.inverse_dynamics(qK, vK, Um[:, -1])[rows.tolist()] / ca.DM(sc_),
                tlo[rows] / sc_, thi[rows] / sc_)
    if lim.tool_speed is not None:
        add(ca.sumsqr(sym.tool_velocity(qK, vK)) / float(lim.tool_speed) ** 2, -np.inf, 1.0)
    # prescribed non-zero speeds at the points, |J qd| = v (zero speeds: qd = 0 by bounds)
    for i in np.flatnonzero(np.isfinite(target) & (np.nan_to_num(target) > 0)):
        k = int(i) * M
        add(ca.sumsqr(sym.tool_velocity(Xm[:, k], Vm[:, k])) / target[i] ** 2, 1.0, 1.0)
    g_extra = ca.vertcat(*ge) if ge else ca.MX(0, 1)
    g = ca.vertcat(ca.vec(G_int), g_extra)
    lbg = np.concatenate([np.tile(model.lo, K - 1)] + ge_lo)
    ubg = np.concatenate([np.tile(model.hi, K - 1)] + ge_hi)
    f = ca.sum1(ca.DM(sT) * x[:n_c - 1]) / float(np.sum(sT))

    # ---- bounds (fixed points, zero speeds, joint speed and acceleration limits)
    inf = np.inf
    lbX, ubX = np.full((n, K), -inf), np.full((n, K), inf)
    if position_limits:
        if prob.robot.position_lower is not None:
            lbX = np.maximum(lbX, np.asarray(prob.robot.position_lower, dtype=float)[:, None])
        if prob.robot.position_upper is not None:
            ubX = np.minimum(ubX, np.asarray(prob.robot.position_upper, dtype=float)[:, None])
    lbX[:, ::M] = ubX[:, ::M] = points.T
    lbV, ubV = np.full((n, K), -inf), np.full((n, K), inf)
    if lim.velocity is not None:
        vlo, vhi = (np.asarray(v, dtype=float)[:, None] for v in lim.velocity)
        lbV, ubV = np.broadcast_to(vlo, (n, K)).copy(), np.broadcast_to(vhi, (n, K)).copy()
    for i in np.flatnonzero(target == 0):
        lbV[:, i * M] = ubV[:, i * M] = 0.0
    lbU, ubU = np.full((n, n_u), -inf), np.full((n, n_u), inf)
    if lim.acceleration is not None:
        alo, ahi = (np.asarray(v, dtype=float)[:, None] for v in lim.acceleration)
        lbU, ubU = np.broadcast_to(alo, (n, n_u)).copy(), np.broadcast_to(ahi, (n, n_u)).copy()

    def flat(a):  # column-major, as casadi's reshape of an (n, K) block
        return np.asarray(a, dtype=float).ravel(order="F")

    sVc, sUc = sV[:, None], sU[:, None]
    lbx = np.concatenate([np.full(n_c - 1, _MIN_PHASE) / sT, flat(lbX), flat(lbV / sVc),
                          flat(lbU / sUc)])
    ubx = np.concatenate([np.full(n_c - 1, inf), flat(ubX), flat(ubV / sVc), flat(ubU / sUc)])
    x0 = np.concatenate([T0 / sT, flat(q0.T), flat(v0.T / sVc), flat(u0.T / sUc)])
    x0 = np.clip(x0, lbx, ubx)

    opts = {"ipopt.tol": float(tol), "ipopt.max_iter": int(max_iter),
            "ipopt.constr_viol_tol": float(tol) / 100, "ipopt.linear_solver": "mumps",
            "ipopt.hessian_approximation": "exact", "ipopt.print_level": 0,
            "ipopt.sb": "yes", "print_time": False}
    if derivatives == "structured":
        opts.update(_structured_derivatives(ca, model, x, g, g_extra, Y, HS, SC, gidx))
    for key, val in (ipopt_options or {}).items():
        opts[key if "." in key else f"ipopt.{key}"] = val
    solver = ca.nlpsol("free_path_ocp", "ipopt", {"x": x, "f": f, "g": g}, opts)
    build_time = time.perf_counter() - t_build
    t0 = time.perf_counter()
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    solve_time = time.perf_counter() - t0
    stats = solver.stats()
    ipopt_status = str(stats.get("return_status", "unknown"))
    status = _STATUS.get(ipopt_status, "solver_error")

    # ---- unpack
    zs = np.asarray(sol["x"], dtype=float).ravel()
    Tsol = zs[:oX] * sT
    Xs = zs[oX:oV].reshape((n, K), order="F").T.copy()
    Vs = zs[oV:oU].reshape((n, K), order="F").T * sV
    Us = zs[oU:nz].reshape((n, n_u), order="F").T * sU
    knot_times = np.concatenate([[0.0], np.cumsum(Tsol)])
    qdd = np.vstack([Us, Us[-1:]]) if scheme == "constant" else Us.copy()
    return OcpResult(
        status=status, duration=float(knot_times[-1]), knot_times=knot_times,
        t=_node_times(knot_times, M), q=Xs, qd=Vs, qdd=qdd,
        tau=prob.robot.inverse_dynamics(Xs, Vs, qdd), controls=Us,
        iterations=int(stats.get("iter_count", -1)), solve_time=solve_time,
        build_time=build_time, n_per_phase=M, scheme=scheme, ipopt_status=ipopt_status,
        order=order, points=points, warm_start=ws_name, problem=prob,
        extra={"n_variables": int(nz), "n_constraints": int(g.shape[0]), "n_check": n_check,
               "jit": bool(jit), "derivatives": derivatives})


def _warm_start(prob, order, configs, points, M, warm_start, n_grid):
    """Initial (knot times, q, qd, qdd at the nodes, description)."""
    if isinstance(warm_start, str):
        if warm_start == "hermite":
            par = prob.evaluate(order, n_grid=n_grid, configs=configs)
            if par.success:
                return (*_guess_from_parameterization(par, M), "hermite")
            return (*_guess_linear(points, M), f"linear (hermite: {par.status})")
        if warm_start == "linear":
            return (*_guess_linear(points, M), "linear")
        raise ProblemError(
            f"warm_start: unknown value {warm_start!r}; choose 'hermite', 'linear', an "
            "OcpResult or a Parameterization")
    if isinstance(warm_start, OcpResult):
        if not (np.array_equal(warm_start.order, order)
                and np.array_equal(warm_start.points, points)):
            raise ProblemError("warm_start: an OcpResult of a different order or configuration")
        return (*_guess_from_result(warm_start, M), f"ocp M={warm_start.n_per_phase}")
    if isinstance(warm_start, Parameterization):
        if not warm_start.success:
            raise ProblemError(
                f"warm_start: the Parameterization has status {warm_start.status!r}")
        if not np.allclose(warm_start.timing.path.points, points):
            raise ProblemError("warm_start: a Parameterization of a different order")
        return (*_guess_from_parameterization(warm_start, M), "hermite (given)")
    raise ProblemError(
        f"warm_start: expected 'hermite', 'linear', an OcpResult or a Parameterization, got "
        f"{type(warm_start).__name__}")


#: nominal convergence order of T in M per scheme (measured: see validation/ocp_reference.md)
SCHEME_ORDER = {"constant": 1, "linear": 2}


def free_path_bound(prob: TraversalProblem, order, resolutions=(20, 40), *, configs=None,
                    warm_start="hermite", n_grid: int = 200, **options) -> dict:
    """The free-path OCP at several resolutions, with a discretization error estimate.

    The first resolution starts from ``warm_start``; each further one from the previous
    solution. ``error_estimate`` is ``|T(M_last) - T(M_prev)| / (r^p - 1)``, the Richardson
    estimate of the error of the finest T for the scheme's nominal order p
    (:data:`SCHEME_ORDER`: 1 for "constant", 2 for "linear") and resolution ratio r, and
    ``extrapolated`` the corresponding Richardson value. With three or more resolutions the
    observed order ``log((T1 - T2) / (T2 - T3)) / log r`` is added.

    Parameters
    ----------
    prob, order, configs : see :func:`free_path_ocp`
    resolutions : sequence of int
        Intervals per phase, increasing.
    warm_start : see :func:`free_path_ocp`
    n_grid : int
        toptour's grid for the Hermite time reported alongside (and the warm start).
    **options
        Passed to :func:`free_path_ocp` (``scheme``, ``tol``, ``jit``, ...).

    Returns
    -------
    dict
        ``resolutions``, ``durations`` (s; NaN where not solved), ``status``, ``iterations``,
        ``solve_time`` and ``build_time`` (s) per resolution; ``duration`` (the finest, s),
        ``error_estimate`` (s), ``extrapolated`` (s), ``observed_order`` (NaN with fewer
        than three resolutions), ``hermite`` (toptour's T on its Hermite path, s; None if
        infeasible); ``results`` the :class:`OcpResult` objects.
    """
    try:
        res_list = [int(m) for m in resolutions]
    except (TypeError, ValueError):
        raise ProblemError(f"resolutions: expected increasing integers, got {resolutions!r}"
                           ) from None
    if not res_list or any(b <= a for a, b in zip(res_list, res_list[1:], strict=False)) \
            or res_list[0] < 1:
        raise ProblemError(f"resolutions: expected increasing integers >= 1, got "
                           f"{resolutions!r}")
    order = check_order(order, prob.n_points)
    par = prob.evaluate(order, n_grid=n_grid, configs=configs)
    ws = par if (isinstance(warm_start, str) and warm_start == "hermite" and par.success) \
        else warm_start
    results = []
    for M in res_list:
        r = free_path_ocp(prob, order, M, configs=configs, warm_start=ws, n_grid=n_grid,
                          **options)
        results.append(r)
        if r.success:
            ws = r
    T = [r.duration if r.success else float("nan") for r in results]
    p = SCHEME_ORDER[options.get("scheme", "constant")]
    out = {
        "order": order.tolist(), "resolutions": res_list, "durations": T,
        "status": [r.status for r in results], "iterations": [r.iterations for r in results],
        "solve_time": [r.solve_time for r in results],
        "build_time": [r.build_time for r in results],
        "duration": T[-1], "hermite": par.duration if par.success else None,
        "nominal_order": p, "error_estimate": float("nan"), "extrapolated": float("nan"),
        "observed_order": float("nan"), "results": results,
    }
    if len(T) >= 2:
        r_ = res_list[-1] / res_list[-2]
        d = T[-2] - T[-1]
        out["error_estimate"] = abs(d) / (r_**p - 1)
        out["extrapolated"] = T[-1] - d / (r_**p - 1)
    if len(T) >= 3:
        d1, d2 = T[-3] - T[-2], T[-2] - T[-1]
        r1 = res_list[-2] / res_list[-3]
        if d2 != 0 and d1 / d2 > 0 and np.isclose(r1, res_list[-1] / res_list[-2]):
            out["observed_order"] = float(np.log(d1 / d2) / np.log(r1))
    return out
