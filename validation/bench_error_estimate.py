"""Error-bar companion runs: one batch call against the Python loop of single runs.

``error_estimate=True`` runs each problem again at N/4, N/2 and N/4 at tenfold tighter
tolerances.  The library runs those companions as one batch
(:func:`counterbend.nonlinear.batch.simulate_companions`,
:func:`~counterbend.nonlinear.batch.periodic_companions`); before, they were a Python
loop of ``simulate`` / ``find_periodic`` calls, which :func:`loop_simulate_companions`
and :func:`loop_periodic_companions` keep as the reference (tests/test_error_estimate.py
checks that both give the very same numbers).

    python validation/bench_error_estimate.py [--N 80] [--repeats 9] [--sweep 16] [--write [FILE]]

Times, medians of ``--repeats``, batch and loop alternating in one run (the machine is
shared: compare the ratios, not the absolute times):

* the companions alone of the paper's case (mu = 100, gamma = 0, Sp = 4, A = 0.4362):
  the simulate route (one beat from the linear start, rtol 1e-6) and the periodic route
  (find_periodic, rtol 1e-9, tol 1e-7);
* the whole ``simulate`` / ``find_periodic`` call with ``error_estimate=True`` (the run
  at N is the same both ways);
* ``--sweep K``: the companions of K problems (Sp over [2, 8]) in one batch call (what a
  sweep batch does) against K loops.
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from dataclasses import replace

import numpy as np

from counterbend.nonlinear import (Actuation, BundleParameters, Numerics, Recording,
                                   SimulationFailed, find_periodic, simulate)
from counterbend.nonlinear.batch import companion_runs, periodic_companions, simulate_companions
from counterbend.nonlinear.stops import RunStatus
from counterbend.nonlinear.units import ParameterWarning
from counterbend.validation._record import add_write_option, write_results

__all__ = ["loop_periodic_companions", "loop_simulate_companions", "main"]

PAPER = BundleParameters(mu=100.0, gamma=0.0, Sp=4.0)
A = 0.4362


def _gather(runs, results, wall):
    """apply_estimate's keywords from the loop's results (the first failure ends it)."""
    out = dict(companions=[], tight=None, tight_rtol=next((r for _, r, _, t in runs if t),
                                                          float("nan")),
               failure=None, wall_s=wall)
    for (n, r, _, tighter), res in zip(runs, results):
        if RunStatus.of(res.status) is RunStatus.FAILED:
            out["failure"] = (f"N = {n}{' at rtol ' + format(r, 'g') if tighter else ''}: "
                              f"{res.status.split(': ', 1)[-1]}")
            break
        if tighter:
            out["tight"] = res
        else:
            out["companions"].append(res)
    return out


def loop_simulate_companions(params, scene, levels, rtol, atol, n_frames=101,
                             frame_interval=None, numerics=None):
    """The companions of simulate's error estimate as the Python loop of single runs
    (the reference of :func:`~counterbend.nonlinear.batch.simulate_companions`)."""
    num = numerics or Numerics()
    frames = tuple(scene.error_frame_observables)     # a relaxation's: its energies
    rec = Recording(n_frames=n_frames if frames else 2,
                    frame_interval=frame_interval if frames else None, observables=frames)
    wall0 = time.perf_counter()
    runs, results = companion_runs(levels, rtol, atol), []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterWarning)
        for n, r, a, _ in runs:
            try:
                results.append(simulate(
                    params, scene, numerics=replace(num, N=n, rtol=r, atol=a,
                                                    error_estimate=False), recording=rec))
            except SimulationFailed as exc:
                results.append(exc.result)
    return _gather(runs, results, time.perf_counter() - wall0)


def loop_periodic_companions(params, scene, levels, rtol, atol, tol, warmup, maxiter=50,
                             solver="anderson", method="auto"):
    """The companions of find_periodic's error estimate as the Python loop of single
    find_periodic calls: (apply_estimate's keywords, converged)."""
    wall0 = time.perf_counter()
    runs, results, converged = companion_runs(levels, rtol, atol), [], True
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterWarning)
        for n, r, a, tighter in runs:
            res, inf = find_periodic(params, scene, N=n, rtol=r, atol=a,
                                     tol=tol / 10.0 if tighter else tol, maxiter=maxiter,
                                     n_frames=2, warmup=warmup, solver=solver, method=method)
            converged = converged and inf.converged
            results.append(res)
    return _gather(runs, results, time.perf_counter() - wall0), converged


