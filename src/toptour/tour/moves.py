"""Moves on an open path (a sequence of nodes): the neighbourhoods every local searcher uses.

- segment reversals: ``t[i..j]`` reversed, ``i < j`` (2-opt for an open path);
- block moves: a block of 1, 2 or 3 consecutive nodes moved to another place (or-opt);
- swaps: ``t[i]`` and ``t[j]`` exchanged, ``j > i + 1``.
"""

from __future__ import annotations

from collections.abc import Iterator


def moves(tour, blocks=(1, 2, 3), swaps: bool = True) -> Iterator[tuple[int, ...]]:
    """Every sequence one move away from ``tour`` (duplicates possible, ``tour`` itself not)."""
    t = tuple(int(i) for i in tour)
    n = len(t)
    for i in range(n - 1):
        for j in range(i + 1, n):
            yield t[:i] + t[i:j + 1][::-1] + t[j + 1:]
    for b in blocks:
        for i in range(n - b + 1):
            block, rest = t[i:i + b], t[:i] + t[i + b:]
            for p in range(len(rest) + 1):
                if p != i:
                    yield rest[:p] + block + rest[p:]
    if swaps:
        for i in range(n - 2):
            for j in range(i + 2, n):
                s = list(t)
                s[i], s[j] = s[j], s[i]
                yield tuple(s)


def neighbours(tour, nodes=None) -> list[tuple[int, ...]]:
    """Every distinct neighbour of ``tour``, without ``tour``: the moves above and, with several
    configurations per point (``nodes.multi``), one point's configuration changed."""
    t = tuple(int(i) for i in tour)
    out = dict.fromkeys(moves(t))
    if nodes is not None and nodes.multi:
        for i, node in enumerate(t):
            p = nodes.point[node]
            for alt in range(nodes.offset[p], nodes.offset[p + 1]):
                if alt != node:
                    out.setdefault(t[:i] + (int(alt),) + t[i + 1:], None)
    out.pop(t, None)
    return list(out)


__all__ = ["moves", "neighbours"]
