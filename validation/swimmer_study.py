"""Free swimmer, simulator against linear theory: how mu and gamma change the swimming
speed and the Lighthill efficiency at a fixed active force; and the convergence in N.

    python validation/swimmer_study.py [-o validation/figures/swimmer_study.png]
        [--amplitudes 5 20] [--N 40] [--quick]
    python validation/swimmer_study.py --convergence      # U error vs N (table)
    python validation/swimmer_study.py --bench [--clock cpu] [--bench-N 40 80 320 1000]
                                          # ChainBDF vs CompiledBDF per beat
    each with [--write [FILE]]: the table as Markdown (+ JSON) under validation/results/

Study: at each drive amplitude A (units E/(a L^2), k = 2 pi, Sp = 4, head 0.05 L of
aspect 1.67 as validation/swimmer_linear_study.py) over mu in [0, 1000] and gamma in
{0, 0.5, 1}, the simulator's swimming speed U and efficiency (last of 3 beats from the
linear start) divided by A^2, drawn over the linear theory's curves (which are A-free:
U, efficiency ~ A^2, computed by swimmer_linear_study.study).  At a fixed force the
stiffer the cross-links the smaller the beat (theta ~ A/(mu k) at large mu), so the
simulator meets the linear theory at large mu and departs from it, nonlinearly, at small
mu, where the same force bends the bundle most.

Convergence: second order in N of U towards linear.swimming at small amplitude (theta ~
5e-3) for mu in {0, 100}, gamma in {0, 1}, with and without a head (the heavier version
of tests/test_swimmer.py).
"""
import argparse
import math
import sys
import time

import numpy as np

from counterbend.nonlinear import BundleParameters, simulate
from counterbend.nonlinear.scenes import Swimmer
from counterbend.validation._record import add_write_option, results_path, write_results
from counterbend.validation.swimmer_linear_study import GAMMAS, study

SP, K, HEAD, ASPECT = 4.0, 2.0 * math.pi, 0.05, 1.67
MU_SIM = (0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)


def simulated(amplitude, mu, gamma, N, periods=3.0):
    p = BundleParameters(mu=mu, gamma=gamma, Sp=SP)
    sc = Swimmer(amplitude=amplitude, wavenumber=K, head_radius=HEAD, head_aspect=ASPECT,
                 periods=periods)
    r = simulate(p, sc, N=N, rtol=1e-8, atol=1e-11, n_frames=3)
    o = r.scene_output
    return o["swimming_speed"], o["efficiency"], o["periodicity"], r.stats.wall_s


def convergence():
    """Rows (mu, gamma, head, [U/U_lin - 1 at N = 16, 32, 64])."""
    rows = []
    print("U / U_linear - 1 at theta ~ 5e-3 (k = 3 pi, Sp = 4, 1 beat from the linear start)")
    print("  mu  gamma  head     N=16        N=32        N=64     ratios")
    for mu in (0.0, 100.0):
        for gamma in (0.0, 1.0):
            for head in (0.0, 0.1):
                p = BundleParameters(mu=mu, gamma=gamma, Sp=SP)
                unit = Swimmer(amplitude=1.0, wavenumber=3 * math.pi, head_radius=head).linear(p)
                A = 5e-3 / np.abs(unit.theta_tilde(np.linspace(0, 1, 41))).max()
                sc = Swimmer(amplitude=A, wavenumber=3 * math.pi, head_radius=head, periods=1.0)
                ref = sc.linear(p).swimming_speed
                e = np.array([simulate(p, sc, N=N, rtol=1e-10, atol=1e-13, n_frames=3)
                              .scene_output["swimming_speed"] / ref - 1 for N in (16, 32, 64)])
                print(f"{mu:5g} {gamma:5g} {head:5g}  " + "  ".join(f"{x:+.3e}" for x in e)
                      + "   " + " ".join(f"{r:.2f}" for r in e[:-1] / e[1:]))
                rows.append(dict(mu=mu, gamma=gamma, head=head, N=[16, 32, 64], error=e.tolist()))
    return rows


