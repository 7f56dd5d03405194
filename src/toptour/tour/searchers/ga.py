"""The paper's genetic algorithm (section 3.2, Tables 1-2), organised like the classic tsp_ga.

Each generation evaluates the whole population (``pop_size`` orders), then shuffles it into
groups of 4. Each group's best order passes unchanged to the next generation, together with
three mutants of it, one per operator, each between two random positions ``I < J``:

- flip: reverse ``L[I..J]``;
- swap: exchange ``L[I]`` and ``L[J]``;
- slide: move ``L[I]`` to position ``J``, shifting ``L[I+1..J]`` one place left.

So 25% of each generation are kept and 75% are mutants, 25% per operator (Table 2's
"total mutation rate 75%: flip 25%, swap 25%, slide 25%"). There is no crossover (tsp_ga
has none either). ``pop_size = 40, max_gen = 100`` is 4000 order evaluations, the kept
orders answered by the cache.

With several configurations per point (a generalized TSP) the nodes carry their
configuration through the three moves, and each mutant additionally changes the
configuration of one random point with probability ``config_rate``; this is an extension,
not in the paper.

Every random number is drawn here, in a fixed sequence independent of the evaluation, so a
seed reproduces a run whatever the number of workers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._validate import as_int
from ...errors import ProblemError
from .base import BudgetOptions, Outcome, Searcher, register


def mutants(tour: np.ndarray, I: int, J: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(flip, swap, slide) of ``tour`` between positions ``I < J``."""
    flip = tour.copy()
    flip[I:J + 1] = tour[I:J + 1][::-1]
    swap = tour.copy()
    swap[I], swap[J] = tour[J], tour[I]
    slide = tour.copy()
    slide[I:J + 1] = np.roll(tour[I:J + 1], -1)
    return flip, swap, slide


@dataclass(frozen=True)
class GaOptions(BudgetOptions):
    """The GA's settings (Table 2): ``pop_size`` (a positive multiple of 4) and ``max_gen``;
    ``config_rate``: the probability that a mutant also changes one point's configuration
    (several configurations per point only)."""

    pop_size: int = 40
    max_gen: int = 100
    config_rate: float = 0.5

    def __post_init__(self):
        super().__post_init__()
        as_int("pop_size", self.pop_size, minimum=4)
        if self.pop_size % 4:
            raise ProblemError(f"pop_size: expected a positive multiple of 4, got "
                               f"{self.pop_size!r}")
        as_int("max_gen", self.max_gen, minimum=1)
        if isinstance(self.config_rate, bool) or not isinstance(
                self.config_rate, (int, float)) or not 0.0 <= float(self.config_rate) <= 1.0:
            raise ProblemError(f"config_rate: expected a probability in [0, 1], got "
                               f"{self.config_rate!r}")


def _evaluate(evaluator, pop, budget, chunk: int = 8) -> np.ndarray:
    """T of a population, in chunks with the time limit checked between them (orders not
    reached before it count as inf; the generation is then the last)."""
    if budget is None or budget.time_limit is None:
        return evaluator.evaluate(pop)
    T = np.full(len(pop), np.inf)
    for c in range(0, len(pop), chunk):
        if c and budget.time_up():
            break
        T[c:c + chunk] = evaluator.evaluate(pop[c:c + chunk])
    return T


def run_ga(evaluator, rng: np.random.Generator, options: GaOptions = GaOptions(),
           progress=None, initial=None, budget=None) -> Outcome:
    """Run the GA on ``evaluator``; returns the best tour, its T, the history and details.

    Parameters
    ----------
    evaluator : toptour.tour.evaluator.Evaluator
    rng : numpy.random.Generator
    options : GaOptions
    initial : sequence of tours, optional
        Tours (node sequences) placed first in the initial population; the rest is random.
    budget : Budget, optional
        Checked after every generation.
    """
    pop_size, max_gen, config_rate = options.pop_size, options.max_gen, options.config_rate
    nodes = evaluator.nodes
    n = nodes.n_points
    pop = np.array([nodes.random_tour(rng) for _ in range(pop_size)], dtype=int)
    for i, t in enumerate(list(initial or [])[:pop_size]):
        pop[i] = np.asarray(t, dtype=int)
    best, best_tour, best_gen = np.inf, tuple(pop[0].tolist()), 0
    history = []
    if progress is not None:
        progress.stage("GA generation", total=max_gen, unit="gen")
    for gen in range(1, max_gen + 1):
        T = _evaluate(evaluator, pop, budget)
        i = int(np.argmin(T))
        if T[i] < best:
            best, best_tour, best_gen = float(T[i]), tuple(pop[i].tolist()), gen
        history.append({"generation": gen, "evaluations": evaluator.n_evaluations,
                        "distinct": evaluator.n_distinct, "best": best,
                        "generation_best": float(T[i]),
                        "feasible": int(np.isfinite(T).sum())})
        if progress is not None:
            progress.update(1, best=best)
        if gen == max_gen or n < 2 or (budget is not None and budget.exhausted()):
            break
        new = np.empty_like(pop)
        perm = rng.permutation(pop_size)
        for g in range(0, pop_size, 4):
            idx = perm[g:g + 4]
            parent = pop[idx[int(np.argmin(T[idx]))]]
            I, J = np.sort(rng.choice(n, size=2, replace=False))
            kids = mutants(parent, int(I), int(J))
            new[g] = parent
            for j, kid in enumerate(kids):
                if nodes.multi:
                    change = rng.random() < config_rate
                    pos = int(rng.integers(n))
                    if change:
                        kid[pos] = nodes.other_config(int(kid[pos]), rng)
                new[g + 1 + j] = kid
        pop = new
    return Outcome(tour=best_tour, best=best, history=history,
                   extra={"best_generation": best_gen, "pop_size": int(pop_size),
                          "max_gen": int(max_gen), "generations": len(history)})


def _run(ctx, options: GaOptions) -> Outcome:
    return run_ga(ctx.evaluator, ctx.rng, options, progress=ctx.progress, budget=ctx.budget)


register(Searcher(
    name="ga", run=_run, options=GaOptions,
    description="the paper's GA (Table 1-2) as in tsp_ga: groups of 4, keep the best, add its "
                "flip, swap and slide mutants"))
