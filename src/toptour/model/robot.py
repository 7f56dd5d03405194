"""The robot interface every inner solver reads (the bottom of the package: imports nothing of it).

A robot is known to toptour only through inverse dynamics, the tool position and the tool's
linear Jacobian; everything else (the path-dynamics coefficients m, c, g of the canonical form)
is derived from inverse dynamics.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


def as_rows(x, n: int, name: str = "q") -> tuple[np.ndarray, bool]:
    """Return ``x`` as a ``(K, n)`` float array and whether the input was a single row."""
    arr = np.asarray(x, dtype=float)
    single = arr.ndim == 1
    arr = np.atleast_2d(arr)
    if arr.ndim != 2 or arr.shape[1] != n:
        raise ValueError(f"{name}: expected shape (K, {n}) or ({n},), got {np.shape(x)}")
    return arr, single


class Robot(ABC):
    """Abstract manipulator model.

    Subclasses implement :meth:`inverse_dynamics`, :meth:`forward_kinematics` and
    :meth:`jacobian`, each vectorized over rows: joint arrays have shape ``(K, n)`` (or ``(n,)``
    for a single configuration, in which case the result drops the leading axis).

    Units: joint positions in rad (or m for prismatic joints), velocities in rad/s,
    accelerations in rad/s^2, torques in N·m, tool positions in m.
    """

    #: number of joints ``n``
    n_dof: int

    #: optional joint limits, each ``(n,)`` or ``None``: position bounds (rad), speed (rad/s),
    #: effort (N·m). Read by problem builders as defaults.
    position_lower: np.ndarray | None = None
    position_upper: np.ndarray | None = None
    velocity_limit: np.ndarray | None = None
    effort_limit: np.ndarray | None = None
    #: optional bool ``(n,)``: which joints are revolute (numerical IK may shift them by 2 pi)
    revolute: np.ndarray | None = None
    #: optional joint names, ``n`` strings (for trajectory files and messages)
    joint_names: tuple[str, ...] | None = None

    def joint_label(self, j: int) -> str:
        """Name of joint ``j`` (its URDF name, or ``"q{j+1}"``)."""
        names = self.joint_names
        return names[j] if names is not None and j < len(names) else f"q{j + 1}"

    def describe(self) -> dict:
        """What decides this robot's dynamics and kinematics, as plain python (for problem
        keys of result stores). The default pickles the robot; subclasses say it exactly."""
        import hashlib
        import pickle

        blob = pickle.dumps(self)
        return {"type": f"{type(self).__module__}.{type(self).__qualname__}",
                "pickle_sha256": hashlib.sha256(blob).hexdigest()}

    @abstractmethod
    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Joint torques ``tau = M(q) qdd + C(q, qd) qd + G(q)``, shape ``(K, n)`` in N·m."""

    @abstractmethod
    def forward_kinematics(self, q) -> np.ndarray:
        """Tool position, shape ``(K, d)`` in m (``d`` = 2 for planar robots, 3 otherwise)."""

    @abstractmethod
    def jacobian(self, q) -> np.ndarray:
        """Linear Jacobian of the tool position, shape ``(K, d, n)`` (m/rad)."""

    def path_dynamics(self, q, dq, ddq) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Coefficients of ``tau = m(s) b + c(s) a + g(s)`` along a path.

        With ``a = sdot^2`` and ``b = sddot``, ``qd = q' sdot`` and
        ``qdd = q' b + q'' a``, so for dynamics affine in ``qdd`` and quadratic in ``qd``::

            g = ID(q, 0, 0),   m = ID(q, 0, q') - g,   c = ID(q, q', q'') - g.

        Parameters
        ----------
        q, dq, ddq : array, shape (K, n)
            Path position q(s) (rad), q'(s) (rad per unit s) and q''(s).

        Returns
        -------
        m, c, g : arrays, shape (K, n), in N·m (per unit b, per unit a, and absolute).
        """
        q = np.asarray(q, dtype=float)
        zero = np.zeros_like(q)
        g = self.inverse_dynamics(q, zero, zero)
        m = self.inverse_dynamics(q, zero, dq) - g
        c = self.inverse_dynamics(q, dq, ddq) - g
        return m, c, g

    def tool_velocity(self, q, qd) -> np.ndarray:
        """Tool linear velocity ``J(q) qd``, shape ``(K, d)`` in m/s."""
        q2, single = as_rows(q, self.n_dof)
        qd2, _ = as_rows(qd, self.n_dof, "qd")
        v = np.einsum("kdn,kn->kd", self.jacobian(q2), qd2)
        return v[0] if single else v
