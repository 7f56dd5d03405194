"""The tour searchers, behind one registry (:mod:`.base`); importing this registers each.

=============  ==========================================================================
``ga``         the paper's GA (Table 1-2)
``local``      local search on the true T from a start or a surrogate seed
``ga+local``   the GA, then local search from its best
``surrogate``  open-path TSP (LKH) on a pairwise surrogate, evaluated once
``exact``      dynamic program / branch and bound over segment times (proves optimality)
``exhaustive`` every order (small n; proves optimality)
``scalable``   LKH start, local search on the true T with incremental move values, bound
``auto``       ``exact`` for small problems, else ``scalable``
=============  ==========================================================================
"""

from . import exact, exhaustive, ga, local, scalable, surrogate  # noqa: F401 - registers them
from .base import Budget, BudgetOptions, Outcome, SearchContext, Searcher, get, names, register

__all__ = ["Budget", "BudgetOptions", "Outcome", "SearchContext", "Searcher", "get", "names",
           "register"]
