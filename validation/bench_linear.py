"""Benchmark of the linear theory: Upsilon_x on a 100 x 100 (mu, gamma) grid at 50 Sp values,
and the sign map of its extremum with the separatrix (paper Fig. 5).

    python validation/bench_linear.py [--repeats 5] [--json PATH] [--write [FILE]]

Reports medians over repeats (the machine is shared: 2 cores).  BLAS is limited to one
thread (the 3x3 batched solves are tiny; thread pools only add contention).
"""
import argparse
import json
import platform
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

from counterbend.linear import extremum_sign_map, propulsive_force
from counterbend.validation._record import add_write_option, write_results


def grid_eval():
    mu = np.linspace(0.0, 1000.0, 100)
    gamma = np.linspace(0.0, 1.0, 100)
    sp = np.linspace(0.1, 5.0, 50)
    return propulsive_force(sp[None, None, :], mu[:, None, None], gamma[None, :, None])


def sign_map():
    return extremum_sign_map(np.linspace(0.0, 100.0, 100), np.linspace(0.0, 1.0, 100))


def timed(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter(); out = fn(); times.append(time.perf_counter() - t0)
    return (statistics.median(times) if times else float("nan")), times, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--map-repeats", type=int, default=1)
    ap.add_argument("--json", help="write the figures to this JSON file")
    add_write_option(ap, "bench_linear")
    args = ap.parse_args(argv)
    with threadpool_limits(1):
        grid_eval()                                      # warm-up (imports, caches)
        t_grid, all_grid, u = timed(grid_eval, args.repeats)
        t_map, all_map, m = timed(sign_map, max(args.map_repeats, 1))
    rec = {
        "machine": f"{platform.node()} {platform.processor() or platform.machine()} python {platform.python_version()}",
        "grid": {"shape": list(u.shape), "evaluations": int(u.size), "median_s": t_grid, "all_s": all_grid,
                 "finite": bool(np.all(np.isfinite(u)))},
        "sign_map": {"shape": list(m.value.shape), "median_s": t_map, "all_s": all_map,
                     "separatrix_points": int(m.separatrix_mu.size)},
    }
    print(f"Upsilon_x on 100 x 100 (mu, gamma) x 50 Sp = {u.size} values: median {t_grid:.3f} s "
          f"over {args.repeats} runs ({u.size / t_grid / 1e6:.2f} M evaluations/s)")
    print(f"sign map of the extremum, 100 x 100 (mu in [0,100], gamma in [0,1]) with separatrix "
          f"({m.separatrix_mu.size} points): median {t_map:.2f} s over {args.map_repeats} run(s)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rec, fh, indent=2)
    if args.write:
        write_results(
            args.write, "Linear theory: speed", script=__file__, argv=argv,
            settings=f"Wall-clock seconds, BLAS limited to one thread; the grid: median of "
                     f"{args.repeats} runs after a warm-up, the sign map: median of {max(args.map_repeats, 1)}.",
            body="| task | values | seconds |\n|---|---|---|\n"
                 f"| `propulsive_force` on 100 x 100 (mu, gamma) x 50 Sp | {u.size} | {t_grid:.2f} |\n"
                 f"| `extremum_sign_map` 100 x 100 (mu, gamma) with the separatrix (Fig. 5) | "
                 f"{m.value.size} | {t_map:.1f} |",
            data=rec)


if __name__ == "__main__":
    main()
