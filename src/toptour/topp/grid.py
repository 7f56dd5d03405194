"""Grids of the path parameter: ``0 = s_0 < ... < s_N = 1``, containing every knot."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from .._validate import as_int
from ..errors import ProblemError

#: the largest grid toptour builds (each interval costs a few kB in the cone program)
MAX_INTERVALS = 200_000


@dataclass(frozen=True, eq=False)
class Grid:
    """A discretization ``0 = s_0 < ... < s_N = 1`` that contains every knot.

    Attributes
    ----------
    s : array, shape (N + 1,)
        Grid points.
    segment : int array, shape (N,)
        Path segment that interval ``[s_k, s_{k+1}]`` lies on.
    knot_index : int array, shape (n_c,)
        Grid index of each knot (``s[knot_index[i]] == knots[i]``).
    """

    s: np.ndarray
    segment: np.ndarray
    knot_index: np.ndarray

    @property
    def n_intervals(self) -> int:
        return self.s.size - 1

    @cached_property
    def ds(self) -> np.ndarray:
        """Interval lengths, shape (N,)."""
        ds = np.diff(self.s)
        ds.flags.writeable = False
        return ds


def make_grid(knots, n_grid: int) -> Grid:
    """A grid of ``n_grid`` intervals containing every knot (cached; arrays are read-only).

    Intervals are shared among segments in proportion to their length in s (equal for the
    paper's uniform knots; 200 intervals over 10 segments give 20 each) and are uniform within
    a segment.
    """
    knots = np.asarray(knots, dtype=float)
    n_grid = as_int("n_grid", n_grid, minimum=1)
    if n_grid > MAX_INTERVALS:
        raise ProblemError(f"n_grid: {n_grid} intervals is more than toptour builds "
                           f"({MAX_INTERVALS}; about {n_grid * 4e-6:.1f} GB for the cone "
                           f"program); use fewer intervals")
    return _make_grid(knots.tobytes(), n_grid)


@lru_cache(maxsize=64)
def _make_grid(knot_bytes: bytes, n_grid: int) -> Grid:
    knots = np.frombuffer(knot_bytes, dtype=float)
    n_seg = knots.size - 1
    if n_grid < n_seg:
        raise ProblemError(
            f"n_grid: {n_grid} intervals are too few for {n_seg} path segments "
            f"(need n_grid >= {n_seg})")
    n_grid = int(n_grid)
    share = np.diff(knots) * n_grid
    counts = np.maximum(np.floor(share).astype(int), 1)
    while counts.sum() < n_grid:  # hand out the remainder by largest shortfall
        counts[np.argmax(share - counts)] += 1
    while counts.sum() > n_grid:
        j = np.argmax(np.where(counts > 1, counts - share, -np.inf))
        counts[j] -= 1
    pieces = [np.linspace(knots[i], knots[i + 1], counts[i] + 1)[:-1] for i in range(n_seg)]
    s = np.concatenate(pieces + [knots[-1:]])
    segment = np.repeat(np.arange(n_seg), counts)
    knot_index = np.concatenate([[0], np.cumsum(counts)])
    s[knot_index] = knots  # exact knots, no rounding drift
    for arr in (s, segment, knot_index):
        arr.flags.writeable = False
    return Grid(s=s, segment=segment, knot_index=knot_index)


def grid_from_counts(knots, counts) -> Grid:
    """A grid with ``counts[i]`` uniform intervals on segment ``i`` (knots exact).

    Parameters
    ----------
    knots : array (n_c,)
        Increasing, from 0 to 1.
    counts : int array (n_c - 1,), each >= 1
    """
    knots = np.asarray(knots, dtype=float)
    counts = np.asarray(counts, dtype=int)
    n_seg = knots.size - 1
    if counts.shape != (n_seg,) or np.any(counts < 1):
        raise ProblemError(f"counts: expected {n_seg} interval counts >= 1, got "
                           f"{counts.tolist()}")
    if int(counts.sum()) > MAX_INTERVALS:
        raise ProblemError(f"counts: {int(counts.sum())} intervals is more than toptour builds "
                           f"({MAX_INTERVALS})")
    u = [np.arange(c) / c for c in counts]
    s = np.concatenate([knots[i] + (knots[i + 1] - knots[i]) * u[i] for i in range(n_seg)]
                       + [knots[-1:]])
    segment = np.repeat(np.arange(n_seg), counts)
    knot_index = np.concatenate([[0], np.cumsum(counts)])
    s[knot_index] = knots
    return Grid(s=s, segment=segment, knot_index=knot_index)

#: intervals per path segment when neither a total nor a per-segment count is given (the
#: paper's example: 11 points, 10 segments, N = 200)
DEFAULT_INTERVALS_PER_SEGMENT = 20


def resolve_n_grid(n_segments: int, n_grid=None, intervals_per_segment=None) -> int:
    """Total grid intervals N from a total or a per-segment count (not both).

    Parameters
    ----------
    n_segments : int
        Path segments (points - 1).
    n_grid : int, optional
        An explicit total N (the older API; shared among segments by :func:`make_grid`, so a
        count that is not a multiple of ``n_segments`` gives an uneven grid).
    intervals_per_segment : int, optional
        Intervals per segment; N = ``intervals_per_segment * n_segments``: every segment gets
        the same count, so the grid is mirror-symmetric (T(L) = T(reversed L) where the
        problem is) and a segment's program does not depend on its position in the order.

    Neither given: :data:`DEFAULT_INTERVALS_PER_SEGMENT` per segment.
    """
    n_segments = as_int("n_segments", n_segments, minimum=1)
    if n_grid is not None and intervals_per_segment is not None:
        raise ProblemError(f"n_grid: give either a total (n_grid={n_grid!r}) or a count per "
                           f"segment (intervals_per_segment={intervals_per_segment!r}), not both")
    if n_grid is not None:
        return as_int("n_grid", n_grid, minimum=1)
    k = DEFAULT_INTERVALS_PER_SEGMENT if intervals_per_segment is None else as_int(
        "intervals_per_segment", intervals_per_segment, minimum=1)
    total = k * n_segments
    if total > MAX_INTERVALS:
        raise ProblemError(f"intervals_per_segment: {k} intervals x {n_segments} segments = "
                           f"{total} is more than toptour builds ({MAX_INTERVALS})")
    return total
