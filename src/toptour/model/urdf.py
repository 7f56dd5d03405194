"""Any serial robot described by a URDF file, through pinocchio (optional extra ``[urdf]``).

:class:`UrdfRobot` reads a URDF with pinocchio (PyPI package ``pin``) and gives toptour's
:class:`~toptour.robots.Robot` interface:

* inverse dynamics by pinocchio's RNEA, batched over the rows in C++ (``rneaInParallel``, one
  thread by default) when pinocchio has it, else a loop of ``pinocchio.rnea``;
* :meth:`UrdfRobot.path_dynamics` with the same three RNEA passes as the base class, each
  batched over the grid (measured the fastest way to get ``m, c, g``; see the method);
* forward kinematics, the tool pose and the tool Jacobian (linear and angular) computed in
  numpy, vectorized over rows, from pinocchio's kinematic tree (joint placements and joint
  axes), so that no Python loop runs per grid point; tests check them against pinocchio's
  ``framesForwardKinematics`` and ``computeFrameJacobian``;
* joint position, velocity and effort limits from the URDF as the defaults of a
  :class:`~toptour.TraversalProblem` (overridable here or in the problem);
* locked joints (``locked_joints={"name": value}``): pinocchio's ``buildReducedModel`` makes
  them fixed at their value (a gripper's fingers), so neither the IK nor the timing moves them;
* no silent tool frame: without ``tool_frame`` the URDF must have exactly one leaf frame moved
  by a joint (a link with no child), else the error lists the candidates.

:func:`example_robot_urdf` finds the URDFs of the PyPI package ``example-robot-data`` (the
optional extra ``[robots]``: Panda, UR5, Kinova Jaco2, ...).

Joints: revolute, continuous and prismatic (1-DoF joints with a fixed axis, pinocchio's
``JointModelR*``, ``JointModelRUB*``, ``JointModelP*`` and their unaligned forms); fixed joints
become frames. The joint coordinate of a continuous joint is its angle (rad), even though
pinocchio stores it as (cos, sin). Friction, damping and motor (rotor) inertia are not modelled.

Units: SI throughout (rad, rad/s, rad/s^2, m, N·m, kg).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._validate import as_float_array
from ..errors import ProblemError, SolverError
from . import _chain
from .robot import Robot, as_rows

#: URDF limit values at or above this are read as "no limit" (pinocchio's "unset" values)
_NO_LIMIT = 1e300


def _pinocchio():
    """Import pinocchio, or explain how to get it."""
    try:
        import pinocchio
    except ImportError as exc:
        raise SolverError(
            "Robot.from_urdf needs pinocchio, which is not installed: install the [urdf] extra, "
            "pip install 'toptour[urdf]' (PyPI package 'pin') "
            f"({exc})") from None
    return pinocchio


def read_urdf(source) -> str:
    """URDF text from a path or from the XML itself.

    Parameters
    ----------
    source : str or os.PathLike
        A path to a ``.urdf`` file, or a string holding the XML (recognised by ``<robot``).
    """
    if isinstance(source, str) and "<robot" in source:
        return source
    if not isinstance(source, (str, Path)) and not hasattr(source, "__fspath__"):
        raise ProblemError(
            f"urdf: expected a file path or URDF XML text, got {type(source).__name__}")
    path = Path(source)
    if path.is_dir():
        raise ProblemError(f"urdf: {str(path)!r} is a directory, not a URDF file")
    if not path.is_file():
        raise ProblemError(f"urdf: no such file {str(path)!r}")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ProblemError(f"urdf: {str(path)!r} is not UTF-8 text (byte {exc.start})") from None


def _quiet_parse(build, text):
    """Run pinocchio's URDF parser with the C++ library's own stderr lines captured (they
    would print before toptour's error); returns (model, what the parser printed)."""
    import os
    import sys
    import tempfile

    sys.stderr.flush()
    with tempfile.TemporaryFile() as tmp:
        saved = os.dup(2)
        os.dup2(tmp.fileno(), 2)
        try:
            try:
                model, exc = build(text), None
            except Exception as e:  # noqa: BLE001 - pinocchio raises plain exceptions
                model, exc = None, e
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        printed = tmp.read().decode("utf-8", "replace").strip()
    if exc is not None:
        detail = f"; the parser said: {printed}" if printed else ""
        raise ProblemError(f"urdf: pinocchio could not parse it: {exc}{detail}") from None
    return model


def _leaves(model) -> list[str]:
    """Names of the frames no other frame hangs from (leaves of the kinematic tree)."""
    parents = {int(f.parentFrame) for i, f in enumerate(model.frames) if int(f.parentFrame) != i}
    return [f.name for i, f in enumerate(model.frames) if i > 0 and i not in parents]


def _lock(pin, model, locked):
    """The model with ``locked`` joints (name -> value) fixed, by ``buildReducedModel``."""
    if not isinstance(locked, dict):
        raise ProblemError(f"locked_joints: expected a mapping of joint name to value, got "
                           f"{type(locked).__name__} {locked!r}")
    names = list(model.names[1:])
    q_ref = np.array(pin.neutral(model), dtype=float)
    ids, values = [], {}
    for name, value in locked.items():
        if not isinstance(name, str) or name not in names:
            raise ProblemError(f"locked_joints: the URDF has no joint {name!r}; its joints are "
                               f"{names}")
        v = as_float_array(f"locked_joints[{name!r}]", value)
        if v.ndim != 0:
            raise ProblemError(f"locked_joints[{name!r}]: expected one number (rad or m), got "
                               f"{value!r}")
        jid = int(model.getJointId(name))
        joint = model.joints[jid]
        iq = joint.idx_q
        x = float(v)
        if joint.nq == 2:  # continuous: (cos, sin)
            q_ref[iq], q_ref[iq + 1] = np.cos(x), np.sin(x)
        else:
            lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
            if lo < hi and not lo - 1e-12 <= x <= hi + 1e-12:
                raise ProblemError(f"locked_joints[{name!r}] = {x} is outside the joint's "
                                   f"limits [{lo}, {hi}]")
            q_ref[iq] = x
        ids.append(jid)
        values[name] = x
    if len(ids) == len(names):
        raise ProblemError("locked_joints: locks every joint; the robot would not move")
    return pin.buildReducedModel(model, sorted(ids), q_ref), values


#: URDFs of the PyPI package example-robot-data, by short name (paths under its robots/)
EXAMPLE_ROBOTS = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur5_limited": "ur_description/urdf/ur5_joint_limited_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
}


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of the installed PyPI package ``example-robot-data``.

    The wheel ships no Python module, only data (under ``cmeel.prefix/share``); it is found
    through the package's installed files.
    """
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise SolverError("example-robot-data is not installed: pip install "
                          "'toptour[robots]' (PyPI package 'example-robot-data')") from None
    for rel in ("cmeel.prefix/share/example-robot-data/robots",
                "share/example-robot-data/robots"):
        path = Path(dist.locate_file(rel))
        if path.is_dir():
            return path
    raise SolverError("example-robot-data is installed, but its robots folder was not found")


def example_robot_urdf(name: str) -> Path:
    """Path of a URDF shipped by ``example-robot-data``: a short name (``"panda"``, ``"ur5"``,
    ``"kinova"``, see :data:`EXAMPLE_ROBOTS`) or a path under its ``robots`` folder."""
    rel = EXAMPLE_ROBOTS.get(name, name)
    path = example_robot_data_dir() / rel
    if not path.is_file():
        raise ProblemError(f"example-robot-data: no URDF {name!r} (looked for {str(path)!r}); "
                           f"short names: {sorted(EXAMPLE_ROBOTS)}")
    return path


def _rodrigues(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations by ``angle`` (K,) about the unit ``axis`` (3,): shape (K, 3, 3)."""
    ux = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                   [-axis[1], axis[0], 0.0]])
    s = np.sin(angle)[:, None, None]
    c = np.cos(angle)[:, None, None]
    return np.eye(3) + s * ux + (1.0 - c) * (ux @ ux)


