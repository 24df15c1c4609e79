"""Benchmark of the nonlinear simulator against the linear theory.

Actuation at Sp = 4, A = 0.05 (mu = 0 and mu = 100, gamma = 0): for each N,
the periodic state is found by shooting (find_periodic, started from the
linear solution, start="linear"), then one beat is timed from that state
(median of repeats, after numba compilation). Accuracy: relative error of
the first-harmonic amplitude of the last segment's angle (s = 1 - h/2)
against the linear theory at the same s.

    python validation/bench_nonlinear.py [--json PATH] [--N 20 40 ...]
        [--method auto LSODA ChainBDF] [--rtol 1e-6] [--repeats 3] [--clock wall|cpu]
        [--write [FILE]]

--clock cpu times each beat by the process's CPU time (time.process_time) instead of
the wall clock: on a shared machine it leaves out the time spent waiting for a core
(the solver runs on one thread), so old/new comparisons (bench_compare.py) are stable.
"""
import argparse
import json
import math
import sys
import time
import warnings

import numpy as np

from counterbend.nonlinear import Actuation, BundleParameters, find_periodic, simulate
from counterbend.nonlinear.scenes import linear_actuation, segment_midpoints
from counterbend.validation._record import add_write_option, write_results

SP = 4.0
AMPLITUDE = 0.05
CASES = ((0.0, 0.0), (100.0, 0.0))
NS = (20, 40, 80, 160, 320, 1000)


def tip_reference_amplitude(mu, gamma, N):
    """Linear first-harmonic amplitude at the last segment midpoint."""
    lin = linear_actuation(SP, mu, gamma, AMPLITUDE)
    s = segment_midpoints(N)[-1:]
    t = 2 * np.pi * np.arange(256) / 256
    th = np.array([np.asarray(lin.theta(s, tt), float)[0] for tt in t])
    return math.hypot(2 * np.mean(th * np.cos(t)), 2 * np.mean(th * np.sin(t)))


def run_case(mu, gamma, N, method, rtol, repeats, clock="wall"):
    p = BundleParameters(mu=mu, gamma=gamma, Sp=SP)
    atol = rtol * AMPLITUDE  # absolute scale of theta; tighter trips LSODA at N = 1000
    t0 = time.perf_counter()
    # shooting: integrator tolerance 1e-7 (tighter fails at N = 1000: the
    # right-hand side's round-off is amplified by the stiffness ~ N^4/Sp^4),
    # residual target 2e-6 A
    rtol_p = min(rtol, 1e-7)
    per, info = find_periodic(p, Actuation(amplitude=AMPLITUDE, periods=1, start="linear"),
                              N=N, rtol=rtol_p, atol=rtol_p * AMPLITUDE,
                              tol=2e-6 * AMPLITUDE, method=method, n_frames=2)
    wall_periodic = time.perf_counter() - t0
    x0 = per.theta[0]
    beat = Actuation(amplitude=AMPLITUDE, periods=1)
    walls, res = [], None
    for _ in range(repeats):
        c0 = time.process_time()
        res = simulate(p, beat, N=N, rtol=rtol, atol=atol, method=method, n_frames=2,
                       initial=x0)
        walls.append(res.stats.wall_s if clock == "wall" else time.process_time() - c0)
    ref = tip_reference_amplitude(mu, gamma, N)
    return dict(N=N, mu=mu, gamma=gamma, Sp=SP, amplitude=AMPLITUDE, method=res.stats.method,
                method_requested=method,
                rtol=rtol, wall_s_per_beat=float(np.median(walls)),
                wall_s_periodic=wall_periodic, periodic_residual=info.residual,
                map_evaluations=info.map_evaluations,
                rel_error=abs(res.harmonic_amplitude[-1] / ref - 1.0),
                upsilon_x=res.upsilon_x, nfev=res.stats.nfev, njev=res.stats.njev,
                nlu=res.stats.nlu, steps=res.stats.steps)


def cost_exponent(records, n_min=80):
    """Least-squares slope of log(wall per beat) vs log N for N >= n_min,
    over the records of the integrator used at the largest N."""
    if not records:
        return float("nan")
    method = max(records, key=lambda x: x["N"])["method"]
    r = [x for x in records if x["N"] >= n_min and x["method"] == method]
    if len(r) < 2:
        return float("nan")
    return float(np.polyfit(np.log([x["N"] for x in r]),
                            np.log([x["wall_s_per_beat"] for x in r]), 1)[0])