def convergence_markdown(rows):
    lines = ["| μ | γ | head | N = 16 | N = 32 | N = 64 | ratios |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        e = np.array(r["error"])
        lines.append(f"| {r['mu']:g} | {r['gamma']:g} | {r['head']:g} | "
                     + " | ".join(f"{x:+.2e}" for x in e) + " | "
                     + ", ".join(f"{x:.2f}" for x in e[:-1] / e[1:]) + " |")
    return "\n".join(lines)


def bench_markdown(rows):
    lines = ["| N | steps/beat ChainBDF/CompiledBDF | ChainBDF ms/beat | CompiledBDF ms/beat | ratio "
             "| max \\|Δy\\|/\\|y\\| | swimmer/actuation per compiled step |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['N']} | {r['steps_chain']:.0f}/{r['steps_compiled']:.0f} | "
                     f"{r['ms_chain']:.3g} | {r['ms_compiled']:.3g} | {r['ratio']:.1f} | "
                     f"{r['state_difference']:.1e} | {r['per_step_vs_actuation']:.2f} |")
    return "\n".join(lines)


def bench(repeats=5, sizes=(40, 80, 320, 1000), periods=2.0, clock="wall"):
    """The swimmer (shipped defaults: A = 100, head 0.1 L, mu = 100, gamma = 0, Sp = 4) per
    beat on ChainBDF against CompiledBDF, and its CompiledBDF step against the angular
    actuation's (A = 0.4362), ``periods`` beats at rtol 1e-7: ``clock`` "wall" the step loop
    of simulate (``stats.wall_s``, no frame observables), "cpu" the process CPU time of the
    integration alone (StiffIntegrator.integrate, as bench_compiled.py --clock cpu; robust
    on a loaded machine). The methods are interleaved run by run in one process (after one
    untimed run each: numba's cache loaded); medians of ``repeats``."""
    from counterbend.nonlinear import Actuation
    from counterbend.nonlinear.solvers import StiffIntegrator
    p = BundleParameters(mu=100.0, gamma=0.0, Sp=SP)
    scenes = {"swimmer": Swimmer(periods=periods),
              "actuation": Actuation(amplitude=0.4362, periods=periods, start="linear")}
    runs = [("swimmer", "ChainBDF"), ("swimmer", "CompiledBDF"), ("actuation", "CompiledBDF")]

    def run(N, name, method):
        """(seconds, steps, final state)"""
        sc = scenes[name]
        if clock == "wall":
            r = simulate(p, sc, N=N, rtol=1e-7, atol=1e-10, n_frames=3, observables=(),
                         method=method)
            return r.stats.wall_s, r.stats.steps, r.theta[-1]
        model = sc.build_model(p, N)
        y0 = sc.initial_state(p, N)
        t1 = sc.t_span[1]
        c0 = time.process_time()
        sol, stats = StiffIntegrator(method, 1e-7, 1e-10).integrate(model, (0.0, t1), y0,
                                                                    t_eval=[t1])
        return time.process_time() - c0, stats.steps, sol.y[:N, -1]

    print(f"swimmer per beat, ChainBDF vs CompiledBDF ({periods:g} beats, rtol 1e-7, {clock} "
          f"clock, medians of {repeats}, interleaved)")
    print("    N   steps/beat   ChainBDF ms/beat   CompiledBDF ms/beat   ratio   "
          "max |dy|/|y|   swimmer/actuation per step (compiled)")
    rows = []
    for N in sizes:
        for key in runs:
            run(N, *key)
        secs = {key: [] for key in runs}
        last = {}
        for _ in range(repeats):
            for key in runs:
                last[key] = run(N, *key)
                secs[key].append(last[key][0])
        med = {key: float(np.median(v)) for key, v in secs.items()}
        (_, sa, ya), (_, sb, yb), (_, sc_, _) = (last[key] for key in runs)
        diff = float(np.abs(ya - yb).max() / np.abs(ya).max())
        per_step = (med[runs[1]] / sb) / (med[runs[2]] / sc_)
        print(f"{N:5d}   {sa / periods:6.0f}/{sb / periods:<6.0f}"
              f"   {1e3 * med[runs[0]] / periods:12.2f}       {1e3 * med[runs[1]] / periods:12.2f}"
              f"          {med[runs[0]] / med[runs[1]]:6.1f}   {diff:9.1e}      {per_step:6.2f}",
              flush=True)
        rows.append(dict(N=N, steps_chain=sa / periods, steps_compiled=sb / periods,
                         ms_chain=1e3 * med[runs[0]] / periods, ms_compiled=1e3 * med[runs[1]] / periods,
                         ratio=med[runs[0]] / med[runs[1]], state_difference=diff,
                         per_step_vs_actuation=per_step))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--output", default=None, help="PNG to write (default: print only)")
    ap.add_argument("--amplitudes", type=float, nargs="+", default=[5.0, 20.0])
    ap.add_argument("--N", type=int, default=40)
    ap.add_argument("--quick", action="store_true", help="mu in {0, 10, 1000}, gamma 0 and 1")
    ap.add_argument("--convergence", action="store_true", help="print the N-convergence table")
    ap.add_argument("--bench", action="store_true",
                    help="swimmer per beat, ChainBDF vs CompiledBDF (per step vs the actuation)")
    ap.add_argument("--bench-N", type=int, nargs="+", default=[40, 80, 320, 1000],
                    help="N of --bench")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of --bench (medians)")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="--bench: wall time of simulate's step loop, or CPU time of the "
                         "integration")
    add_write_option(ap, "swimmer_study")
    args = ap.parse_args(argv)
    if args.write == results_path("swimmer_study") and (args.convergence or args.bench):
        args.write = results_path("swimmer_study_" + ("convergence" if args.convergence else "bench"))
    if args.convergence:
        rows = convergence()
        if args.write:
            write_results(args.write, "Free swimmer: convergence in N at small amplitude",
                          script=__file__, argv=argv, data=rows, body=convergence_markdown(rows),
                          settings="U/U_lin - 1 of the simulator against counterbend.linear.swimming "
                                   "at a beat of max theta ~ 5e-3 (k = 3 pi, Sp = 4, one beat from "
                                   "the linear start, rtol 1e-10); ratios: of consecutive N (4: "
                                   "second order).")
        return
    if args.bench:
        rows = bench(args.repeats, args.bench_N, clock=args.clock)
        if args.write:
            write_results(args.write, "Free swimmer: cost per beat, ChainBDF against CompiledBDF",
                          script=__file__, argv=argv, data=rows, body=bench_markdown(rows),
                          settings=f"The shipped swimmer (A = 100, head 0.1 L, mu = 100, gamma = 0, "
                                   f"Sp = 4), 2 beats at rtol 1e-7, {args.clock} clock, the methods "
                                   f"interleaved, medians of {args.repeats}; the last column: a "
                                   "compiled swimmer step over an angular-actuation step (A = 0.4362).")
        return
    mu_sim = (0.0, 10.0, 1000.0) if args.quick else MU_SIM
    gammas = (0.0, 1.0) if args.quick else GAMMAS
    mu = np.concatenate([[0.0], np.logspace(-1, 3, 41)])
    lin = study(SP, K, HEAD, ASPECT, mu)
    sim, table = {}, []
    print(f"free swimmer, simulator (N = {args.N}, last of 3 beats) vs linear theory: Sp = {SP:g}, "
          f"k = 2 pi, head {HEAD:g} L, aspect {ASPECT:g}")
    print("      A     mu  gamma   U/A^2 sim    U/A^2 lin    eff/A^2 sim  eff/A^2 lin  "
          "periodicity  wall s")
    for A in args.amplitudes:
        for g in gammas:
            rows = []
            for m in mu_sim:
                U, eff, per, wall = simulated(A, m, g, args.N)
                li = study(SP, K, HEAD, ASPECT, [m])[g]
                rows.append((U / A ** 2, eff / A ** 2))
                table.append((A, m, g, U / A ** 2, li[0][0], eff / A ** 2, li[1][0], per))
                print(f"{A:7g} {m:6g} {g:5g}  {U / A ** 2:+.4e}  {li[0][0]:+.4e}  "
                      f"{eff / A ** 2:.4e}   {li[1][0]:.4e}   {per:.1e}    {wall:.1f}")
            sim[(A, g)] = np.array(rows)
    if args.output:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
        x = np.where(mu > 0, mu, 0.03)
        xs = np.where(np.array(mu_sim) > 0, mu_sim, 0.03)
        marks = "osd^v"
        for j, g in enumerate(gammas):
            col = f"C{j}"
            axes[0].semilogx(x, lin[g][0], color=col, label=f"γ = {g:g}, linear")
            axes[1].semilogx(x, lin[g][1], color=col)
            for i, A in enumerate(args.amplitudes):
                s = sim[(A, g)]
                kw = dict(color=col, ls="none", marker=marks[i % 5], mfc="none", ms=6)
                axes[0].semilogx(xs, s[:, 0], label=f"γ = {g:g}, simulator A = {A:g}", **kw)
                axes[1].semilogx(xs, s[:, 1], **kw)
        axes[0].set(xlabel="μ (μ = 0 at the left edge)", ylabel="U / A²  (Lω)",
                    title="swimming speed at fixed active force")
        axes[1].set(xlabel="μ", ylabel="Lighthill efficiency / A²", title="efficiency")
        for ax in axes:
            ax.axhline(0, color="0.6", lw=0.8)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"free swimmer: simulator (N = {args.N}) vs linear theory (lines), "
                     f"Sp = {SP:g}, k = 2π, head {HEAD:g} L, aspect {ASPECT:g}", fontsize=10)
        fig.savefig(args.output, dpi=120)
        print(f"wrote {args.output}")
    if args.write:
        write_results(
            args.write, "Free swimmer: simulator against linear theory at a fixed active force",
            script=__file__, argv=argv, data=table,
            settings=f"Sp = {SP:g}, k = 2 pi, head {HEAD:g} L of aspect {ASPECT:g}, N = {args.N}, the "
                     "last of 3 beats from the linear start, rtol 1e-8"
                     + (f"; figure: {args.output}" if args.output else "") + ".",
            body="| A | μ | γ | U/A² simulator | U/A² linear | efficiency/A² simulator "
                 "| efficiency/A² linear | periodicity (rad) |\n|---|---|---|---|---|---|---|---|\n"
                 + "\n".join(f"| {A:g} | {m:g} | {g:g} | {u:.3e} | {ul:.3e} | {e:.3e} | {el:.3e} | "
                              f"{per:.0e} |" for A, m, g, u, ul, e, el, per in table))


if __name__ == "__main__":
    t0 = time.perf_counter()
    main(sys.argv[1:])
    print(f"total {time.perf_counter() - t0:.0f} s")
