"""Accuracy of counterbend.linear.propulsive_force against a 130-digit mpmath closed form.

    python validation/accuracy_linear.py [--points 60] [--seed 1] [--write [FILE]]

Random points with 1e-3 <= Sp <= 100, mu in {0} or 1e-2..1e4, gamma in {0, 1} or (0, 1);
prints the worst and median relative error (the reference is tests/mp_reference.py).
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
import mp_reference  # noqa: E402

from counterbend.linear import propulsive_force  # noqa: E402
from counterbend.validation._record import add_write_option, write_results  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
    add_write_option(ap, "accuracy_linear")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    errs = []
    for _ in range(args.points):
        sp = 10 ** rng.uniform(-3, 2)
        mu = 0.0 if rng.random() < 0.15 else 10 ** rng.uniform(-2, 4)
        g = rng.choice([0.0, 1.0, rng.random()])
        ref = mp_reference.upsilon_x(sp, mu, g, dps=130)
        errs.append(abs(propulsive_force(sp, mu, g, 1.0) / ref - 1))
    errs = np.array(errs)
    print(f"{args.points} random points: worst relative error {errs.max():.2e}, "
          f"median {np.median(errs):.2e}")
    if args.write:
        write_results(
            args.write, "Linear theory: Upsilon_x against a 130-digit closed form", script=__file__,
            argv=argv, settings=f"{args.points} random points (seed {args.seed}): 1e-3 <= Sp <= 100, "
            "mu = 0 or log-uniform in [1e-2, 1e4], gamma in {0, 1} or uniform in (0, 1); "
            "reference: tests/mp_reference.py (mpmath, 130 digits).",
            body="| points | worst relative error | median relative error |\n|---|---|---|\n"
                 f"| {args.points} | {errs.max():.1e} | {np.median(errs):.1e} |",
            data=dict(points=args.points, seed=args.seed, worst=float(errs.max()),
                      median=float(np.median(errs))))


if __name__ == "__main__":
    main()