def markdown(records):
    """One row per N: per case and method, the error, ms per beat and ms to the periodic state."""
    ok = [r for r in records if "failed" not in r]
    cols = list(dict.fromkeys((r["method_requested"], r["mu"]) for r in ok))
    head = ["N"] + [f"{m}, μ = {mu:g}: {what}" for m, mu in cols
                    for what in ("error", "ms per beat", "ms to periodic")]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for N in sorted({r["N"] for r in records}):
        row = [str(N)]
        for m, mu in cols:
            r = [x for x in ok if (x["method_requested"], x["mu"], x["N"]) == (m, mu, N)]
            row += ([f"{r[0]['rel_error']:.2e}", f"{1e3 * r[0]['wall_s_per_beat']:.2g}",
                     f"{1e3 * r[0]['wall_s_periodic']:.3g}"] if r else ["failed", "", ""])
        lines.append("| " + " | ".join(row) + " |")
    for m, mu in cols:
        rows = [x for x in ok if (x["method_requested"], x["mu"]) == (m, mu)]
        if math.isnan(cost_exponent(rows)):
            continue
        lines.append(f"\n{m}, μ = {mu:g}: cost per beat ~ N^p over N >= 80, p = {cost_exponent(rows):.2f}")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the records to this path")
    ap.add_argument("--N", type=int, nargs="+", default=list(NS))
    ap.add_argument("--method", nargs="+", default=["auto"],
                    help="one or more of auto, LSODA, BDF, Radau, ChainBDF, CompiledBDF")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="time a beat by the wall clock or by the process's CPU time")
    add_write_option(ap, "bench_nonlinear")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore", RuntimeWarning)
    # compile / load the numba cache outside the timings
    for method in args.method:
        for n in (8, 200):
            simulate(BundleParameters(Sp=SP), Actuation(amplitude=AMPLITUDE, periods=1), N=n,
                     n_frames=2, method=method)
    records = []
    print(f"{'method':>8} {'mu':>5} {'gamma':>5} {'N':>5} {'rel_error':>10} {'s/beat':>9} "
          f"{'s periodic':>10} {'nlu':>5} {'njev':>5} {'nfev':>6}")
    for method in args.method:
        for mu, gamma in CASES:
            rows = []
            for N in args.N:
                try:
                    r = run_case(mu, gamma, N, method, args.rtol, args.repeats, args.clock)
                except RuntimeError as exc:   # e.g. LSODA at N = 1000
                    print(f"{method:>8} {mu:5g} {gamma:5g} {N:5d}  failed: {exc}", flush=True)
                    records.append(dict(N=N, mu=mu, gamma=gamma, method=method,
                                        failed=str(exc)))
                    continue
                rows.append(r)
                print(f"{r['method']:>8} {mu:5g} {gamma:5g} {N:5d} {r['rel_error']:10.2e} "
                      f"{r['wall_s_per_beat']:9.4f} {r['wall_s_periodic']:10.3f} {r['nlu']:5d} "
                      f"{r['njev']:5d} {r['nfev']:6d}", flush=True)
            last = rows[-1]["method"] if rows else "-"
            print(f"  cost exponent (wall per beat ~ N^p, N >= 80, {last}): "
                  f"p = {cost_exponent(rows):.2f}")
            records.extend(rows)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(records, fh, indent=2)
    if args.write:
        write_results(
            args.write, "Simulator: error and cost per beat against N", script=__file__,
            argv=argv, data=records, body=markdown(records),
            settings=f"Actuation Sp = {SP:g}, A = {AMPLITUDE:g}, gamma = 0; the periodic state by "
                     f"find_periodic from the linear start, then one beat from it timed "
                     f"({args.clock} clock: the step loop of simulate, 2 frames, median of "
                     f"{args.repeats}), rtol {args.rtol:g}. Error: relative error of the tip "
                     "segment's first-harmonic amplitude against the linear theory at the same s "
                     "(at large N it levels off at the O(A^2) nonlinear part). ms to periodic: the "
                     "shooting plus its recorded beat, wall clock.")
    return records


if __name__ == "__main__":
    main(sys.argv[1:])
