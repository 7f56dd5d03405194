"""Ready-made problems: the paper's section 4 example and a six-axis drilling example.

The data (robots, task points, tool orientation, reference posture, limits) live here, in one
place, so that scripts, tests, benchmarks and problem files all build the same problems. The
six-axis example needs pinocchio (extra ``[urdf]``).
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from .errors import ProblemError
from .model.ik import planar_configurations, select_configurations, task_configurations
from .model.planar import PlanarTwoLink
from .model.robot import Robot
from .model.urdf import UrdfRobot
from .tour.problem import TraversalProblem

#: tool frame of the six-axis arm: the drill tip, 0.12 m out of the flange
SIX_AXIS_TOOL_FRAME = "drill_tip"

#: drill orientation for every hole: the tool's z axis points down (-z of the base frame)
SIX_AXIS_ORIENTATION = np.diag([1.0, -1.0, -1.0])

#: reference posture (rad): shoulder towards +x, elbow up, wrist down; each hole uses its IK
#: solution closest to this
SIX_AXIS_REFERENCE = np.array([0.0, -1.5, 2.0, -2.1, -np.pi / 2, -np.pi / 2])

#: tool speed limit of the example (m/s)
SIX_AXIS_TOOL_SPEED = 1.0


#: the path parameters of the paper's 11 task points (section 4): s = 0.18:0.08:0.98
PAPER_S = 0.18 + 0.08 * np.arange(11)


def paper_task_points() -> np.ndarray:
    """The paper's 11 Cartesian task points (m), shape (11, 2); index 0 is s = 0.18.

    ``x = sin(5 pi s) cos(pi s)``, ``y = 1.5 sin(5 pi s) sin(pi s)``.
    """
    s = PAPER_S
    return np.column_stack([np.sin(5 * np.pi * s) * np.cos(np.pi * s),
                            1.5 * np.sin(5 * np.pi * s) * np.sin(np.pi * s)])


def paper_example(model: str = "textbook", elbow: int = +1, knot_speed=None,
                  torque_limit: float = 140.0, path: str = "hermite") -> TraversalProblem:
    """Section 4's example: the paper's two-link arm, 11 points, torque limits +-140 N·m.

    Parameters
    ----------
    model : {"textbook", "paper"}
        Dynamics variant of :class:`~toptour.robots.PlanarTwoLink`.
    elbow : {+1, -1, "both"}
        IK branch for every point (the paper does not say which it used). ``"both"``: the
        points are the +1 branch and ``configurations`` lists both branches ``[+1, -1]`` of
        every point, for a search that picks one per point.
    knot_speed : float, optional
        ``2.0`` gives the paper's 2 m/s tool speed at the interior points; None leaves it
        free. No joint velocity limit (the paper gives none); rest to rest at the ends.
    """
    robot = PlanarTwoLink(model=model)
    task = paper_task_points()
    configurations = None
    if isinstance(elbow, str):
        if elbow != "both":
            raise ProblemError(f"elbow: must be +1, -1 or 'both', got {elbow!r}")
        configurations = planar_configurations(robot, task, elbows=(+1, -1))
        Q = np.array([c[0] for c in configurations])  # the +1 branch
    else:
        Q = robot.ik_branch(task, elbow=elbow)
    return TraversalProblem(robot=robot, points=Q, torque_limit=torque_limit,
                            knot_speed=knot_speed, boundary_speed=(0.0, 0.0), path=path,
                            task_points=task, configurations=configurations)


def six_axis_urdf_path():
    """Path of the bundled UR5-like URDF (``toptour/data/ur5_like.urdf``)."""
    return resources.files("toptour") / "data" / "ur5_like.urdf"


def six_axis_robot(**options) -> Robot:
    """The UR5-like six-axis arm with the drill tip as tool frame (see the URDF's comments)."""
    return UrdfRobot.from_urdf(six_axis_urdf_path(), SIX_AXIS_TOOL_FRAME, **options)


def six_axis_task_points() -> np.ndarray:
    """Ten holes on a horizontal plate 0.10 m above the base, in front of the robot (m).

    Shape (10, 3); x from 0.36 to 0.60 m, y from -0.25 to 0.27 m, z = 0.10 m.
    """
    xy = np.array([
        [0.40, -0.25], [0.50, -0.20], [0.58, -0.05], [0.45, -0.08], [0.36, 0.02],
        [0.52, 0.08], [0.60, 0.18], [0.42, 0.16], [0.48, 0.27], [0.36, 0.26],
    ])
    return np.column_stack([xy, np.full(len(xy), 0.10)])


def six_axis_configurations(robot: Robot | None = None,
                            rng: np.random.Generator | None = None) -> list[np.ndarray]:
    """Every hole's distinct IK solutions within the joint limits, each ``(k_i, 6)``, sorted
    by distance to :data:`SIX_AXIS_REFERENCE`."""
    robot = six_axis_robot() if robot is None else robot
    return task_configurations(robot, six_axis_task_points(), SIX_AXIS_ORIENTATION,
                               reference=SIX_AXIS_REFERENCE,
                               rng=np.random.default_rng(0) if rng is None else rng)


def six_axis_example(tool_speed_limit: float | None = SIX_AXIS_TOOL_SPEED,
                     path: str = "hermite", robot: Robot | None = None,
                     rng: np.random.Generator | None = None) -> TraversalProblem:
    """Drill ten holes with a UR5-like arm: torque and joint speed limits from the URDF.

    Parameters
    ----------
    tool_speed_limit : float or None
        Drill-tip speed bound (m/s); default 1.0.
    path : {"hermite", "cubic"}
    robot : Robot, optional
        Default :func:`six_axis_robot`.
    rng : numpy.random.Generator, optional
        IK seeds (default ``numpy.random.default_rng(0)``).

    Returns
    -------
    TraversalProblem
        Joint points: per hole, the IK solution (drill pointing down) closest to
        :data:`SIX_AXIS_REFERENCE`; rest to rest; ``task_points`` the holes.
    """
    robot = six_axis_robot() if robot is None else robot
    configs = six_axis_configurations(robot, rng)
    points = select_configurations(configs, SIX_AXIS_REFERENCE)
    return TraversalProblem(robot=robot, points=points, tool_speed_limit=tool_speed_limit,
                            path=path, task_points=six_axis_task_points())


def random_planar_points(n: int, seed: int = 0, r_min: float = 0.2,
                         r_max: float = 1.8) -> np.ndarray:
    """``n`` Cartesian points (m), shape (n, 2), uniform over the annulus ``r_min <= |p| <=
    r_max`` around the base of the paper's arm (reach 1.8 m), from ``numpy``'s seeded
    generator; points closer than 1 cm to an earlier one are drawn again."""
    from ._validate import as_int

    n = as_int("n", n, minimum=2)
    rng = np.random.default_rng(as_int("seed", seed, minimum=0))
    pts: list = []
    while len(pts) < n:
        r = np.sqrt(rng.uniform(r_min**2, r_max**2))
        th = rng.uniform(0.0, 2 * np.pi)
        p = np.array([r * np.cos(th), r * np.sin(th)])
        if all(np.linalg.norm(p - x) >= 0.01 for x in pts):
            pts.append(p)
    return np.array(pts)


def random_planar_example(n: int, seed: int = 0, knot_speed=None, elbow=+1,
                          torque_limit: float = 140.0) -> TraversalProblem:
    """The paper's arm (textbook model, |tau| <= 140 N·m, rest to rest) and ``n`` random
    reachable points (:func:`random_planar_points`); ``knot_speed`` (m/s) at interior points
    as in :func:`paper_example` (random orders are mostly infeasible at the paper's 2 m/s; 0.5
    m/s is a sensible choice for random points); ``elbow`` +1, -1 or ``"both"``."""
    robot = PlanarTwoLink()
    task = random_planar_points(n, seed)
    configurations = None
    if isinstance(elbow, str):
        if elbow != "both":
            raise ProblemError(f"elbow: must be +1, -1 or 'both', got {elbow!r}")
        configurations = planar_configurations(robot, task, elbows=(+1, -1))
        Q = np.array([c[0] for c in configurations])
    else:
        Q = robot.ik_branch(task, elbow=elbow)
    return TraversalProblem(robot=robot, points=Q, torque_limit=torque_limit,
                            knot_speed=knot_speed, task_points=task,
                            configurations=configurations)


def random_six_axis_holes(n: int, seed: int = 0, spacing: float = 0.02) -> np.ndarray:
    """``n`` drill holes (m), shape (n, 3), uniform on the example's plate (x 0.36..0.60 m,
    y -0.25..0.27 m, z = 0.10 m, where :func:`six_axis_example`'s holes are), at least
    ``spacing`` apart; seeded."""
    from ._validate import as_int

    n = as_int("n", n, minimum=2)
    rng = np.random.default_rng(as_int("seed", seed, minimum=0))
    pts: list = []
    tries = 0
    while len(pts) < n:
        tries += 1
        if tries > 1000 * n:
            raise ProblemError(f"n: {n} holes {spacing} m apart do not fit on the plate")
        p = np.array([rng.uniform(0.36, 0.60), rng.uniform(-0.25, 0.27), 0.10])
        if all(np.linalg.norm(p - x) >= spacing for x in pts):
            pts.append(p)
    return np.array(pts)


def random_six_axis_example(n: int = 50, seed: int = 0, configurations: str = "closest",
                            tool_speed_limit: float | None = SIX_AXIS_TOOL_SPEED,
                            robot: Robot | None = None) -> TraversalProblem:
    """The six-axis arm of :func:`six_axis_example` drilling ``n`` random holes
    (:func:`random_six_axis_holes`), drill pointing down, rest to rest.

    ``configurations``: ``"closest"`` (each hole's IK solution closest to
    :data:`SIX_AXIS_REFERENCE`) or ``"all"`` (every IK branch within the joint limits, as
    ``configurations``, for a search that picks one per hole).
    """
    robot = six_axis_robot() if robot is None else robot
    holes = random_six_axis_holes(n, seed)
    configs = task_configurations(robot, holes, SIX_AXIS_ORIENTATION,
                                  reference=SIX_AXIS_REFERENCE, rng=np.random.default_rng(seed))
    points = select_configurations(configs, SIX_AXIS_REFERENCE)
    if configurations not in ("closest", "all"):
        raise ProblemError(f"configurations: must be 'closest' or 'all', got {configurations!r}")
    return TraversalProblem(robot=robot, points=points, tool_speed_limit=tool_speed_limit,
                            task_points=holes,
                            configurations=configs if configurations == "all" else None)
