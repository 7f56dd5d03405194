"""Path families through fixed joint points in a fixed order, with shape parameters theta.

Every path here is piecewise polynomial in the local variable ``t = s - s_i`` with one piece
per pair of consecutive task points, so that the knots of the path are exactly the task
points (what :class:`~toptour.timing.TimingProblem` reads for knot speeds) and the inner
grid can keep every knot. A piece joins ``P_i`` to ``P_{i+1}`` over ``u = t / h_i`` in [0, 1]
(``h_i = s_{i+1} - s_i``) and is the sum of

* the cubic Hermite piece with s-tangents ``r_i``, ``r_{i+1}`` (u-tangents ``h_i r_i``),
* for the C2 quintic, the quintic Hermite correction that also matches the second
  s-derivatives ``acc_i``, ``acc_{i+1}`` (shared by the two pieces at a point: q'' has no jump),
* a "bubble" ``u^2 (1 - u)^2 w_i(u)``, ``w_i`` of degree ``bubble - 4`` in the Bernstein basis
  (``bubble_coeffs[i, k]``, rad): it vanishes with its first derivative at both ends, so it
  changes the shape inside a segment without touching the points or the tangents (degree 5:
  free, one-sided q'' at both ends; degree 4: one free "via" bulge per segment).

The raw parameters ``theta_s`` in the s-frame are the interior knot positions
``s_1 .. s_{n_c-2}`` and the tangents (and accelerations, bubble coefficients). Each point's
parameters change only its two adjacent pieces and each bubble only its own piece; the dual
gradient (:mod:`toptour.shape.gradient`) exploits this locality. The optimiser's variables
``x`` map to ``theta_s`` through :meth:`Family.theta` (scaled, unconstrained); see
:class:`FamilySpec` for what each family frees.

Redundancy. T is invariant under a reparametrization of s, and on a grid with a fixed number
of intervals per piece (what the optimiser uses) the *discretized* T is exactly invariant
too: it depends on the geometric curve of each piece (its u-tangents ``h_{i-1} r_i`` and
``h_i r_i`` at the point, and the bubble) only. Counting: per interior point the geometry
has a tangent direction and two u-tangent magnitudes (``n + 1`` numbers), exactly what a
knot position plus an s-tangent vector gives (``1 + n``); so knots + free tangent vectors
are the full G1 piecewise-cubic freedom with no redundant direction, while knots + tangent
*magnitudes* leave the directions at the paper's finite-difference values.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._validate import as_float_array
from ..errors import ProblemError
from ..model.path import PiecewiseCubicPath, PolynomialPath, _check_points

KNOT_PRESETS = ("uniform", "chord", "centripetal")
TANGENT_MODES = ("fd", "magnitude", "joint", "free")


# -- paths --------------------------------------------------------------------------------------
def _bubble_basis(m: int) -> np.ndarray:
    """u-power coefficients of ``u^2 (1-u)^2 B_k^m(u)``, k = 0..m: shape (m + 1, m + 5)."""
    from math import comb

    base = np.array([0.0, 0.0, 1.0, -2.0, 1.0])  # u^2 (1 - u)^2
    out = np.zeros((m + 1, m + 5))
    for k in range(m + 1):
        # B_k^m(u) = C(m, k) u^k (1 - u)^(m - k)
        b = np.zeros(m + 1)
        for j in range(m - k + 1):
            b[k + j] = comb(m, k) * comb(m - k, j) * (-1) ** j
        out[k] = np.convolve(base, b)
    return out


def build_path(points, knots, tangents, accel=None, bubble_coeffs=None) -> PiecewiseCubicPath:
    """The path through ``points`` with the given shape parameters.

    Parameters
    ----------
    points : array (n_c, n)
        Joint points (rad) in visiting order.
    knots : array (n_c,)
        0 = knots[0] < ... < knots[-1] = 1.
    tangents : array (n_c, n)
        q'(s_i) (rad per unit s).
    accel : array (n_c, n), optional
        q''(s_i) (rad per unit s^2), shared by both pieces at a point (a C2 quintic path).
    bubble_coeffs : array (n_c - 1, m + 1, n), optional
        Bernstein coefficients (rad) of ``w_i`` in the bubble ``u^2 (1-u)^2 w_i(u)``.

    Returns
    -------
    PiecewiseCubicPath (degree 3) or PolynomialPath (higher degree)
    """
    Q = np.asarray(points, dtype=float)
    s = np.asarray(knots, dtype=float)
    r = np.asarray(tangents, dtype=float)
    h = np.diff(s)[:, None]
    P0, P1 = Q[:-1], Q[1:]
    m0, m1 = h * r[:-1], h * r[1:]  # u-tangents
    if accel is None:
        cu = [P0, m0, -3 * P0 - 2 * m0 + 3 * P1 - m1, 2 * P0 + m0 - 2 * P1 + m1]
    else:
        acc = np.asarray(accel, dtype=float)
        A0, A1 = h**2 * acc[:-1], h**2 * acc[1:]
        e0 = P1 - P0 - m0 - 0.5 * A0
        e1 = m1 - m0 - A0
        e2 = A1 - A0
        cu = [P0, m0, 0.5 * A0, 10 * e0 - 4 * e1 + 0.5 * e2, -15 * e0 + 7 * e1 - e2,
              6 * e0 - 3 * e1 + 0.5 * e2]
    cu = np.stack(cu, axis=1)  # (n_seg, deg + 1, n) in powers of u
    if bubble_coeffs is not None:
        W = np.asarray(bubble_coeffs, dtype=float)
        basis = _bubble_basis(W.shape[1] - 1)  # (m + 1, m + 5)
        bub = np.einsum("kj,ikn->ijn", basis, W)
        deg = max(cu.shape[1], bub.shape[1])
        full = np.zeros((cu.shape[0], deg, cu.shape[2]))
        full[:, : cu.shape[1]] += cu
        full[:, : bub.shape[1]] += bub
        cu = full
    powers = np.arange(cu.shape[1])
    coeffs = cu / h[:, :, None] ** powers[None, :, None]  # u^j = t^j / h^j
    cls = PiecewiseCubicPath if coeffs.shape[1] == 4 else PolynomialPath
    return cls(knots=s, points=Q, coeffs=np.ascontiguousarray(coeffs))


def preset_knots(points, preset: str) -> np.ndarray:
    """Knots (n_c,) of a preset: "uniform" (the paper), "chord" (joint-space distance between
    consecutive points) or "centripetal" (its square root)."""
    Q = np.asarray(points, dtype=float)
    if preset == "uniform":
        return np.linspace(0.0, 1.0, Q.shape[0])
    if preset not in KNOT_PRESETS:
        raise ProblemError(f"shape: unknown knot preset {preset!r}; choose one of "
                           f"{list(KNOT_PRESETS)}")
    d = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    if preset == "centripetal":
        d = np.sqrt(d)
    s = np.concatenate([[0.0], np.cumsum(d)])
    s /= s[-1]
    s[-1] = 1.0
    return s


def fd_tangents(points, knots) -> np.ndarray:
    """The paper's eq. (7) tangents (n_c, n): mean of the adjacent slopes, one-sided at ends."""
    Q = np.asarray(points, dtype=float)
    h = np.diff(np.asarray(knots, dtype=float))[:, None]
    slope = np.diff(Q, axis=0) / h
    r = np.empty_like(Q)
    r[0], r[-1] = slope[0], slope[-1]
    r[1:-1] = 0.5 * (slope[1:] + slope[:-1])
    return r


