"""``python -m validation [--quick] [--out DIR]``: run the validation suite, write the report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .suite import run


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m validation", description=__doc__)
    ap.add_argument("--quick", action="store_true",
                    help="reduced setting (few orders, small N; under a minute)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent,
                    help="output directory for report.md, results.json and figures/ "
                         "(default: validation/)")
    ap.add_argument("--seed", type=int, default=2024, help="seed of the random orders")
    args = ap.parse_args(argv)
    report = run(quick=args.quick, out_dir=args.out, seed=args.seed, log=print)
    print(f"wrote {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
