"""Small input checks shared across modules; every message names the field and the value."""

from __future__ import annotations

import numbers

import numpy as np

from .errors import ProblemError


def _short(value) -> str:
    if isinstance(value, str):
        text = repr(value)
    else:
        try:
            text = np.array2string(np.asarray(value), threshold=8, precision=6)
        except (TypeError, ValueError):  # ragged nesting
            text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def _numeric_leaves(name: str, value, depth: int = 0) -> None:
    """Refuse strings, bools and other non-numbers anywhere in a (nested) sequence."""
    if depth > 8:
        raise ProblemError(f"{name}: nested more than 8 levels deep")
    if isinstance(value, (str, bytes)):
        raise ProblemError(f"{name}: expected numbers, got the string {value!r}")
    if isinstance(value, (bool, np.bool_)):
        raise ProblemError(f"{name}: expected numbers, got the boolean {value!r}")
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise ProblemError(f"{name}: expected a numeric array, got dtype {value.dtype}")
        return
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _numeric_leaves(f"{name}[{i}]", v, depth + 1)
        return
    if not isinstance(value, numbers.Real):
        raise ProblemError(f"{name}: expected numbers, got {type(value).__name__} "
                           f"{_short(value)}")


def as_float_array(name: str, value, ndim: int | None = None, shape=None,
                   allow_inf: bool = False) -> np.ndarray:
    """Convert ``value`` to a float array, checking types, dimensions, shape and finiteness.

    Strings, booleans and ragged nesting are refused (numpy would silently convert a string
    such as ``'140'`` or make an object array of a ragged list). ``shape`` may contain ``None``
    for a free dimension.
    """
    _numeric_leaves(name, value)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        detail = "ragged nesting (rows of different lengths)" if "inhomogeneous" in str(
            exc) else str(exc)
        raise ProblemError(f"{name}: expected numbers, got {_short(value)} ({detail})") from None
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
    """A scalar that is > 0 (or >= 0 with ``allow_zero``); NaN, strings and bools refused."""
    if isinstance(value, (str, bytes, bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ProblemError(f"{name}: expected a number, got {type(value).__name__} "
                           f"{_short(value)}")
    x = float(value)
    if np.isnan(x) or (np.isinf(x) and not allow_inf):
        raise ProblemError(f"{name}: must be finite, got {x}")
    if x < 0 or (x == 0 and not allow_zero):
        raise ProblemError(f"{name}: must be {'>= 0' if allow_zero else '> 0'}, got {x}")
    return x


def as_int(name: str, value, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer (not a bool, not a float) within ``[minimum, maximum]``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ProblemError(f"{name}: expected an integer, got {type(value).__name__} "
                           f"{value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ProblemError(f"{name}: must be >= {minimum}, got {v}")
    if maximum is not None and v > maximum:
        raise ProblemError(f"{name}: must be <= {maximum}, got {v}")
    return v


def as_optional_limit(name: str, value, *, allow_zero: bool = False) -> float | None:
    """``None`` or a number > 0 (>= 0 with ``allow_zero``); for budgets such as time limits."""
    if value is None:
        return None
    return as_positive_float(name, value, allow_zero=allow_zero, allow_inf=True)


def make_options(options_type, values: dict, what: str):
    """``options_type(**values)`` (a dataclass of options), refusing unknown names with the list
    of known ones; ``what`` names whose options they are (``"inner method 'ipm'"``)."""
    import dataclasses

    names = [f.name for f in dataclasses.fields(options_type)]
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ProblemError(f"{unknown[0]}: not an option of {what}; its options are {names}")
    return options_type(**values)


def as_choice(name: str, value, choices) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ProblemError(f"{name}: unknown value {value!r}; choose one of {sorted(choices)}")
    return value


def as_permutation(name: str, order, n_points: int) -> np.ndarray:
    """``order`` as an int array; must be a permutation of ``0 .. n_points - 1``.

    Booleans are refused (``[False, True, 2]`` is not the order ``[0, 1, 2]``).
    """
    if isinstance(order, (list, tuple)) and any(
            isinstance(i, (bool, np.bool_)) for i in order):
        raise ProblemError(f"{name}: indices must be integers, not booleans: {list(order)!r}")
    try:
        arr = np.asarray(order)
    except Exception:  # noqa: BLE001 - anything unconvertible is a bad order
        raise ProblemError(f"{name}: expected a sequence of point indices, got {order!r}") from None
    if arr.dtype == bool:
        raise ProblemError(f"{name}: indices must be integers, not booleans: {arr.tolist()}")
    if arr.ndim != 1 or arr.size != n_points:
        raise ProblemError(
            f"{name}: expected {n_points} point indices, got shape {arr.shape}: {arr.tolist()}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        if not np.issubdtype(arr.dtype, np.floating) or np.any(arr != np.round(arr)):
            raise ProblemError(f"{name}: indices must be integers, got {arr.tolist()}")
        arr = arr.astype(int)
    if sorted(arr.tolist()) != list(range(n_points)):
        raise ProblemError(
            f"{name}: must be a permutation of 0..{n_points - 1} (0-based point indices), "
            f"got {arr.tolist()}")
    return arr.astype(int)
