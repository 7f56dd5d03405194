"""Tour search: the visiting order (and configuration per point) of least traversal time.

:class:`TraversalProblem` (task points, robot, limits) evaluates one order;
:func:`search` runs a registered searcher (:mod:`.searchers`) over an :class:`Evaluator`
(cache, reversal symmetry, process pool) and returns a :class:`SearchResult`.
"""

from .batch import evaluate_orders
from .evaluator import Answer, Evaluator, WorkerState, make_evaluator
from .nodes import NodeSet
from .problem import TraversalProblem, check_order
from .result import SEARCH_STATUSES, SearchResult
from .search import search
from .symmetry import reversal_symmetry, segment_symmetry

__all__ = [
    "Answer", "Evaluator", "NodeSet", "SEARCH_STATUSES", "SearchResult", "TraversalProblem",
    "WorkerState", "check_order", "evaluate_orders", "make_evaluator", "reversal_symmetry",
    "search", "segment_symmetry",
]
