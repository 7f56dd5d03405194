"""Small input checks shared across modules; every message names the field and the value."""

from __future__ import annotations

import numpy as np

from .errors import ProblemError


def _short(value) -> str:
    text = np.array2string(np.asarray(value), threshold=8, precision=6) if not isinstance(
        value, str) else repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def as_float_array(name: str, value, ndim: int | None = None, shape=None,
                   allow_inf: bool = False) -> np.ndarray:
    """Convert ``value`` to a float array, checking dimensions, shape and finiteness.

    ``shape`` may contain ``None`` for a free dimension.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ProblemError(f"{name}: expected numbers, got {_short(value)} ({exc})") from None
    if ndim is not None and arr.ndim != ndim:
        raise ProblemError(f"{name}: expected a {ndim}-d array, got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(
            want is not None and got != want for got, want in zip(arr.shape, shape, strict=True)
        ):
            want = "(" + ", ".join("*" if w is None else str(w) for w in shape) + ")"
            raise ProblemError(f"{name}: expected shape {want}, got {arr.shape}")
    bad = np.isnan(arr) if allow_inf else ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = f"[{', '.join(map(str, idx))}]" if idx else ""
        raise ProblemError(f"{name}{where}: must be finite, got {arr[idx] if idx else arr}")
    return arr


def as_positive_float(name: str, value, allow_zero: bool = False,
                      allow_inf: bool = False) -> float:
    """A scalar that is > 0 (or >= 0 with ``allow_zero``); NaN is always rejected."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ProblemError(f"{name}: expected a number, got {_short(value)}") from None
    if np.isnan(x) or (np.isinf(x) and not allow_inf):
        raise ProblemError(f"{name}: must be finite, got {x}")
    if x < 0 or (x == 0 and not allow_zero):
        raise ProblemError(f"{name}: must be {'>= 0' if allow_zero else '> 0'}, got {x}")
    return x


def as_choice(name: str, value, choices) -> str:
    if value not in choices:
        raise ProblemError(f"{name}: unknown value {value!r}; choose one of {sorted(choices)}")
    return value
