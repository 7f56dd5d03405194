"""Robot models: the abstract :class:`Robot` interface, the paper's :class:`PlanarTwoLink`, and
:class:`UrdfRobot` (any URDF, through the optional pinocchio; imported only when used)."""

from .base import Robot
from .planar import PlanarTwoLink, wrap_to_pi
from .urdf import UrdfRobot

__all__ = ["Robot", "PlanarTwoLink", "UrdfRobot", "wrap_to_pi"]
