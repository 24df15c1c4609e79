"""Benchmark (issue 21): one beat on the motors' limit cycle costs at most 5x one
actuation beat at the same N (N = 80), the stiff motor time (1e-3 T) included; no step
size is set by hand (both runs: simulate's defaults, rtol 1e-6, atol 1e-8, the adaptive
CompiledBDF).

    python validation/bench_motors.py [--N 80] [--repeats 7] [--write [FILE]]

The limit-cycle beat: the beating scene (mu = 100, gamma = 0.5, mu_a = 1.2 mu_a*) over
one period from a state on its cycle (find_limit_cycle, found once before timing).  The
actuation beat: the actuation scene (mu = 100, gamma = 0.5, Sp = 4, A = 0.4362) over one
period from its linear periodic state.  CPU-time medians (time.process_time), the two
alternating in one run; also find_limit_cycle's own cost, in beats.
"""
import argparse
import math
import statistics
import sys
import time

from counterbend.linear import hopf
from counterbend.nonlinear import (Actuation, Beating, BundleParameters, MotorParameters,
                                   find_limit_cycle, simulate)
from counterbend.validation._record import add_write_option, write_results

LIMIT = 5.0
MU, GAMMA, RATIO = 100.0, 0.5, 1.2


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--N", type=int, default=80)
    ap.add_argument("--repeats", type=int, default=7)
    add_write_option(ap, "bench_motors")
    args = ap.parse_args(argv)
    N = args.N
    onset = hopf(MU, GAMMA)
    P = BundleParameters(mu=MU, gamma=GAMMA)
    beating = Beating(MotorParameters(RATIO * onset.activity),
                      duration=60 * 2 * math.pi / onset.frequency, perturbation=0.05)
    c0 = time.process_time()
    cycle = find_limit_cycle(P, beating, N=N)
    search_cpu = time.process_time() - c0
    if not cycle.converged:
        print(f"the limit cycle was not found: {cycle.status}", file=sys.stderr)
        return 2
    one = Beating(beating.motors, duration=cycle.period, perturbation=0.05)
    PA = BundleParameters(mu=MU, gamma=GAMMA, Sp=4.0)
    act = Actuation(amplitude=0.4362, periods=1.0, start="linear")

    def motor_beat():
        return simulate(P, one, N=N, initial=cycle.states[0], n_frames=101)

    def actuation_beat():
        return simulate(PA, act, N=N, n_frames=101)

    motor_beat(), actuation_beat()           # compiled and warm
    times = {"limit-cycle beat": [], "actuation beat": []}
    steps = {}
    for _ in range(args.repeats):
        for name, fn in (("limit-cycle beat", motor_beat), ("actuation beat", actuation_beat)):
            t0 = time.process_time()
            res = fn()
            times[name].append(time.process_time() - t0)
            steps[name] = res.stats.steps
    med = {k: statistics.median(v) for k, v in times.items()}
    ratio = med["limit-cycle beat"] / med["actuation beat"]
    verdict = "meets" if ratio <= LIMIT else "misses"
    body = ("| run | CPU s (median) | steps |\n|---|---|---|\n"
            + "\n".join(f"| {k} | {med[k]:.4f} | {steps[k]} |" for k in med)
            + f"\n\nRatio limit-cycle / actuation beat: **{ratio:.2f}** (target <= {LIMIT:g}: "
            f"{verdict}).  find_limit_cycle itself (transient of 60 linear periods, Newton, "
            f"Floquet multipliers): {search_cpu:.2f} s CPU, {cycle.integrations} integrations, "
            f"{search_cpu / med['limit-cycle beat']:.0f} limit-cycle beats.")
    print(body)
    if args.write:
        write_results(args.write, "Motors: cost of a limit-cycle beat against an actuation beat",
                      body, script="validation/bench_motors.py", argv=argv,
                      settings=(f"N = {N}, {args.repeats} repeats alternating, CPU time "
                                f"(process_time) medians; simulate's default tolerances; "
                                f"beating mu = {MU:g}, gamma = {GAMMA:g}, mu_a = {RATIO:g} "
                                f"mu_a* = {RATIO * onset.activity:.6g}, period "
                                f"{cycle.period:.6g} T; actuation Sp = 4, A = 0.4362."),
                      data=dict(N=N, medians=med, samples=times, steps=steps, ratio=ratio,
                                limit=LIMIT, search_cpu_s=search_cpu,
                                search_integrations=cycle.integrations))
    return 0 if ratio <= LIMIT else 1


if __name__ == "__main__":
    sys.exit(main())
