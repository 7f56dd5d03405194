"""The exact searcher: dynamic program (prescribed knot speeds) or branch and bound (rest to
rest) over segment times; see :mod:`toptour.tour.exact`."""

from __future__ import annotations

from dataclasses import dataclass

from ..._validate import as_int, as_positive_float
from ..exact import exact_search
from .base import BudgetOptions, Outcome, Searcher, register
from .exhaustive import exhaustive


@dataclass(frozen=True)
class ExactOptions(BudgetOptions):
    """``gap_tol``: relative gap at which the branch and bound counts as closed; ``batch``:
    orders evaluated together in it; ``max_dp_bytes``: memory allowed for the dynamic
    program's table (bytes)."""

    gap_tol: float = 1e-6
    batch: int = 16
    max_dp_bytes: float = 1.5e9

    def __post_init__(self):
        super().__post_init__()
        as_positive_float("gap_tol", self.gap_tol, allow_zero=True)
        as_int("batch", self.batch, minimum=1)
        as_positive_float("max_dp_bytes", self.max_dp_bytes)


def _run(ctx, options: ExactOptions) -> Outcome:
    if ctx.problem.n_points <= 3:  # no interior segment: every order is quickly enumerated
        return exhaustive(ctx)
    out = exact_search(ctx.evaluator, ctx.budget, progress=ctx.progress,
                       gap_tol=options.gap_tol, batch=options.batch,
                       max_dp_bytes=options.max_dp_bytes)
    return Outcome(tour=out["tour"], best=out["best"], proven=out["proven"], gap=out["gap"],
                   lower_bound=out.get("lower_bound"), history=out["history"],
                   extra=out["extra"])


register(Searcher(name="exact", run=_run, options=ExactOptions, proves=True,
                  description="knot speeds prescribed: dynamic program over (visited set, last "
                              "three) on exact 4-point segment times; rest to rest: branch and "
                              "bound on per-segment lower bounds"))