# -- families -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class FamilySpec:
    """Which shape parameters a family frees.

    Attributes
    ----------
    knots : {"fixed", "free"}
        Free: the interior knot positions (through a softmax of the spacings).
    tangents : {"fd", "magnitude", "joint", "free"}
        "fd": the paper's finite differences of the (possibly free) knots; "magnitude": the
        fd direction times a free positive scale per point; "joint": a free positive scale
        per point and joint; "free": the whole tangent vector at every point (the ends too).
    c2 : bool
        A C2 quintic: the second derivative at every point is free and shared by both
        pieces (q'' continuous at the knots).
    bubble : int
        0, or the degree (>= 4) of the bubble added to every piece (free coefficients).
    init : {"uniform", "chord", "centripetal"}
        Knot preset of the starting path (tangents start at its fd values, accelerations
        at the mean of the starting cubic's one-sided q'', bubbles at zero).
    """

    knots: str = "free"
    tangents: str = "free"
    c2: bool = False
    bubble: int = 0
    init: str = "uniform"

    def __post_init__(self):
        if self.knots not in ("fixed", "free"):
            raise ProblemError(f"family.knots: must be 'fixed' or 'free', got {self.knots!r}")
        if self.tangents not in TANGENT_MODES:
            raise ProblemError(f"family.tangents: must be one of {list(TANGENT_MODES)}, got "
                               f"{self.tangents!r}")
        if self.init not in KNOT_PRESETS:
            raise ProblemError(f"family.init: must be one of {list(KNOT_PRESETS)}, got "
                               f"{self.init!r}")
        b = self.bubble
        if isinstance(b, bool) or not isinstance(b, (int, np.integer)) or (b != 0 and b < 4):
            raise ProblemError(f"family.bubble: must be 0 or a degree >= 4, got {b!r}")
        if self.c2 and self.bubble:
            raise ProblemError("family: c2 and bubble are exclusive (a C2 quintic, or a C1 "
                               "path with free bubbles)")
        if self.c2 and self.tangents != "free":
            raise ProblemError("family: c2 needs tangents='free'")


