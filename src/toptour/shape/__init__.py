"""Path shape optimisation: choose the path through the ordered points, not only its timing.

:func:`optimize_shape` optimises a path family (:mod:`~toptour.shape.families`) for one
visiting order, with dT/dtheta from the inner convex program's duals
(:mod:`~toptour.shape.gradient`) and a trust-region step (:mod:`~toptour.shape.optimize`).
Every access to the inner problem goes through :mod:`toptour.shape._inner`.
"""

from .families import (
    DEFAULT_FAMILY,
    FAMILIES,
    Family,
    FamilySpec,
    PolynomialPath,
    build_path,
    fd_tangents,
    position_violation,
    preset_knots,
)
from .optimize import ShapeObjective, objective, optimize_shape, preset_path

__all__ = [
    "DEFAULT_FAMILY", "FAMILIES", "Family", "FamilySpec", "PolynomialPath", "ShapeObjective",
    "build_path", "fd_tangents", "objective", "optimize_shape", "position_violation",
    "preset_knots", "preset_path",
]
