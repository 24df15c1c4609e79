"""The batch API against a Python loop of simulate / find_periodic, in the same run.

64 actuation problems (mu in {0, 10, 100, 1000} x gamma in {0, 0.5} x Sp in {2, 4, 6, 8}
x A in {0.05, 0.4362}) at N = 40, CompiledBDF for both:

* simulate: one beat from the linear periodic solution (start="linear", 2 frames, theta
  only), ``simulate_batch`` against ``[simulate(...) for ...]``;
* periodic: the periodic state (tol 1e-7, 2 frames, every observable as find_periodic
  records them), ``find_periodic_batch`` against ``[find_periodic(...) for ...]``.

* --fit: the finite-difference Jacobian of the fits (``fitting.estimator``), its
  columns simulated in one batch (``predict_many``) against one column at a time, for a
  synthetic beat (mu 40, gamma 0.2, Sp 3, A 0.05; fitted at N = 16) and relaxation
  (mu 50, gamma 0.7, mode 1 of amplitude 0.3; N = 24), at the true parameters;
* --sweep: the same 64 cases as a sweep file (periodic route, CompiledBDF), run by
  ``run_sweep`` with ``--workers`` worker processes, in batches (``batch_size=16``)
  against one case per call (``batch_size=1``); the worker start-up is in both.

The batch and the loop are timed alternately ``--repeats`` times (the machine is shared:
alternating keeps the ratio fair); reported: the median over the repeats of the wall
time per problem, their ratio, and the largest difference of Upsilon_x between the two
(the same steps are taken: round-off).

    python validation/bench_batch.py [--N 40] [--repeats 5] [--problems 64] [--fit] [--sweep]
        [--write [FILE]]
"""
import argparse
import itertools
import os
import sys
import tempfile
import time
import warnings

import numpy as np

from counterbend.nonlinear import (Actuation, BundleParameters, find_periodic,
                                   find_periodic_batch, simulate, simulate_batch)
from counterbend.nonlinear.fitting.data import shape_data
from counterbend.nonlinear.fitting.estimator import _Objective
from counterbend.nonlinear.fitting.models import BeatProblem, RelaxationProblem
from counterbend.nonlinear.fitting.synthetic import beat_data, relaxation_data
from counterbend.nonlinear.observers import OBSERVABLES
from counterbend.nonlinear.sweep import load_sweep_text, run_sweep
from counterbend.validation._record import add_write_option, write_results

SWEEP = """base = "actuation"
[axes]
"bundle.mu" = [0.0, 10.0, 100.0, 1000.0]
"bundle.gamma" = [0.0, 0.5]
"bundle.Sp" = [2.0, 4.0, 6.0, 8.0]
"scene.amplitude" = [0.05, 0.4362]
[numerics]
N = {N}
method = "CompiledBDF"
[record]
observables = ["upsilon_x", "tip_amplitude", "periodicity", "converged", "steps"]
"""

METHOD = "CompiledBDF"


def problems(n):
    grid = itertools.product((0.0, 10.0, 100.0, 1000.0), (0.0, 0.5), (2.0, 4.0, 6.0, 8.0),
                             (0.05, 0.4362))
    cases = list(grid)[:n]
    return ([BundleParameters(mu=mu, gamma=g, Sp=sp) for mu, g, sp, _ in cases],
            [Actuation(amplitude=a, periods=1.0, start="linear") for *_, a in cases])


def timed(f):
    t = time.perf_counter()
    out = f()
    return time.perf_counter() - t, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--problems", type=int, default=64)
    ap.add_argument("--sweep", action="store_true")
    ap.add_argument("--fit", action="store_true")
    ap.add_argument("--workers", type=int, default=1)
    add_write_option(ap, "bench_batch")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    bundles, scenes = problems(args.problems)
    B, N = len(bundles), args.N

    runs = {
        "simulate": (
            lambda: simulate_batch(bundles, scenes, N=N, n_frames=2, observables=()),
            lambda: [simulate(p, s, N=N, n_frames=2, observables=(), method=METHOD)
                     for p, s in zip(bundles, scenes)]),
        "periodic": (
            lambda: find_periodic_batch(bundles, scenes, N=N, n_frames=2,
                                        observables=OBSERVABLES),
            lambda: [find_periodic(p, s, N=N, n_frames=2, method=METHOD)[0]
                     for p, s in zip(bundles, scenes)]),
    }
    print(f"{B} actuation problems, N = {N}, {METHOD}, {args.repeats} repeats (medians; "
          "shared machine: batch and loop alternate)")
    print(f"{'task':>9} {'batch ms/problem':>17} {'loop ms/problem':>16} {'ratio':>6} "
          f"{'max |dUpsilon_x|':>17} {'failed':>6}")
    rows = []
    for name, (batched, loop) in runs.items():
        batched(), loop()                       # compile / load the caches
        tb, tl = [], []
        for _ in range(args.repeats):
            w, res_b = timed(batched)
            tb.append(w / B)
            w, res_l = timed(loop)
            tl.append(w / B)
        diff = max(abs(a.upsilon_x - b.upsilon_x) for a, b in zip(res_b, res_l))
        mb, ml = np.median(tb), np.median(tl)
        print(f"{name:>9} {1e3 * mb:17.3f} {1e3 * ml:16.3f} {ml / mb:6.2f} {diff:17.2e} "
              f"{len(res_b.failed):6d}", flush=True)
        rows.append(dict(task=name, batch_ms=1e3 * mb, loop_ms=1e3 * ml, ratio=ml / mb,
                         max_difference=diff, unit="problem"))
    if args.fit:
        rows += fit(args)
    if args.sweep:
        rows += sweep(args)
    if args.write:
        write_results(
            args.write, "Batches against a loop of single calls", script=__file__, argv=argv,
            data=rows,
            settings=f"{B} actuation problems (mu in {{0, 10, 100, 1000}} x gamma in {{0, 0.5}} x Sp in "
                     f"{{2, 4, 6, 8}} x A in {{0.05, 0.4362}}), N = {N}, {METHOD} both ways, batch and "
                     f"loop alternating, medians of {args.repeats} (wall clock). simulate: one beat "
                     "from the linear start, 2 frames; periodic: the periodic state, tol 1e-7; "
                     "fit: one finite-difference Jacobian of a fit, its columns as one batch or one "
                     f"at a time; sweep: the 64 cases by run_sweep, batch size 16 against 1, "
                     f"{args.workers} worker(s).",
            body="| task | batch ms | loop ms | loop / batch | max difference |\n|---|---|---|---|---|\n"
                 + "\n".join(f"| {r['task']} (per {r['unit']}) | {r['batch_ms']:.3g} | "
                              f"{r['loop_ms']:.3g} | {r['ratio']:.2f} | {r['max_difference']:.1e} |"
                              for r in rows))


