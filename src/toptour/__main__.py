"""``python -m toptour``: the paper's example, one order, convex solve cross-checked by toppra."""

from __future__ import annotations

import sys

import toptour


def main() -> int:
    prob = toptour.paper_example()
    order = list(range(prob.n_points))
    print("toptour: paper example (planar two-link arm, 11 points, |tau| <= 140 N·m, "
          "rest to rest)")
    print(f"order {order}")
    for method, scheme in (("convex", "hull"), ("convex", "interpolation"),
                           ("toppra", "interpolation")):
        r = prob.evaluate(order, method=method, scheme=scheme)
        print(f"  {method:7s} {scheme:14s} status={r.status:9s} T={r.duration:.6f} s  "
              f"worst limit use on dense resampling {r.worst_limit_ratio:.4f}  "
              f"({r.stats.total_time * 1e3:.1f} ms)")
    print(f"tool path length {prob.timing(order).tool_path_length():.4f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
