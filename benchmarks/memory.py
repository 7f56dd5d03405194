"""Peak memory (RSS) of a full paper run: the paper's GA (40 x 100) on section 4's example.

    python benchmarks/memory.py              # 2 workers
    python benchmarks/memory.py --workers 1  # serial, all in this process

Reports the peak resident set size of this process and of the largest worker process
(``getrusage``; Linux reports kilobytes), and their sum for the pool as an upper bound of the
run's footprint.
"""

from __future__ import annotations

import argparse
import resource
import time

import toptour


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--method", default="ga")
    args = ap.parse_args(argv)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    res = toptour.search(toptour.paper_example(), method=args.method, seed=0,
                         workers=args.workers, progress=False)
    wall = time.perf_counter() - t0
    me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    print(f"# memory: toptour.search(paper_example(), method={args.method!r}, "
          f"workers={args.workers}): T = {res.duration:.6f} s, {res.n_distinct} inner solves, "
          f"{wall:.1f} s")
    print("| process | peak RSS (MiB) |")
    print("|---|---|")
    print(f"| main (after imports: {before / 1024:.0f}) | {me / 1024:.0f} |")
    if args.workers > 1:
        print(f"| largest worker | {kids / 1024:.0f} |")
        print(f"| main + {args.workers} x largest worker (upper bound) | "
              f"{(me + args.workers * kids) / 1024:.0f} |")


if __name__ == "__main__":
    main()
