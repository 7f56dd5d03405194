"""A progress bar for searches (tqdm): stage or generation, best T, evaluations, cache hits.

Quiet when standard error is not a terminal, or when asked (``progress=False``).
"""

from __future__ import annotations

import math
import sys


def _fmt(t: float) -> str:
    return f"{t:.5g}" if math.isfinite(t) else "inf"


class Progress:
    """Thin wrapper over ``tqdm``; does nothing when disabled.

    Parameters
    ----------
    enabled : bool or None
        None: only when ``sys.stderr`` is a terminal.
    """

    def __init__(self, enabled=None, evaluator=None):
        if enabled is None:
            enabled = bool(getattr(sys.stderr, "isatty", lambda: False)())
        self.enabled = bool(enabled)
        self.evaluator = evaluator
        self._bar = None

    def stage(self, desc: str, total: int | None = None, unit: str = "it") -> None:
        """Start a new bar for one stage (closing the previous one)."""
        self.close()
        if not self.enabled:
            return
        from tqdm.auto import tqdm

        self._bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False,
                         dynamic_ncols=True)

    def update(self, n: int = 1, best: float | None = None, **fields) -> None:
        if self._bar is None:
            return
        post = {}
        if best is not None:
            post["best"] = _fmt(best)
        ev = self.evaluator
        if ev is not None:
            post["evals"] = ev.n_evaluations
            post["hits"] = ev.n_cache_hits
        post.update({k: (_fmt(v) if isinstance(v, float) else v) for k, v in fields.items()})
        self._bar.set_postfix(post, refresh=False)
        self._bar.update(n)

    def set_done(self, n: int) -> None:
        """Move the bar to ``n`` done (for callbacks that report a running count)."""
        if self._bar is not None:
            self._bar.update(n - self._bar.n)

    def set_total(self, total: int) -> None:
        if self._bar is not None:
            self._bar.total = total
            self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
