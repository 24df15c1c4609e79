"""CompiledBDF against ChainBDF: per-beat cost, interleaved in one run, and cold start.

The bench_nonlinear protocol (Sp = 4, A = 0.05, gamma = 0, mu = 0 and 100, one beat from
the periodic state, error of the tip's first-harmonic amplitude against the linear
theory), but the methods are timed alternately beat by beat (the machine is shared:
interleaving makes the ratio fair), and the cost exponent of CompiledBDF is fitted over
the N given. "periodic" is the time of find_periodic from the linear start (the shooting,
then one recorded beat; clock as --clock), "shooting" the wall time of the shooting alone. --clock wall times the
step loop of simulate (SolverStats.wall_s); --clock cpu the same beat's step loop
(StiffIntegrator.integrate, no frames) by the process's CPU time, which leaves out the
waiting for a core on a loaded machine.
--cold: seconds for a fresh Python process to import counterbend and finish its first
beat (N = 40) with the numba cache warm, by the wall clock and by the process's CPU time.

ChainBDF is, since the scipy graft was removed, the same BDF loop as CompiledBDF run by
the interpreter on the model's Python interface (identical steps); the comparison with
the earlier scipy-based ChainBDF is in the README (measured at commit d6e5172).

    python validation/bench_compiled.py [--N 40 80 320 1000] [--repeats 7] [--cold]
        [--methods ChainBDF CompiledBDF] [--clock wall|cpu] [--periodic-repeats 1]
        [--write [FILE]]
"""
import argparse
import math
import subprocess
import sys
import time
import warnings

import numpy as np

from counterbend.nonlinear import Actuation, BundleParameters, find_periodic, simulate
from counterbend.nonlinear.solvers import StiffIntegrator
from counterbend.validation._record import add_write_option, write_results

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from bench_nonlinear import AMPLITUDE, SP, tip_reference_amplitude  # noqa: E402

METHODS = ("ChainBDF", "CompiledBDF")
REFERENCE = "CompiledBDF"
COLD = ("import time, resource; t = time.perf_counter(); "
        "from counterbend.nonlinear import Actuation, BundleParameters, simulate; "
        "simulate(BundleParameters(Sp=4), Actuation(amplitude=0.05, periods=1), N=40, "
        "n_frames=2, method={m!r}); r = resource.getrusage(resource.RUSAGE_SELF); "
        "print(time.perf_counter() - t, r.ru_utime + r.ru_stime)")


def cold_start(method, repeats=5):
    """Medians over fresh processes: (wall s from the first statement -- interpreter
    start excluded, import included -- to the end of the first beat; the process's CPU
    s, interpreter start included: on a shared machine it leaves out waiting for a core)."""
    walls, cpus = [], []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-W", "ignore", "-c", COLD.format(m=method)],
                             capture_output=True, text=True, check=True)
        wall, cpu = map(float, out.stdout.split()[-2:])
        walls.append(wall)
        cpus.append(cpu)
    return float(np.median(walls)), float(np.median(cpus))


