"""Limits as constraint objects, each producing canonical rows from the path data."""

from .base import (
    FIRST_ORDER,
    PATH_ONLY,
    SECOND_ORDER,
    THIRD_ORDER,
    Constraint,
    PathData,
    RowSet,
    rowset,
)
from .limits import (
    AccelerationLimit,
    Limits,
    PositionLimit,
    ToolSpeedLimit,
    TorqueLimit,
    VelocityLimit,
    parse_bounds,
)
from .third_order import JerkLimit, ThirdOrderRows, TorqueRateLimit

__all__ = [
    "AccelerationLimit", "Constraint", "FIRST_ORDER", "JerkLimit", "Limits", "PATH_ONLY",
    "PathData",
    "PositionLimit", "RowSet", "SECOND_ORDER", "THIRD_ORDER", "ThirdOrderRows", "TorqueLimit",
    "TorqueRateLimit", "ToolSpeedLimit",
    "VelocityLimit", "parse_bounds", "rowset",
]
