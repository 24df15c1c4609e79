"""Accuracy of counterbend.linear.propulsive_force against a 130-digit mpmath closed form.

    python validation/accuracy_linear.py [--points 60] [--seed 1]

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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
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


if __name__ == "__main__":
    main()
