"""The inner back ends; importing this package registers each of them.

=============  ====================================================================
``clarabel``   the SOCP's cone matrices handed to Clarabel (``"convex"`` is its alias)
``cvxpy``      the same SOCP in CVXPY, the readable reference
``toppra``     toppra's reachability analysis, the independent cross-check
``rbf``        the paper's radial-basis-function method (eq. 15-21)
=============  ====================================================================
"""

from . import clarabel_, cvxpy_, rbf, toppra_

__all__ = ["clarabel_", "cvxpy_", "rbf", "toppra_"]
