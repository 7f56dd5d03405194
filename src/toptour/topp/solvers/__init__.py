"""The inner back ends; importing this package registers each of them.

=============  ====================================================================
``ipm``        a banded interior-point method for this program (``"convex"``: its alias
               when numba is installed, else Clarabel's)
``clarabel``   the SOCP's cone matrices handed to Clarabel
``cvxpy``      the same SOCP in CVXPY, the readable reference
``toppra``     toppra's reachability analysis, the independent cross-check
``rbf``        the paper's radial-basis-function method (eq. 15-21)
=============  ====================================================================
"""

from . import clarabel_, cvxpy_, ipm, rbf, toppra_

__all__ = ["clarabel_", "cvxpy_", "ipm", "rbf", "toppra_"]
