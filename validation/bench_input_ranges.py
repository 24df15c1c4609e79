"""Where runs stop being meaningful: the measurements behind the input ranges.

    python -m counterbend.validation.bench_input_ranges            # all (~5 min)
    python -m counterbend.validation.bench_input_ranges mu         # one part: mu | Sp | N
    python -m counterbend.validation.bench_input_ranges --write    # also validation/results/bench_input_ranges.md

mu : Upsilon_x of a small-amplitude actuation (A = 0.05, start "linear", one beat,
     gamma = 0, Sp = 4, rtol 1e-8) against the linear theory for mu = 1e10..1e14:
     the error stays at the discretisation level up to mu = 1e12 and jumps beyond
     (-> BundleParameters MU_MAX = 1e11, a decade of margin).
Sp : the same against Sp at N = 40 and 320, mu = 100: small Sp (N/Sp > 1e4) takes
     1e4-1e5 steps and gives a wrong Upsilon_x, Sp/N >= 1 is off by ~100 %
     (-> simulation SEGMENTS_PER_SP_MAX, SP_PER_SEGMENT_MAX).
N  : relaxation (mu = 100, gamma = 0.5, arc 1, t = 0.01) at N = 1000..20000: steps,
     wall time, tracemalloc peak (O(N)) and the converged tip angle (-> N_MAX).
"""
import argparse
import math
import sys
import time
import tracemalloc
import warnings

from counterbend.linear import propulsive_force
from counterbend.nonlinear import Actuation, BundleParameters, Relaxation, simulate
from counterbend.nonlinear import parameters as _par
from counterbend.nonlinear import simulation as _sim
from counterbend.validation._record import add_write_option, write_results


def _upsilon(N, mu, Sp, start="linear", A=0.05):
    p = BundleParameters(mu=mu, gamma=0.0, Sp=Sp)
    ref = float(propulsive_force(Sp, mu, 0.0, A))
    t0 = time.perf_counter()
    try:
        r = simulate(p, Actuation(amplitude=A, periods=1, start=start), N=N, n_frames=2,
                     rtol=1e-8, atol=1e-10, max_steps=200_000)
        ups, steps = r.upsilon_x, r.stats.steps
    except Exception as exc:            # a run past the limits may fail: report it
        ups, steps = math.nan, f"failed: {str(exc)[:50]}"
    return dict(N=N, mu=mu, Sp=Sp, upsilon=ups, linear=ref, rel_err=abs(ups - ref) / abs(ref),
                steps=steps, wall_s=time.perf_counter() - t0)


def _unchecked(fn):
    """Run fn with simulate's own range checks relaxed (to measure beyond them)."""
    saved = (_par.MU_MAX, _sim.SEGMENTS_PER_SP_MAX, _sim.SP_PER_SEGMENT_MAX)
    _par.MU_MAX = math.inf
    _sim.SEGMENTS_PER_SP_MAX = _sim.SP_PER_SEGMENT_MAX = math.inf
    try:
        return fn()
    finally:
        _par.MU_MAX, _sim.SEGMENTS_PER_SP_MAX, _sim.SP_PER_SEGMENT_MAX = saved


def bench_mu():
    rows = []
    for N in (40, 160, 640):
        for mu in (1e10, 1e11, 1e12, 1e13, 1e14):
            rows.append(_unchecked(lambda: _upsilon(N, mu, 4.0)))
    return rows


def bench_sp():
    rows = []
    for N, sps in ((40, (1e-3, 1e-2, 1.0, 10.0, 40.0)), (320, (1e-2, 3e-2, 0.1))):
        for Sp in sps:
            rows.append(_unchecked(lambda: _upsilon(N, 100.0, Sp,
                                                    "rest" if Sp < 1 else "linear")))
    return rows


def bench_n():
    rows = []
    for N in (1000, 5000, 20000):
        tracemalloc.start()
        t0 = time.perf_counter()
        r = simulate(BundleParameters(mu=100, gamma=0.5),
                     Relaxation(initial=("arc", 1.0), duration=0.01), N=N, n_frames=2,
                     observables=())
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rows.append(dict(N=N, tip=f"{float(r.theta[-1, -1]):.10f}", steps=r.stats.steps,
                         wall_s=time.perf_counter() - t0, peak_MB=peak / 1e6))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parts", nargs="*", metavar="PART",
                    help="mu, Sp or N (default: all three, ~5 min)")
    add_write_option(ap, "bench_input_ranges")
    args = ap.parse_args(argv)
    for part in args.parts:           # (choices= refuses an empty list on Python 3.11)
        if part not in ("mu", "Sp", "N"):
            ap.error(f"PART must be mu, Sp or N, got {part!r}")
    warnings.simplefilter("ignore")
    tables = {}
    for part in args.parts or ["mu", "Sp", "N"]:
        tables[part] = []
        for row in {"mu": bench_mu, "Sp": bench_sp, "N": bench_n}[part]():
            tables[part].append(row)
            print(part, " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                 for k, v in row.items()), flush=True)
    if args.write:
        body = []
        for part, rows in tables.items():
            keys = list(rows[0])
            body += [f"**{part}**", "", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
            body += ["| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v)
                                       for v in r.values()) + " |" for r in rows] + [""]
        write_results(args.write, "Where runs stop being meaningful (the input ranges)",
                      script=__file__, argv=argv, data=tables, body="\n".join(body),
                      settings="mu and Sp: Upsilon_x of one beat (A = 0.05, start linear, gamma = 0, "
                               "rtol 1e-8) against the linear theory, the range checks lifted; "
                               "N: a relaxation (mu = 100, gamma = 0.5, arc 1, t = 0.01), wall "
                               "seconds and the tracemalloc peak.")


if __name__ == "__main__":
    main(sys.argv[1:])
