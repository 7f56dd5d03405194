"""The validation suite's own figures (RBF sweep, start from rest, convergence)."""

from __future__ import annotations

import numpy as np

from .cases import rbf_key


def _fig(figsize=(6.5, 4.2)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=100, layout="constrained")
    return fig, fig.add_subplot(1, 1, 1)


def fig_convergence(conv, path):
    fig, ax = _fig()
    lim = conv["limits"].get("convex/hull")
    if lim is None:
        return None
    T_inf = lim[0]
    for key, recs in conv["table"].items():
        ns = [r["N"] for r in recs if r["T"] is not None]
        ds = [abs(r["T"] - T_inf) / T_inf for r in recs if r["T"] is not None]
        ax.loglog(ns, np.maximum(ds, 1e-9), "o-", ms=3, label=key)
    ax.set_xlabel("N (grid intervals)")
    ax.set_ylabel("|T - T_inf| / T_inf")
    ax.set_title(f"Convergence in N (T_inf = {T_inf:.5f} s, Richardson on convex/hull)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(path)
    return path


def fig_rbf_sweep(summary, setting, path):
    fig, ax = _fig()
    for d in setting.rbf_deltas:
        ys = [summary.get(rbf_key(d, e), {}).get("ratio_median", float("nan"))
              for e in setting.rbf_eps]
        ax.semilogx(setting.rbf_eps, ys, "o-", label=f"delta = {d:g} ds")
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("eps / sigma (sigma: typical sdot^2 the limits allow)")
    ax.set_ylabel("median T_rbf / T_convex(hull)")
    ax.set_title("RBF: true traversal time relative to the convex optimum")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path)
    return path


def fig_startup(start, path):
    fig, ax = _fig()
    conv = start["convex"]
    m = conv.s <= 0.1
    ax.plot(conv.s[m], conv.a[m], "k-", lw=2, label="convex/hull")
    for (d, e), r in start["rbf"].items():
        if r.success:
            mm = r.s <= 0.1
            ax.plot(r.s[mm], r.a[mm], lw=1, label=f"rbf d={d:g}ds e={e:g}sig")
    ax.set_xlabel("s")
    ax.set_ylabel("a = sdot^2 (1/s^2)")
    ax.set_title("Start from rest: a(s) near s = 0")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(path)
    return path


# -- report -----------------------------------------------------------------------------------
