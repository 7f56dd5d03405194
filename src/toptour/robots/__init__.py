"""Robot models: the abstract :class:`Robot` interface and the paper's :class:`PlanarTwoLink`."""

from .base import Robot
from .planar import PlanarTwoLink, wrap_to_pi

__all__ = ["Robot", "PlanarTwoLink", "wrap_to_pi"]
