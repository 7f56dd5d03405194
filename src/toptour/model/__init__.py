"""The model: robots (inverse dynamics, kinematics), inverse kinematics, and joint paths.

Nothing here knows of time parameterization or tours: a robot is inverse dynamics plus tool
kinematics, a path is q(s) through ordered joint points.
"""

from .ik import (
    inverse_kinematics,
    planar_configurations,
    select_configurations,
    shifted_configurations,
    task_configurations,
)
from .path import PATH_KINDS, CubicSplinePath, HermitePath, PiecewiseCubicPath, make_path
from .planar import PlanarTwoLink, wrap_to_pi
from .robot import Robot
from .urdf import UrdfRobot

__all__ = [
    "PATH_KINDS", "CubicSplinePath", "HermitePath", "PiecewiseCubicPath", "PlanarTwoLink",
    "Robot", "UrdfRobot", "inverse_kinematics", "make_path", "planar_configurations",
    "select_configurations", "shifted_configurations", "task_configurations", "wrap_to_pi",
]
