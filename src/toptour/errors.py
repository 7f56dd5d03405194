"""toptour's exception tree.

Bad input raises :class:`ProblemError` (a :class:`ValueError`), naming the field and the value.
An infeasible order is *not* an exception: it is a result whose ``status`` is ``"infeasible"``.
:class:`SolverError` is for a back end that cannot run at all (not installed, misconfigured);
:class:`NoSolutionError` is raised when a caller asks a result without a solution for a trajectory.
"""

from __future__ import annotations


class ToptourError(Exception):
    """Base class of every exception toptour raises on purpose."""


class ProblemError(ToptourError, ValueError):
    """Invalid problem data: the message names the field and the offending value."""


class SolverError(ToptourError, RuntimeError):
    """A solver back end could not be run (missing package, unsupported option)."""


class NoSolutionError(ToptourError, RuntimeError):
    """The result has no solution (status other than optimal/inaccurate) to sample or inspect."""


__all__ = ["ToptourError", "ProblemError", "SolverError", "NoSolutionError"]
