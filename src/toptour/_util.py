"""Small helpers shared across modules."""

from __future__ import annotations

import math


def plain(x):
    """``x`` as plain JSON-able python: numpy scalars/arrays to python, inf/nan to None."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if hasattr(x, "tolist"):
        return plain(x.tolist())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    return x