#: named families, from the paper's path to the richest one measured
FAMILIES = {
    # restricted cubics (for comparison): knots only, tangent sizes only, ...
    "knots": FamilySpec(knots="free", tangents="fd"),
    "magnitude": FamilySpec(knots="free", tangents="magnitude"),
    "joint": FamilySpec(knots="free", tangents="joint"),
    "tangents": FamilySpec(knots="fixed", tangents="free"),
    # the full G1 piecewise cubic: knots and every tangent vector
    "cubic": FamilySpec(knots="free", tangents="free"),
    # C2 quintic Hermite: + a second derivative per point, shared by both pieces
    "quintic-c2": FamilySpec(knots="free", tangents="free", c2=True),
    # cubic + a bubble per piece: degree 4 (one bulge), 5 (free one-sided q'' at both
    # ends: the C1 quintic), 7
    "quartic": FamilySpec(knots="free", tangents="free", bubble=4),
    "quintic": FamilySpec(knots="free", tangents="free", bubble=5),
    "septic": FamilySpec(knots="free", tangents="free", bubble=7),
}

#: the default family (chosen by measurement: see docs/shape_research.md)
DEFAULT_FAMILY = "quintic"


def as_spec(family, init: str | None = None) -> FamilySpec:
    """A :class:`FamilySpec` from a name in :data:`FAMILIES` or a spec itself."""
    if isinstance(family, FamilySpec):
        spec = family
    elif isinstance(family, str) and family in FAMILIES:
        spec = FAMILIES[family]
    else:
        raise ProblemError(f"family: unknown family {family!r}; choose one of "
                           f"{sorted(FAMILIES)} or pass a FamilySpec")
    return spec if init is None else replace(spec, init=init)


@dataclass(frozen=True)
class Theta:
    """Shape parameters in the s-frame.

    Attributes
    ----------
    knots : (n_c,); tangents : (n_c, n) rad per unit s; accel : (n_c, n) or None, rad per
    unit s^2; bubble : (n_c - 1, m + 1, n) or None, rad.
    """

    knots: np.ndarray
    tangents: np.ndarray
    accel: np.ndarray | None = None
    bubble: np.ndarray | None = None

    def flat(self) -> np.ndarray:
        parts = [self.knots[1:-1], self.tangents.ravel()]
        if self.accel is not None:
            parts.append(self.accel.ravel())
        if self.bubble is not None:
            parts.append(self.bubble.ravel())
        return np.concatenate(parts)