def _median_pair(fa, fb, repeats):
    """Medians of fa() and fb() wall times, alternating (fa first, then fb, ...)."""
    ta, tb = [], []
    for _ in range(repeats):
        for f, t in ((fa, ta), (fb, tb)):
            t0 = time.perf_counter()
            f()
            t.append(time.perf_counter() - t0)
    return float(np.median(ta)), float(np.median(tb))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--N", type=int, default=80)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--sweep", type=int, default=0, metavar="K",
                    help="also K problems' companions in one call against K loops")
    add_write_option(ap, "bench_error_estimate")
    args = ap.parse_args(argv)
    N = args.N
    levels = [N // 4, N // 2]
    beat = Actuation(amplitude=A, periods=1, start="linear")
    rows = []

    def row(name, tb, tl):
        rows.append((name, tb, tl))
        print(f"{name:58s} batch {1e3 * tb:8.2f} ms   loop {1e3 * tl:8.2f} ms   "
              f"loop/batch {tl / tb:5.2f}", flush=True)

    # warm both paths (numba caches, the batch's compiled loops)
    simulate_companions([(PAPER, beat, levels, 1e-6, 1e-8)], 2, None)
    loop_simulate_companions(PAPER, beat, levels, 1e-6, 1e-8)
    periodic_companions([(PAPER, beat, levels, 1e-9, 1e-11, 1e-7, 0)])
    loop_periodic_companions(PAPER, beat, levels, 1e-9, 1e-11, 1e-7, 0)
    print(f"paper's case, N = {N} (levels {levels} + {levels[0]} at rtol/10), medians of "
          f"{args.repeats}, alternating; load {', '.join(f'{x:.1f}' for x in __import__('os').getloadavg())}")
    row("simulate route: companions (1 beat, rtol 1e-6)",
        *_median_pair(lambda: simulate_companions([(PAPER, beat, levels, 1e-6, 1e-8)], 2, None),
                      lambda: loop_simulate_companions(PAPER, beat, levels, 1e-6, 1e-8),
                      args.repeats))
    row("periodic route: companions (rtol 1e-9, tol 1e-7)",
        *_median_pair(lambda: periodic_companions([(PAPER, beat, levels, 1e-9, 1e-11, 1e-7, 0)]),
                      lambda: loop_periodic_companions(PAPER, beat, levels, 1e-9, 1e-11, 1e-7, 0),
                      args.repeats))
    whole_s = lambda: simulate(PAPER, beat, N=N, n_frames=2, observables=(),  # noqa: E731
                               error_estimate=True)
    plain_s = lambda: simulate(PAPER, beat, N=N, n_frames=2, observables=())  # noqa: E731
    tw, tp = _median_pair(whole_s, plain_s, args.repeats)
    print(f"{'simulate(error_estimate=True) whole call':58s} {1e3 * tw:8.2f} ms   "
          f"(plain run at N {1e3 * tp:.2f} ms: the estimate costs {tw / tp:.2f}x)")
    whole = [("simulate, one beat", tw, tp)]
    whole_p = lambda: find_periodic(PAPER, beat, N=N, n_frames=2,  # noqa: E731
                                    error_estimate=True)
    plain_p = lambda: find_periodic(PAPER, beat, N=N, n_frames=2)  # noqa: E731
    tw, tp = _median_pair(whole_p, plain_p, args.repeats)
    print(f"{'find_periodic(error_estimate=True) whole call':58s} {1e3 * tw:8.2f} ms   "
          f"(plain at N {1e3 * tp:.2f} ms: the estimate costs {tw / tp:.2f}x)")
    whole.append(("find_periodic", tw, tp))
    if args.sweep:
        K = args.sweep
        bundles = [BundleParameters(mu=100.0, gamma=0.0, Sp=float(sp))
                   for sp in np.linspace(2.0, 8.0, K)]
        probs = [(b, beat, levels, 1e-9, 1e-11, 1e-7, 0) for b in bundles]
        tb, tl = _median_pair(
            lambda: periodic_companions(probs),
            lambda: [loop_periodic_companions(b, beat, levels, 1e-9, 1e-11, 1e-7, 0)
                     for b in bundles], max(1, args.repeats // 3))
        row(f"periodic route: {K} problems' companions, per problem", tb / K, tl / K)
    if args.write:
        write_results(
            args.write, "Error bars: cost", script=__file__, argv=argv,
            data=dict(companions=rows, whole=whole),
            settings=f"The paper's case (mu = 100, gamma = 0, Sp = 4, A = {A:g}), N = {N} (levels "
                     f"{levels} and {levels[0]} at tenfold tighter tolerances), wall clock, "
                     f"medians of {args.repeats}, the two ways alternating.",
            body="| call | with `error_estimate=True` (ms) | plain run at N (ms) | ratio |\n"
                 "|---|---|---|---|\n"
                 + "\n".join(f"| `{n}` | {1e3 * a:.3g} | {1e3 * b:.3g} | {a / b:.2f} |" for n, a, b in whole)
                 + "\n\nThe coarse levels alone, one batch call against a loop of single calls:\n\n"
                 "| companions | batch (ms) | loop (ms) | loop / batch |\n|---|---|---|---|\n"
                 + "\n".join(f"| {n} | {1e3 * a:.3g} | {1e3 * b:.3g} | {b / a:.2f} |" for n, a, b in rows))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
