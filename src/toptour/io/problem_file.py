"""Problem files (TOML): a robot, task points, limits, speeds, inner-solver and search settings.

Example (``examples/paper.toml`` is section 4 of the paper)::

    [robot]
    type = "planar_two_link"      # or "urdf" (file = "...", tool_frame = "...",
                                  #   locked_joints = {name = value})
    model = "textbook"            # planar only: "textbook" | "paper"

    [points]
    space = "cartesian"           # "cartesian" (IK) or "joint"
    preset = "paper"              # the paper's 11 points; or coordinates = [[x, y], ...]
    elbow = 1                     # planar IK branch: 1 | -1

    [limits]
    torque = 140.0                # N·m: scalar, [per joint], or [[lower...], [upper...]]
    # velocity, acceleration, jerk (rad/s, rad/s^2, rad/s^3), torque_rate (N·m/s) alike;
    # tool_speed (m/s) a scalar. jerk / torque_rate need [inner] path = "cubic".

    [speeds]
    boundary = [0.0, 0.0]         # m/s at the first and last point
    # knot = 2.0                  # m/s at every interior point

    [inner]
    method = "convex"
    n_grid = 200                  # intervals in total; or intervals_per_segment = 20 (the
                                  # default when neither is given)

    [search]
    method = "ga"
    seed = 0

Every key is checked: an unknown key, a wrong type or a missing field raises
:class:`~toptour.errors.ProblemError` naming the file, the table and the key.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._util import read_text
from ..errors import ProblemError, ToptourError
from ..examples import paper_task_points
from ..model.ik import planar_configurations, select_configurations, task_configurations
from ..model.planar import PlanarTwoLink
from ..model.urdf import UrdfRobot, example_robot_urdf
from ..topp.grid import resolve_n_grid
from ..topp.registry import InnerSettings
from ..tour.problem import SHAPES, TraversalProblem
from .store import problem_fingerprint

_NUM = (int, float)
_ARRAY = (int, float, list)

#: allowed keys per table: key -> (accepted python types, required)
SCHEMA: dict[str, dict[str, tuple[tuple, bool]]] = {
    "robot": {"type": ((str,), True), "model": ((str,), False), "l1": (_NUM, False),
              "l2": (_NUM, False), "m1": (_NUM, False), "m2": (_NUM, False),
              "g": (_NUM, False), "file": ((str,), False), "tool_frame": ((str,), False),
              "locked_joints": ((dict,), False)},
    "points": {"space": ((str,), True), "preset": ((str,), False),
               "coordinates": ((list,), False), "joints": ((list,), False),
               "elbow": ((int, str), False), "orientation": ((list,), False),
               "reference": ((list,), False), "configurations": ((str,), False),
               "self_motion": ((int,), False), "self_motion_step": (_NUM, False)},
    "limits": {"torque": (_ARRAY, False), "velocity": (_ARRAY, False),
               "acceleration": (_ARRAY, False), "tool_speed": (_NUM, False),
               "jerk": (_ARRAY, False), "torque_rate": (_ARRAY, False)},
    "speeds": {"boundary": ((list,), False), "knot": (_ARRAY, False)},
    "inner": {"method": ((str,), False), "n_grid": ((int,), False),
              "intervals_per_segment": ((int,), False), "scheme": ((str,), False),
              "path": ((str,), False), "shape": ((str,), False)},
    "shape": {"pool": ((int,), False), "k": ((int,), False), "cheap_iter": ((int,), False),
              "time_limit": (_NUM, False), "max_iter": ((int,), False),
              "family": ((str,), False)},
    "search": {"method": ((str,), False), "seed": ((int,), False),
               "options": ((dict,), False)},
}
REQUIRED_TABLES = ("robot", "points")


@dataclass(frozen=True, eq=False)
class ProblemFile:
    """A parsed problem file.

    Attributes
    ----------
    problem : TraversalProblem
    inner : dict
        ``method``, ``n_grid``, ``scheme`` for :meth:`TraversalProblem.evaluate`, and
        ``shape`` (None, a preset or ``"optimize"``).
    search : dict
        ``method``, ``seed`` and ``options`` (passed to the search).
    source : str
        Where it came from (a path, or ``"<string>"``).
    data : dict
        The checked TOML content, as parsed.
    text : str
        The TOML text itself ("" when built from a dict), for result files.
    shape : dict
        The ``[shape]`` table: options of the shape optimisation (``pool``, ``k``,
        ``cheap_iter`` of the search's shape stage; ``time_limit``, ``max_iter``, ``family``
        of :func:`toptour.optimize_shape`).
    """

    problem: TraversalProblem
    inner: dict
    search: dict
    source: str
    data: dict = field(repr=False)
    text: str = field(default="", repr=False)
    shape: dict = field(default_factory=dict)

    def inner_settings(self) -> InnerSettings:
        """The ``[inner]`` table as validated inner settings."""
        inner = self.inner
        return InnerSettings.create(inner["method"], inner["n_grid"], inner.get("scheme"))

    def problem_key(self) -> str:
        """A hash of everything that decides an order's inner result (for result stores):
        :func:`toptour.io.store.problem_fingerprint` of the built problem."""
        key = problem_fingerprint(self.problem, self.inner_settings())
        if self.inner.get("shape"):  # the path is part of the problem: its shape and options
            key += ":shape=" + json.dumps([self.inner["shape"], self.shape], sort_keys=True)
        return key


def _fail(source: str, where: str, msg: str):
    raise ProblemError(f"{source}: {where}: {msg}")


def _check_tables(doc: dict, source: str) -> None:
    for table in doc:
        if table not in SCHEMA:
            _fail(source, f"[{table}]", f"unknown table; expected one of {sorted(SCHEMA)}")
        if not isinstance(doc[table], dict):
            _fail(source, table, "expected a table")
    for table in REQUIRED_TABLES:
        if table not in doc:
            _fail(source, f"[{table}]", "missing table")
    for table, body in doc.items():
        spec = SCHEMA[table]
        for key, value in body.items():
            if key not in spec:
                _fail(source, f"[{table}] {key}",
                      f"unknown key; expected one of {sorted(spec)}")
            types, _ = spec[key]
            if isinstance(value, bool) or not isinstance(value, types):
                names = " or ".join(t.__name__ for t in types)
                _fail(source, f"[{table}] {key}",
                      f"expected {names}, got {type(value).__name__} {value!r}")
        for key, (_, required) in spec.items():
            if required and key not in body:
                _fail(source, f"[{table}] {key}", "missing required key")


def _robot(spec: dict, source: str):
    kind = spec["type"]
    if kind == "planar_two_link":
        extra = {"file", "tool_frame", "locked_joints"} & spec.keys()
        if extra:
            _fail(source, f"[robot] {sorted(extra)[0]}", "only for type = 'urdf'")
        kw = {k: spec[k] for k in ("model", "l1", "l2", "m1", "m2", "g") if k in spec}
        return PlanarTwoLink(**kw)
    if kind == "urdf":
        if "file" not in spec:
            _fail(source, "[robot] file", "missing required key for type = 'urdf'")
        if spec["file"].startswith("package:"):  # a URDF shipped with toptour
            from importlib import resources

            path = resources.files("toptour") / "data" / spec["file"][len("package:"):]
        elif spec["file"].startswith("example-robot-data:"):  # the optional [robots] extra
            try:
                path = example_robot_urdf(spec["file"][len("example-robot-data:"):])
            except ToptourError as exc:
                _fail(source, "[robot] file", str(exc))
        else:
            path = Path(spec["file"])
            if not path.is_absolute() and source != "<string>":
                path = Path(source).parent / path
        try:
            return UrdfRobot.from_urdf(str(path), tool_frame=spec.get("tool_frame"),
                                       locked_joints=spec.get("locked_joints"))
        except ProblemError as exc:
            _fail(source, "[robot]", str(exc))
    _fail(source, "[robot] type", f"unknown robot type {kind!r}; use 'planar_two_link' or 'urdf'")


def _points(spec: dict, robot, source: str):
    """Joint points, Cartesian task points (or None) and alternative configurations (or None).

    Cartesian points go through IK: the planar arm's closed form (``elbow`` = 1, -1 or
    "both"), or for any other robot the numerical IK of :mod:`toptour.ik`
    (``orientation`` = one 3 x 3 rotation for every point, optional; ``reference`` = a
    posture; ``configurations = "closest"`` keeps, per point, the solution closest to the
    reference, ``"all"`` lets the search choose among every solution).
    """
    space = spec["space"]
    given = [k for k in ("preset", "coordinates", "joints") if k in spec]
    if len(given) != 1:
        _fail(source, "[points]", f"give exactly one of preset, coordinates, joints; got {given}")
    if space == "joint":
        if "joints" not in spec:
            _fail(source, "[points] joints", "space = 'joint' needs joints = [[...], ...]")
        extra = {"elbow", "orientation", "reference", "configurations", "self_motion",
                 "self_motion_step"} & spec.keys()
        if extra:
            _fail(source, f"[points] {sorted(extra)[0]}", "only for space = 'cartesian'")
        return np.array(spec["joints"], dtype=float), None, None
    if space != "cartesian":
        _fail(source, "[points] space", f"unknown value {space!r}; use 'cartesian' or 'joint'")
    if "preset" in spec:
        if spec["preset"] != "paper":
            _fail(source, "[points] preset", f"unknown preset {spec['preset']!r}; use 'paper'")
        task = paper_task_points()
    else:
        try:
            task = np.array(spec["coordinates"], dtype=float)
        except (TypeError, ValueError):
            _fail(source, "[points] coordinates", "expected a list of [x, y(, z)] numbers")
    choose = spec.get("configurations", "closest")
    if choose not in ("closest", "all"):
        _fail(source, "[points] configurations", f"unknown value {choose!r}; use 'closest' "
              "or 'all'")
    try:
        if isinstance(robot, PlanarTwoLink):
            extra = {"orientation", "reference", "configurations", "self_motion",
                     "self_motion_step"} & spec.keys()
            if extra:
                _fail(source, f"[points] {sorted(extra)[0]}", "not used by the planar arm's "
                      "closed-form IK (use elbow = 1, -1 or 'both')")
            elbow = spec.get("elbow", 1)
            if elbow == "both":
                configs = planar_configurations(robot, task)
                return np.array([c[0] for c in configs]), task, configs
            return robot.ik_branch(task, elbow=elbow), task, None
        if "elbow" in spec:
            _fail(source, "[points] elbow", "only for the planar arm; use reference / "
                  "configurations for other robots")
        orient = None if "orientation" not in spec else np.array(spec["orientation"], float)
        ref = None if "reference" not in spec else np.array(spec["reference"], float)
        ik = {k: spec[k] for k in ("self_motion", "self_motion_step") if k in spec}
        configs = task_configurations(robot, task, orient, reference=ref,
                                      rng=np.random.default_rng(0), **ik)
        joints = select_configurations(configs, ref)
        return joints, task, (configs if choose == "all" else None)
    except ProblemError as exc:
        _fail(source, "[points]", str(exc))


def parse_problem(doc: dict, source: str = "<string>", text: str = "") -> ProblemFile:
    """Build a :class:`ProblemFile` from parsed TOML (a dict)."""
    _check_tables(doc, source)
    robot = _robot(doc["robot"], source)
    joints, task, configs = _points(doc["points"], robot, source)
    lim = doc.get("limits", {})
    speeds = doc.get("speeds", {})
    inner_doc = doc.get("inner", {})
    boundary = speeds.get("boundary", [0.0, 0.0])
    if len(boundary) != 2:
        _fail(source, "[speeds] boundary", f"expected [start, end], got {boundary!r}")
    try:
        problem = TraversalProblem(
            robot=robot, points=joints, torque_limit=lim.get("torque"),
            velocity_limit=lim.get("velocity"), acceleration_limit=lim.get("acceleration"),
            tool_speed_limit=lim.get("tool_speed"), jerk_limit=lim.get("jerk"),
            torque_rate_limit=lim.get("torque_rate"), knot_speed=speeds.get("knot"),
            boundary_speed=tuple(boundary), path=inner_doc.get("path", "hermite"),
            task_points=task, configurations=configs)
    except ProblemError as exc:
        _fail(source, "problem", str(exc))
    try:  # a total, or a count per segment (default 20 per segment)
        n_grid = resolve_n_grid(problem.n_points - 1, inner_doc.get("n_grid"),
                                inner_doc.get("intervals_per_segment"))
    except ProblemError as exc:
        _fail(source, "[inner] n_grid", str(exc))
    inner = {"method": inner_doc.get("method", problem.default_method), "n_grid": n_grid,
             "scheme": inner_doc.get("scheme"), "shape": inner_doc.get("shape")}
    if inner["shape"] is not None and inner["shape"] not in SHAPES:
        _fail(source, "[inner] shape", f"unknown value {inner['shape']!r}; choose one of "
              f"{list(SHAPES)}")
    if "shape" in doc and inner["shape"] != "optimize":
        _fail(source, "[shape]", "options of the shape optimisation: needs [inner] shape = "
              "'optimize'")
    search_doc = doc.get("search", {})
    search = {"method": search_doc.get("method", "ga"), "seed": search_doc.get("seed", 0),
              "options": dict(search_doc.get("options", {}))}
    return ProblemFile(problem=problem, inner=inner, search=search, source=source, data=doc,
                       text=text, shape=dict(doc.get("shape", {})))


def load_problem(path) -> ProblemFile:
    """Read and check a TOML problem file."""
    text = read_text(path, "a problem file is TOML text")
    return loads_problem(text, source=str(path))


def loads_problem(text: str, source: str = "<string>") -> ProblemFile:
    """Parse a TOML problem from a string."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(f"{source}: not valid TOML: {exc}") from None
    return parse_problem(doc, source, text=text)
