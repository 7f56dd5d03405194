"""Tour search: the visiting order (and configuration per point) of least traversal time.

:func:`search` runs one of the searchers -- the paper's GA (:mod:`.ga`), local search on the
true T (:mod:`.local`), a surrogate TSP seed (:mod:`.surrogate`), the exact dynamic program /
branch and bound over segment times (:mod:`.exact`) or exhaustive enumeration -- over a cache
of evaluated orders (:mod:`.cache`) and a process pool (:mod:`.parallel`), and returns a
:class:`SearchResult`.
"""

from .cache import Evaluator, make_evaluator, reversal_symmetry, segment_symmetry
from .configs import NodeSet, planar_configurations, shifted_configurations
from .exact import SegmentTables, build_tables, exact_search
from .ga import run_ga
from .local import local_search, neighbours
from .result import SearchResult
from .search import METHODS, search
from .surrogate import cost_matrix, open_path_tsp, surrogate_tour

__all__ = [
    "Evaluator", "METHODS", "NodeSet", "SearchResult", "SegmentTables", "build_tables",
    "cost_matrix", "exact_search", "local_search", "make_evaluator", "neighbours",
    "open_path_tsp", "planar_configurations", "reversal_symmetry", "run_ga", "search",
    "segment_symmetry", "shifted_configurations", "surrogate_tour",
]