def markdown(records, cold, methods):
    """The per-beat table (one row per mu and N) and the cold-start lines."""
    others = [m for m in methods if m != REFERENCE]
    head = (["μ", "N", "error"] + [f"ms/beat {m}" for m in methods]
            + [f"{m}/{REFERENCE}" for m in others]
            + ["ms to periodic", "steps", "nfev", "nlu"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in records:
        lines.append("| " + " | ".join(
            [f"{r['mu']:g}", str(r["N"]), f"{r['error']:.2e}"]
            + [f"{1e3 * r['s_per_beat'][m]:.3g}" for m in methods]
            + [f"{r['s_per_beat'][m] / r['s_per_beat'][REFERENCE]:.1f}" for m in others]
            + [f"{1e3 * r['s_periodic']:.3g}", str(r["steps"]), str(r["nfev"]), str(r["nlu"])]) + " |")
    for mu, p in sorted({(r["mu"], r["exponent"]) for r in records if r.get("exponent") is not None}):
        lines.append(f"\n{REFERENCE}, μ = {mu:g}: cost per beat ~ N^p, p = {p:.2f}")
    for m, (wall, cpu) in cold.items():
        lines.append(f"\nCold start to the end of the first beat (N = 40, {m}, numba cache warm, "
                     f"import included; medians of 5 fresh processes): {wall:.2f} s wall, {cpu:.2f} s CPU")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, nargs="+", default=[40, 80, 320, 1000])
    ap.add_argument("--mu", type=float, nargs="+", default=[0.0, 100.0])
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--methods", nargs="+", default=list(METHODS))
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    ap.add_argument("--cold", action="store_true")
    ap.add_argument("--periodic-repeats", type=int, default=1,
                    help="find_periodic runs per row (median; the clock as --clock)")
    add_write_option(ap, "bench_compiled")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    methods = list(dict.fromkeys(args.methods + [REFERENCE]))
    for m in methods:       # compile / load the caches outside the timings
        simulate(BundleParameters(Sp=SP), Actuation(amplitude=AMPLITUDE, periods=1), N=20,
                 n_frames=2, method=m)
    records, cold = [], {}
    if args.cold:
        for m in methods:
            wall, cpu = cold[m] = cold_start(m)
            print(f"cold start to the first beat, {m}: {wall:.3f} s wall, {cpu:.3f} s CPU "
                  f"(medians of 5 fresh processes)", flush=True)
    others = [m for m in methods if m != REFERENCE]
    print(f"{'mu':>5} {'N':>5} {'error':>9} " + " ".join(f"{'s/beat ' + m:>18}" for m in methods)
          + " " + " ".join(f"{'ratio ' + m:>16}" for m in others)
          + f" {'s periodic':>10} {'s shooting':>10} {'steps':>5} {'nfev':>5} {'nlu':>4}")
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    for mu in args.mu:
        p = BundleParameters(mu=mu, gamma=0.0, Sp=SP)
        rows = []
        for N in args.N:
            rtol_p = min(args.rtol, 1e-7)
            per_walls, shoot = [], []
            for _ in range(args.periodic_repeats):
                t0 = clock()
                per, info = find_periodic(p, Actuation(amplitude=AMPLITUDE, periods=1,
                                                       start="linear"),
                                          N=N, rtol=rtol_p, atol=rtol_p * AMPLITUDE,
                                          tol=2e-6 * AMPLITUDE, method=REFERENCE, n_frames=2)
                per_walls.append(clock() - t0)
                shoot.append(info.wall_s)
            wall_per, wall_shoot = float(np.median(per_walls)), float(np.median(shoot))
            walls = {m: [] for m in methods}
            err, stats = {}, {}
            ref = tip_reference_amplitude(mu, 0.0, N)
            beat = Actuation(amplitude=AMPLITUDE, periods=1)
            model = beat.build_model(p, N)
            for _ in range(args.repeats):
                for m in methods:
                    if args.clock == "cpu":
                        integ = StiffIntegrator(m, args.rtol, args.rtol * AMPLITUDE)
                        c0 = clock()
                        integ.integrate(model, (0.0, 2 * math.pi), per.theta[0],
                                        t_eval=[2 * math.pi])
                        walls[m].append(clock() - c0)
                    r = simulate(p, beat, N=N, rtol=args.rtol, atol=args.rtol * AMPLITUDE,
                                 method=m, n_frames=2, initial=per.theta[0])
                    if args.clock == "wall":
                        walls[m].append(r.stats.wall_s)
                    err[m] = abs(r.harmonic_amplitude[-1] / ref - 1.0)
                    stats[m] = r.stats
            med = {m: float(np.median(w)) for m, w in walls.items()}
            rows.append((N, med[REFERENCE]))
            same = all(abs(err[m] - err[REFERENCE]) <= 1e-3 * err[REFERENCE] for m in methods)
            st = stats[REFERENCE]
            print(f"{mu:5g} {N:5d} {err[REFERENCE]:9.2e}{'' if same else '*'}"
                  + " ".join(f"{med[m]:18.5f}" for m in methods) + " "
                  + " ".join(f"{med[m] / med[REFERENCE]:16.1f}" for m in others)
                  + f" {wall_per:10.4f} {wall_shoot:10.4f} {st.steps:5d} {st.nfev:5d} "
                  f"{st.nlu:4d}", flush=True)
            records.append(dict(mu=mu, N=N, error=err[REFERENCE], errors=err, s_per_beat=med,
                                s_periodic=wall_per, s_shooting=wall_shoot, steps=st.steps,
                                nfev=st.nfev, nlu=st.nlu, exponent=None))
        if len(rows) > 1:
            slope = np.polyfit(np.log([r[0] for r in rows]), np.log([r[1] for r in rows]), 1)[0]
            print(f"  {REFERENCE} cost exponent over N = {rows[0][0]}..{rows[-1][0]}: "
                  f"p = {slope:.2f}", flush=True)
            for r in records[-len(rows):]:
                r["exponent"] = float(slope)
    print("(* : the methods' errors differ)")
    if args.write:
        write_results(
            args.write, f"{' against '.join(methods)}: cost per beat", script=__file__, argv=argv,
            data=dict(records=records, cold_start=cold), body=markdown(records, cold, methods),
            settings=f"Actuation Sp = {SP:g}, A = {AMPLITUDE:g}, gamma = 0; one beat from the "
                     f"periodic state, rtol {args.rtol:g}, the methods timed alternately, medians "
                     f"of {args.repeats}; clock: {args.clock} ("
                     + ("CPU time of the step loop alone" if args.clock == "cpu"
                        else "wall time of simulate's step loop") + "). Error: the tip segment's "
                     "first-harmonic amplitude against the linear theory. ms to periodic: "
                     "find_periodic from the linear start.")


if __name__ == "__main__":
    main(sys.argv[1:])