class UrdfRobot(Robot):
    """A robot read from a URDF by pinocchio; see the module docstring.

    Parameters
    ----------
    urdf : str
        The URDF XML text (use :meth:`Robot.from_urdf` to read a file).
    tool_frame : str, optional
        Name of the frame (a link, or a joint) whose origin is the tool point. Default: the
        URDF's leaf frame (a link with no child, moved by a joint) if it has exactly one;
        with several (a gripper's fingers beside the flange), the error lists them.
    locked_joints : dict of str -> float, optional
        Joints held fixed at the given value (rad or m), removed from the model by pinocchio's
        ``buildReducedModel``: the robot has ``n - len(locked_joints)`` joints, and its
        inverse dynamics equal the full model's with the locked joints at their values (and
        zero velocity and acceleration). A value outside the joint's limits is refused.
    gravity : array (3,), optional
        Gravity in the base frame (m/s^2). Default: pinocchio's ``(0, 0, -9.81)``.
    position_lower, position_upper, velocity_limit, effort_limit : array (n,), optional
        Override the URDF's joint limits (rad or m, rad/s or m/s, N·m or N). A URDF value of
        zero, or no value, is read as "no limit" (``inf``); continuous joints have no
        position limits.
    n_threads : int
        Threads for pinocchio's batched RNEA (1: the search already runs orders in parallel).

    Attributes
    ----------
    model, data :
        The pinocchio model and data (rebuilt, not pickled).
    n_dof : int
        Number of joints (pinocchio's ``nv``).
    joint_names : tuple of str
    tool_frame : str
    revolute : bool array (n,)
        Which joints are revolute or continuous (their angles may be shifted by 2 pi).
    continuous : bool array (n,)
        Which joints are continuous (unbounded revolute).
    position_lower, position_upper, velocity_limit, effort_limit : arrays (n,)
        ``inf`` where there is no limit.
    """

    def __init__(self, urdf: str, tool_frame: str | None = None, *, locked_joints=None,
                 gravity=None, position_lower=None, position_upper=None, velocity_limit=None,
                 effort_limit=None, n_threads: int = 1):
        pin = _pinocchio()
        self._init_args = dict(urdf=urdf, tool_frame=tool_frame, locked_joints=locked_joints,
                               gravity=gravity, position_lower=position_lower,
                               position_upper=position_upper, velocity_limit=velocity_limit,
                               effort_limit=effort_limit, n_threads=n_threads)
        self.urdf = urdf
        model = _quiet_parse(pin.buildModelFromXML, urdf)
        self.locked_joints = {}
        leaves = _leaves(model)  # before any reduction (it rewires the locked joints' frames)
        if locked_joints:
            model, self.locked_joints = _lock(pin, model, locked_joints)
        self._leaves = [f for f in leaves if model.existFrame(f)
                        and int(model.frames[model.getFrameId(f)].parentJoint) > 0]
        if gravity is not None:
            gv = as_float_array("gravity", gravity, shape=(3,))
            model.gravity = pin.Motion(gv, np.zeros(3))
        self.model = model
        self.data = model.createData()
        self.n_dof = int(model.nv)
        if self.n_dof < 1:
            raise ProblemError("urdf: the robot has no moving joints")
        self.joint_names = tuple(model.names[1:])
        self.n_threads = int(n_threads)
        if self.n_threads < 1:
            raise ProblemError(f"n_threads: must be >= 1, got {n_threads}")
        self._read_joints(pin)
        self._set_tool_frame(pin, tool_frame)
        self._set_limits(position_lower, position_upper, velocity_limit, effort_limit)
        self._read_bodies()
        self._pool = None
        if hasattr(pin, "rneaInParallel") and hasattr(pin, "ModelPool"):
            self._pool = pin.ModelPool(model, self.n_threads)

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def from_urdf(cls, source, tool_frame: str | None = None, **options) -> UrdfRobot:
        """Read ``source`` (a path or the XML text); see the class parameters."""
        return cls(read_urdf(source), tool_frame, **options)

    def _read_joints(self, pin):
        """Per joint: type, axis in its own frame, placement in its parent; 1-DoF joints only."""
        model = self.model
        n = self.n_dof
        self.revolute = np.zeros(n, dtype=bool)
        self.continuous = np.zeros(n, dtype=bool)
        self._axis = np.zeros((model.njoints, 3))
        self._kind = [""] * model.njoints  # "R" revolute/continuous, "P" prismatic
        self._idx_q = np.zeros(model.njoints, dtype=int)
        self._idx_v = np.zeros(model.njoints, dtype=int)
        for j in range(1, model.njoints):
            joint = model.joints[j]
            name = model.names[j]
            if joint.nv != 1 or joint.nq not in (1, 2):
                raise ProblemError(
                    f"urdf: joint {name!r} is a {joint.shortname()} with {joint.nv} degrees of "
                    "freedom; only revolute, continuous and prismatic joints are supported")
            jdata = joint.createData()
            q0 = np.array([0.0]) if joint.nq == 1 else np.array([1.0, 0.0])
            joint.calc(jdata, q0)
            S = np.asarray(jdata.S, dtype=float).ravel()  # (linear, angular)
            lin, ang = S[:3], S[3:]
            if np.linalg.norm(lin) < 1e-12 and abs(np.linalg.norm(ang) - 1) < 1e-9:
                self._kind[j], self._axis[j] = "R", ang
            elif np.linalg.norm(ang) < 1e-12 and abs(np.linalg.norm(lin) - 1) < 1e-9:
                self._kind[j], self._axis[j] = "P", lin
            else:
                raise ProblemError(
                    f"urdf: joint {name!r} ({joint.shortname()}) is neither revolute nor "
                    "prismatic")
            self._idx_q[j], self._idx_v[j] = joint.idx_q, joint.idx_v
            if self._kind[j] == "R":
                self.revolute[joint.idx_v] = True
                self.continuous[joint.idx_v] = joint.nq == 2
        self._placement_R = np.array([np.asarray(model.jointPlacements[j].rotation)
                                      for j in range(model.njoints)])
        self._placement_p = np.array([np.asarray(model.jointPlacements[j].translation)
                                      for j in range(model.njoints)])

    def _read_bodies(self):
        """The arguments of the compiled path dynamics (:func:`toptour.model._chain.
        chain_path_dynamics`) when the whole model is one serial chain whose joint j moves
        coordinate j - 1 (every arm here: UR5, Panda, Jaco2, the six-axis example), else
        None (pinocchio's RNEA then)."""
        model = self.model
        js = range(1, model.njoints)
        serial = all(int(model.parents[j]) == j - 1 and int(self._idx_v[j]) == j - 1
                     for j in js)
        self._bodies = None
        if not (serial and _chain.HAVE_NUMBA):
            return
        c = np.ascontiguousarray
        self._bodies = (
            np.array([self._kind[j] == "R" for j in js]), c(self._axis[1:], dtype=float),
            c(self._placement_R[1:], dtype=float), c(self._placement_p[1:], dtype=float),
            np.array([float(model.inertias[j].mass) for j in js]),
            c([np.asarray(model.inertias[j].lever, dtype=float) for j in js]),
            c([np.asarray(model.inertias[j].inertia, dtype=float) for j in js]),
            c(np.asarray(model.armature, dtype=float).reshape(self.n_dof)),
            c(np.asarray(model.gravity.linear, dtype=float)))

    def leaf_frames(self) -> list[str]:
        """Frames with no child frame that some joint moves: the candidates for the tool."""
        return list(self._leaves)

    def _set_tool_frame(self, pin, tool_frame):
        model = self.model
        if tool_frame is None:
            leaves = self.leaf_frames()
            if len(leaves) != 1:
                raise ProblemError(
                    f"tool_frame: not given, and the URDF has {len(leaves)} leaf frames moved "
                    f"by its joints, {leaves}; name the one at the tool point (tool_frame=...)"
                    if leaves else "tool_frame: not given, and the URDF has no frame moved by "
                    "its joints")
            tool_frame = leaves[0]
        if not isinstance(tool_frame, str) or not model.existFrame(tool_frame):
            links = sorted({f.name for f in model.frames if f.type == pin.FrameType.BODY})
            raise ProblemError(
                f"tool_frame: the URDF has no frame {tool_frame!r}; its links are {links}")
        self.tool_frame = tool_frame
        self.tool_frame_id = int(model.getFrameId(tool_frame))
        frame = model.frames[self.tool_frame_id]
        parent = int(frame.parentJoint)
        self._tool_R = np.asarray(frame.placement.rotation, dtype=float).copy()
        self._tool_p = np.asarray(frame.placement.translation, dtype=float).copy()
        #: joints from the base to the tool frame's parent joint (pinocchio joint ids)
        self._chain = [int(j) for j in model.supports[parent] if j > 0]
        #: each chain joint's parent is the one before it (the compiled Jacobian's case)
        self._serial = all(int(model.parents[j]) == (self._chain[i - 1] if i else 0)
                           for i, j in enumerate(self._chain))
        #: the chain's joints as the compiled kernels (:mod:`toptour.model._chain`) take them
        c = self._chain
        self._chain_args = (self._idx_v[c], np.array([self._kind[j] == "R" for j in c]),
                            self._axis[c], self._placement_R[c], self._placement_p[c],
                            self._tool_p)

    def _set_limits(self, lower, upper, velocity, effort):
        model = self.model
        n = self.n_dof

        def clean(values):
            v = np.asarray(values, dtype=float).copy()
            v[~np.isfinite(v) | (np.abs(v) >= _NO_LIMIT)] = np.inf
            return v

        lo = np.full(n, -np.inf)
        hi = np.full(n, np.inf)
        mlo = np.asarray(model.lowerPositionLimit, dtype=float)
        mhi = np.asarray(model.upperPositionLimit, dtype=float)
        for j in range(1, model.njoints):
            iq, iv = self._idx_q[j], self._idx_v[j]
            if model.joints[j].nq == 1 and mlo[iq] < mhi[iq]:
                lo[iv] = -clean([-mlo[iq]])[0]
                hi[iv] = clean([mhi[iq]])[0]
        vel = clean(model.velocityLimit)
        eff = clean(model.effortLimit)
        vel[vel <= 0] = np.inf
        eff[eff <= 0] = np.inf
        overrides = {"position_lower": (lower, lo), "position_upper": (upper, hi),
                     "velocity_limit": (velocity, vel), "effort_limit": (effort, eff)}
        for name, (given, default) in overrides.items():
            value = default
            if given is not None:
                arr = as_float_array(name, given, allow_inf=True)
                value = np.broadcast_to(arr, (n,)).astype(float) if arr.ndim == 0 else arr
                if value.shape != (n,):
                    raise ProblemError(
                        f"{name}: expected a scalar or shape ({n},), got shape {arr.shape}")
            setattr(self, name, value)
        bad = np.flatnonzero(self.position_lower >= self.position_upper)
        if bad.size:
            j = int(bad[0])
            raise ProblemError(
                f"position_lower[{j}] = {self.position_lower[j]} must be below "
                f"position_upper[{j}] = {self.position_upper[j]}")
        for name in ("velocity_limit", "effort_limit"):
            v = getattr(self, name)
            bad = np.flatnonzero(v <= 0)
            if bad.size:
                raise ProblemError(f"{name}[{bad[0]}]: must be > 0, got {v[bad[0]]}")

    # -- pickling (the search evaluates orders in a process pool) -----------------------------
    def __getstate__(self):
        return dict(self._init_args)

    def __setstate__(self, state):
        self.__init__(**state)

    def describe(self) -> dict:
        """The URDF's content (hashed), the tool frame, gravity and every limit override."""
        import hashlib

        args = dict(self._init_args)
        urdf = args.pop("urdf")
        args.pop("n_threads", None)
        args.pop("locked_joints", None)
        plain = {k: (None if v is None else np.asarray(v, float).tolist())
                 for k, v in args.items() if k != "tool_frame"}
        out = {"type": "urdf", "urdf_sha256": hashlib.sha256(urdf.encode()).hexdigest(),
               "tool_frame": self.tool_frame, **plain}
        if self.locked_joints:
            out["locked_joints"] = {k: float(v) for k, v in sorted(self.locked_joints.items())}
        return out

    def __repr__(self):
        return (f"UrdfRobot({self.model.name!r}, n_dof={self.n_dof}, "
                f"tool_frame={self.tool_frame!r})")

    # -- configuration conversion -----------------------------------------------------------
    def to_pinocchio(self, q) -> np.ndarray:
        """Joint coordinates (K, n) as pinocchio configurations, shape (nq, K) (cos, sin for
        continuous joints)."""
        q = np.asarray(q, dtype=float)
        if self.model.nq == self.n_dof:
            return np.ascontiguousarray(q.T)
        out = np.empty((self.model.nq, q.shape[0]))
        for j in range(1, self.model.njoints):
            iq, iv = self._idx_q[j], self._idx_v[j]
            if self.model.joints[j].nq == 2:
                out[iq] = np.cos(q[:, iv])
                out[iq + 1] = np.sin(q[:, iv])
            else:
                out[iq] = q[:, iv]
        return out

    # -- dynamics ---------------------------------------------------------------------------
    def _rnea(self, q, qd, qdd) -> np.ndarray:
        """RNEA on rows (K, n) -> (K, n) N·m."""
        pin = _pinocchio()
        qp = self.to_pinocchio(q)
        if self._pool is not None and q.shape[0] > 1:
            tau = pin.rneaInParallel(self.n_threads, self._pool, qp,
                                     np.ascontiguousarray(qd.T), np.ascontiguousarray(qdd.T))
            return np.asarray(tau).T.reshape(q.shape)  # (K,) for one joint: make it (K, 1)
        model, data = self.model, self.data
        qpt = np.ascontiguousarray(qp.T)
        return np.array([pin.rnea(model, data, qpt[k], qd[k], qdd[k])
                         for k in range(q.shape[0])]).reshape(q.shape)

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Joint torques ``M(q) qdd + C(q, qd) qd + G(q)`` (N·m), shape ``(K, n)``.

        Parameters
        ----------
        q, qd, qdd : array, shape (K, n) or (n,)
            Joint positions (rad or m), velocities and accelerations.
        """
        q, single = as_rows(q, self.n_dof)
        qd, _ = as_rows(qd, self.n_dof, "qd")
        qdd, _ = as_rows(qdd, self.n_dof, "qdd")
        tau = self._rnea(q, qd, qdd)
        return tau[0] if single else tau

    def path_dynamics(self, q, dq, ddq):
        """``m, c, g`` of ``tau = m b + c a + g`` along a path, each (K, n) in N·m.

        A serial chain (every arm here) runs one compiled recursive Newton-Euler loop with
        the three passes on shared kinematics (:func:`toptour.model._chain.
        chain_path_dynamics`; equal to pinocchio's to 1e-12 relative, tested); otherwise
        three batched pinocchio RNEA passes, ``g = ID(q, 0, 0)``, ``m = ID(q, 0, q') - g``,
        ``c = ID(q, q', q'') - g`` (as the base class). On the six-axis example at 810 points
        (one order's scheme and certificate points at N = 200): 0.42 ms compiled, 1.84 ms by
        pinocchio's batched RNEA (measured earlier at 3000 points: batched 6.7 ms, a Python
        loop of three ``rnea`` calls per point 18 ms).
        """
        q, _ = as_rows(q, self.n_dof)
        dq, _ = as_rows(dq, self.n_dof, "dq")
        ddq, _ = as_rows(ddq, self.n_dof, "ddq")
        if self._bodies is not None:
            K = q.shape[0]
            m, c, g = np.empty((K, self.n_dof)), np.empty((K, self.n_dof)), np.empty(
                (K, self.n_dof))
            f = np.ascontiguousarray
            _chain.chain_path_dynamics(f(q, dtype=float), f(dq, dtype=float),
                                       f(ddq, dtype=float), *self._bodies, m, c, g)
            return m, c, g
        zero = np.zeros_like(q)
        g = self._rnea(q, zero, zero)
        m = self._rnea(q, zero, dq) - g
        c = self._rnea(q, dq, ddq) - g
        return m, c, g

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia ``M(q)`` (kg·m^2), shape ``(K, n, n)``, by pinocchio's CRBA."""
        pin = _pinocchio()
        q, single = as_rows(q, self.n_dof)
        qpt = np.ascontiguousarray(self.to_pinocchio(q).T)
        out = np.empty((q.shape[0], self.n_dof, self.n_dof))
        for k in range(q.shape[0]):
            M = np.array(pin.crba(self.model, self.data, qpt[k]))
            out[k] = np.triu(M) + np.triu(M, 1).T
        return out[0] if single else out

    # -- kinematics (numpy, vectorized over rows) ---------------------------------------------
    def _chain_poses(self, q):
        """World rotation (K, 3, 3) and origin (K, 3) of every chain joint after its motion."""
        K = q.shape[0]
        poses = {}
        parent_of = self.model.parents
        for j in self._chain:
            parent = int(parent_of[j])
            if parent > 0:
                R, p = poses[parent]
            else:
                R, p = np.broadcast_to(np.eye(3), (K, 3, 3)), np.zeros((K, 3))
            # placement of joint j in its parent, then the joint's own motion
            p = p + R @ self._placement_p[j]
            R = R @ self._placement_R[j]
            x = q[:, self._idx_v[j]]
            if self._kind[j] == "R":
                R = R @ _rodrigues(self._axis[j], x)
            else:
                p = p + (R @ self._axis[j]) * x[:, None]
            poses[j] = (R, p)
        return poses

    def tool_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Tool frame orientation (K, 3, 3) and position (K, 3) (m) in the base frame."""
        q, single = as_rows(q, self.n_dof)
        R, p = self._tool_from(self._chain_poses(q), q.shape[0])
        return (R[0], p[0]) if single else (R, p)

    def _tool_from(self, poses, K):
        if self._chain:
            R, p = poses[self._chain[-1]]
        else:
            R, p = np.broadcast_to(np.eye(3), (K, 3, 3)), np.zeros((K, 3))
        return R @ self._tool_R, p + R @ self._tool_p

    def forward_kinematics(self, q) -> np.ndarray:
        """Tool position (m), shape ``(K, 3)``, in the base frame."""
        return self.tool_pose(q)[1]

    def tool_jacobian(self, q) -> np.ndarray:
        """Tool Jacobian in the base frame at the tool point, shape ``(K, 6, n)``.

        Rows 0-2: linear velocity of the tool point (m/s per joint speed); rows 3-5: angular
        velocity (rad/s per joint speed), both in base-frame axes (pinocchio's
        ``LOCAL_WORLD_ALIGNED``). Joints off the base-to-tool chain have zero columns.
        """
        q, single = as_rows(q, self.n_dof)
        K = q.shape[0]
        J = np.zeros((K, 6, self.n_dof))
        if _chain.HAVE_NUMBA and self._serial:
            _chain.chain_jacobian(np.ascontiguousarray(q, dtype=float), *self._chain_args,
                                  self.n_dof, J)
            return J[0] if single else J
        poses = self._chain_poses(q)
        _, p_tool = self._tool_from(poses, K)
        for j in self._chain:
            R, p = poses[j]
            w = R @ self._axis[j]  # joint axis in the base frame, (K, 3)
            col = self._idx_v[j]
            if self._kind[j] == "R":
                J[:, :3, col] = np.cross(w, p_tool - p)
                J[:, 3:, col] = w
            else:
                J[:, :3, col] = w
        return J[0] if single else J

    def tool_velocity(self, q, qd) -> np.ndarray:
        """Tool linear velocity ``J(q) qd`` (m/s, base frame), shape ``(K, 3)``; one
        compiled loop on a serial chain (:func:`toptour.model._chain.chain_tool_velocity`)."""
        if not (_chain.HAVE_NUMBA and self._serial):
            return super().tool_velocity(q, qd)
        q2, single = as_rows(q, self.n_dof)
        qd2, _ = as_rows(qd, self.n_dof, "qd")
        v = np.empty((q2.shape[0], 3))
        f = np.ascontiguousarray
        _chain.chain_tool_velocity(f(q2, dtype=float), f(qd2, dtype=float), *self._chain_args, v)
        return v[0] if single else v

    def jacobian(self, q) -> np.ndarray:
        """Linear Jacobian of the tool point (m/rad), shape ``(K, 3, n)``."""
        J = self.tool_jacobian(q)
        return J[..., :3, :]