def _fit_problems():
    """(name, problem, natural parameters, N): a small beat and relaxation from
    ``fitting.synthetic`` (simulated at N = 48)."""
    _, rows = relaxation_data(50.0, 0.7, time_scale=0.4, initial=("mode", 1, 0.3), n_times=7,
                              n_s=25, N=48)
    relax = RelaxationProblem(shape_data(rows[:, 1], rows[:, 2], t=rows[:, 0]))
    p_relax = {**relax.shape0, "mu": 50.0, "gamma": 0.7, "time_scale": 0.4}
    _, rows = beat_data(40.0, 0.2, 3.0, amplitude=0.05, frequency=25.0, n_times=12, n_s=11,
                        N=48)
    beat = BeatProblem(shape_data(rows[:, 1], rows[:, 2], t=rows[:, 0]), 25.0)
    p_beat = {**beat.drive0, "mu": 40.0, "gamma": 0.2, "Sp": 3.0}
    return [("beat", beat, p_beat, 16), ("relaxation", relax, p_relax, 24)]


def fit(args):
    """Jacobian columns in one batch against one at a time (same run, alternating)."""
    rows = []
    for name, problem, p, N in _fit_problems():
        x = problem.to_x(p)
        _, hi = problem.bounds()

        def jacobian(batched):
            if hasattr(problem, "_frames"):                # no cached periodic states
                problem._frames, problem._warm = {}, {}
            obj = _Objective(lambda z: problem.residuals(z, N, "nonlinear"), 1e-5, hi,
                             (lambda zs: problem.residuals_many(zs, N, "nonlinear"))
                             if batched else None)
            obj(x)
            return timed(lambda: obj.jacobian(x))

        jacobian(True)
        tb, tl, diff = [], [], 0.0
        for _ in range(args.repeats):
            w, Jb = jacobian(True)
            tb.append(w)
            w, Jl = jacobian(False)
            tl.append(w)
            diff = max(diff, float(np.max(np.abs(Jb - Jl))))
        mb, ml = np.median(tb), np.median(tl)
        print(f"{'fit ' + name:>14} Jacobian ({x.size} columns): batch {1e3 * mb:.1f} ms, "
              f"one at a time {1e3 * ml:.1f} ms, ratio {ml / mb:.2f}, max |dJ| {diff:.1e}",
              flush=True)
        rows.append(dict(task=f"fit {name}: Jacobian of {x.size} columns", batch_ms=1e3 * mb,
                         loop_ms=1e3 * ml, ratio=ml / mb, max_difference=diff, unit="Jacobian"))
    return rows


def sweep(args):
    """run_sweep in batches against one case per call (same run, alternating)."""
    with tempfile.TemporaryDirectory() as d:
        spec = load_sweep_text(SWEEP.format(N=args.N), os.path.join(d, "bench.toml"))
        B = spec.n_cases

        def run(size):
            out = os.path.join(d, f"b{size}.nc")
            w, store = timed(lambda: run_sweep(spec, out, workers=args.workers, force=True,
                                               batch_size=size))
            return w / B, store

        run(16)
        tb, tl = [], []
        for _ in range(args.repeats):
            tb.append(run(16)[0])
            tl.append(run(1)[0])
        mb, ml = np.median(tb), np.median(tl)
        print(f"{'sweep':>9} {1e3 * mb:17.3f} {1e3 * ml:16.3f} {ml / mb:6.2f} "
              f"{'(' + str(B) + ' cases, ' + str(args.workers) + ' workers)':>24}", flush=True)
    return [dict(task="sweep", batch_ms=1e3 * mb, loop_ms=1e3 * ml, ratio=ml / mb,
                 max_difference=float("nan"), unit="case")]


if __name__ == "__main__":
    main(sys.argv[1:])