class Family:
    """One family of paths through ``points`` (fixed order): optimiser variables ``x`` ->
    s-frame parameters :class:`Theta` -> path.

    Parameters
    ----------
    points : array (n_c, n)
        Joint points (rad) in visiting order.
    spec : FamilySpec or str

    The variables ``x`` are scaled to be of order one: knot logits (``h = softmax(x)``),
    tangents in units of ``c_i / hbar_i`` (``hbar_i`` the mean spacing beside point i, so a
    knot move alone changes the ratio of the two u-tangents, not their size), accelerations in
    units of ``c_i / hbar_i^2`` and bubbles in units of the piece's chord (rad), with ``c_i``
    the starting u-tangent size.
    """

    def __init__(self, points, spec="cubic"):
        self.points = _check_points(points)
        self.spec = as_spec(spec)
        Q = self.points
        n_c, n = Q.shape
        if n_c < 3 and self.spec.knots == "free":
            self.spec = replace(self.spec, knots="fixed")
        self.n_c, self.n = n_c, n
        self.knots0 = preset_knots(Q, self.spec.init)
        r0 = fd_tangents(Q, self.knots0)
        hbar0 = self._hbar(self.knots0)
        self.chord = np.linalg.norm(np.diff(Q, axis=0), axis=1)  # (n_seg,)
        mag = np.linalg.norm(r0, axis=1) * hbar0
        self.tscale = np.where(mag > 0, mag, np.maximum(self.chord.max(), 1e-9))  # (n_c,)
        self.r0 = r0
        parts = []
        self.sl = {}

        def add(name, x):
            start = sum(p.size for p in parts)
            parts.append(np.ravel(x))
            self.sl[name] = slice(start, start + np.size(x))

        if self.spec.knots == "free":
            add("knots", np.log(np.diff(self.knots0)))
        if self.spec.tangents == "free":
            add("tangents", r0 * hbar0[:, None] / self.tscale[:, None])
        elif self.spec.tangents == "magnitude":
            add("tangents", np.zeros(n_c))
        elif self.spec.tangents == "joint":
            add("tangents", np.zeros((n_c, n)))
        if self.spec.c2:
            cub = build_path(Q, self.knots0, r0)
            _, _, right = cub.evaluate(self.knots0, segment=np.minimum(np.arange(n_c), n_c - 2))
            _, _, left = cub.evaluate(self.knots0, segment=np.maximum(np.arange(n_c) - 1, 0))
            acc0 = 0.5 * (left + right)
            add("accel", acc0 * hbar0[:, None] ** 2 / self.tscale[:, None])
        if self.spec.bubble:
            m = self.spec.bubble - 4
            add("bubble", np.zeros((n_c - 1, m + 1, n)))
        self.x0 = np.concatenate(parts) if parts else np.zeros(0)

    @staticmethod
    def _hbar(knots) -> np.ndarray:
        h = np.diff(knots)
        hb = np.empty(h.size + 1)
        hb[0], hb[-1] = h[0], h[-1]
        hb[1:-1] = 0.5 * (h[1:] + h[:-1])
        return hb

    @property
    def n_params(self) -> int:
        return self.x0.size

    @property
    def has_accel(self) -> bool:
        return self.spec.c2

    @property
    def bubble_shape(self):
        if not self.spec.bubble:
            return None
        return (self.n_c - 1, self.spec.bubble - 3, self.n)

    def knots(self, x) -> np.ndarray:
        if self.spec.knots == "fixed":
            return self.knots0
        eta = x[self.sl["knots"]]
        w = np.exp(eta - eta.max())
        s = np.concatenate([[0.0], np.cumsum(w)])
        s = s / s[-1]
        s[-1] = 1.0
        return s

    def theta(self, x) -> Theta:
        """s-frame parameters of the variables ``x`` (n_params,); non-finite where ``x`` is
        degenerate (a knot spacing underflows to zero), which callers reject."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return self._theta(np.asarray(x, dtype=float))

    def _theta(self, x) -> Theta:
        s = self.knots(x)
        hbar = self._hbar(s)
        mode = self.spec.tangents
        if mode == "free":
            r = x[self.sl["tangents"]].reshape(self.n_c, self.n) * (self.tscale / hbar)[:, None]
        else:
            r = fd_tangents(self.points, s)
            if mode == "magnitude":
                r = r * np.exp(x[self.sl["tangents"]])[:, None]
            elif mode == "joint":
                r = r * np.exp(x[self.sl["tangents"]].reshape(self.n_c, self.n))
        acc = None
        if self.spec.c2:
            acc = (x[self.sl["accel"]].reshape(self.n_c, self.n)
                   * (self.tscale / hbar**2)[:, None])
        bub = None
        if self.spec.bubble:
            bub = x[self.sl["bubble"]].reshape(self.bubble_shape) * self.chord[:, None, None]
        return Theta(knots=s, tangents=r, accel=acc, bubble=bub)

    def path_of(self, theta: Theta) -> PiecewiseCubicPath:
        return build_path(self.points, theta.knots, theta.tangents, theta.accel, theta.bubble)

    def path(self, x) -> PiecewiseCubicPath:
        return self.path_of(self.theta(x))

    def x_of(self, theta: Theta) -> np.ndarray:
        """The variables of ``theta`` (inverse of :meth:`theta`; tangents "free" only, or
        the knot block alone)."""
        x = np.zeros(self.n_params)
        hbar = self._hbar(theta.knots)
        if "knots" in self.sl:
            x[self.sl["knots"]] = np.log(np.diff(theta.knots))
        if self.spec.tangents == "free":
            x[self.sl["tangents"]] = (theta.tangents * (hbar / self.tscale)[:, None]).ravel()
        elif "tangents" in self.sl:
            raise ProblemError("x_of: tangents are not free in this family")
        if self.spec.c2:
            x[self.sl["accel"]] = (theta.accel * (hbar**2 / self.tscale)[:, None]).ravel()
        if self.spec.bubble:
            x[self.sl["bubble"]] = (theta.bubble / self.chord[:, None, None]).ravel()
        return x

    @property
    def theta_steps(self) -> bool:
        """Whether steps can be taken in theta_s itself (every free block is all of it)."""
        return self.spec.tangents == "free"

    def unflatten(self, flat) -> Theta:
        """:class:`Theta` from the layout of :meth:`Theta.flat`."""
        n_c, n = self.n_c, self.n
        flat = np.asarray(flat, dtype=float)
        i = n_c - 2
        knots = np.concatenate([[0.0], flat[:i], [1.0]])
        r = flat[i:i + n_c * n].reshape(n_c, n)
        i += n_c * n
        acc = bub = None
        if self.spec.c2:
            acc = flat[i:i + n_c * n].reshape(n_c, n)
            i += n_c * n
        if self.spec.bubble:
            size = int(np.prod(self.bubble_shape))
            bub = flat[i:i + size].reshape(self.bubble_shape)
        return Theta(knots=knots, tangents=r, accel=acc, bubble=bub)

    def jacobian(self, x, step: float = 1e-6) -> np.ndarray:
        """d theta_s / dx, shape (len(theta.flat()), n_params), by central differences of the
        (cheap, smooth) map :meth:`theta`."""
        x = np.asarray(x, dtype=float)
        cols = []
        for j in range(x.size):
            e = np.zeros_like(x)
            e[j] = step
            cols.append((self.theta(x + e).flat() - self.theta(x - e).flat()) / (2 * step))
        return np.column_stack(cols) if cols else np.zeros((self.theta(x).flat().size, 0))

    def free_kinds(self) -> dict[str, bool]:
        """Which blocks of theta_s move with x (the gradient needs only those)."""
        return {"knots": self.spec.knots == "free",
                "tangents": self.spec.tangents != "fd" or self.spec.knots == "free",
                "accel": self.spec.c2, "bubble": bool(self.spec.bubble)}

    def shrink(self, x, factor: float) -> np.ndarray:
        """Variables with the tangents, accelerations and bubbles scaled by ``factor``
        (towards the monotone piece, which stays inside any joint box holding the points)."""
        x = np.array(x, dtype=float)
        mode = self.spec.tangents
        if mode == "free":
            x[self.sl["tangents"]] *= factor
        elif mode in ("magnitude", "joint"):
            x[self.sl["tangents"]] += np.log(factor)
        for name in ("accel", "bubble"):
            if name in self.sl:
                x[self.sl[name]] *= factor
        return x


def position_violation(path, lower, upper, n_per_segment: int = 128) -> float:
    """An upper bound (rad) on the excess of q(s) over the joint box anywhere on the path;
    <= 0 proves the path inside.

    Each piece is sampled at ``n_per_segment + 1`` points; between two samples a joint can
    exceed the larger sample by at most ``B dt^2 / 8`` (at an interior maximum q' = 0, and
    the nearest sample is within dt / 2), with ``B = sum_j j (j - 1) |c_j| h^(j - 2)`` a bound
    on |q''| over the piece from its coefficients. ``lower``/``upper`` (n,) or None.
    """
    if lower is None and upper is None:
        return -np.inf
    m = int(n_per_segment)
    u = np.linspace(0.0, 1.0, m + 1)
    k = path.knots
    h = np.diff(k)
    seg = np.repeat(np.arange(path.n_segments), u.size)
    s = (k[:-1, None] + h[:, None] * u[None, :]).ravel()
    q = path.evaluate(np.clip(s, 0.0, 1.0), segment=seg)[0].reshape(path.n_segments, u.size, -1)
    c = np.abs(path.coeffs)  # (n_seg, d + 1, n)
    j = np.arange(c.shape[1])
    w = (j * (j - 1))[None, :] * h[:, None] ** np.maximum(j - 2, 0)[None, :]  # (n_seg, d+1)
    B = np.einsum("ij,ijn->in", w, c)  # (n_seg, n) bound on |q''|
    slack = B * (h[:, None] / m) ** 2 / 8.0
    worst = -np.inf
    if upper is not None:
        up = as_float_array("position_upper", upper, allow_inf=True)
        worst = max(worst, float(np.max(q.max(axis=1) + slack - up)))
    if lower is not None:
        lo = as_float_array("position_lower", lower, allow_inf=True)
        worst = max(worst, float(np.max(lo - q.min(axis=1) + slack)))
    return worst
