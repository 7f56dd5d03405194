"""Lower bounds on the least T over every order of a problem (placeholder)."""

from __future__ import annotations


def lower_bound(evaluator, budget=None):
    return None, {}
