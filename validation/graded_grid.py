"""Small-amplitude limit at large mu on uniform and graded segment grids (issue 11).

    python validation/graded_grid.py [--mu 1000] [--grids uniform graded:6 ...]
                                     [--Ns 20 40 80 160] [--Sps 1 2 4 8 16]
                                     [--gammas 0 0.5 1] [--markdown FILE] [--write [FILE]]

The validation suite's section-1 case (``suite._s1_case``: the periodic state at base
amplitude A = 1e-3, rtol = 1e-10, CompiledBDF, against ``counterbend.linear.actuation``) for
every (gamma, Sp) and N on each grid. A grid is ``uniform``, ``auto`` (the default of
simulate) or ``graded:R`` (density ratio R, :mod:`counterbend.nonlinear.grid`). Prints,
per case and grid, the errors at every N and the observed orders, then a table (the
grids side by side) of the errors at the largest N but one and the orders from the two
N below it, and per grid the worst error and lowest order (over the last two pairs): ``err Y`` = relative error of Upsilon_x/A^2,
``err A`` = max_s |A_nl - A_lin| / A, ``err Phi`` = max_s |Phi_nl - Phi_lin| (rad).
"""
import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from validation.suite import _s1_case, md_table, observed_orders  # noqa: E402
from validation._record import add_write_option, write_results  # noqa: E402

KEYS = (("err_ups", "err Υx"), ("err_A", "err A"), ("err_phi", "err Φ"))


def parse_grid(text):
    """'uniform' | 'auto' | 'graded:R' -> (grid, grading)."""
    if text in ("uniform", "auto"):
        return text, None
    kind, _, r = text.partition(":")
    if kind != "graded":
        raise SystemExit(f"--grids: each must be uniform, auto or graded:R, got {text!r}")
    return "graded", (float(r) if r else None)


def run(mu, gammas, Sps, Ns, grids, A=1e-3, rtol=1e-10):
    rows = []
    for gamma in gammas:
        for Sp in Sps:
            for text in grids:
                grid, grading = parse_grid(text)
                errs = {k: [] for k, _ in KEYS}
                t0 = time.perf_counter()
                for N in Ns:
                    r = _s1_case(mu, gamma, Sp, N, A, rtol, grid, grading)
                    for k, _ in KEYS:
                        errs[k].append(r[k])
                row = dict(mu=mu, gamma=gamma, Sp=Sp, grid=text, wall=time.perf_counter() - t0)
                for k, _ in KEYS:
                    pair, _ = observed_orders(Ns, errs[k])
                    row[k] = errs[k]
                    row[k + "_order"] = pair
                rows.append(row)
                print(f"mu={mu:g} gamma={gamma:g} Sp={Sp:g} {text:>10}: "
                      + "  ".join(f"{lab} " + " ".join(f"{e:.2e}" for e in row[k])
                                  + " (orders " + " ".join(f"{o:.2f}" for o in row[k + "_order"])
                                  + ")" for k, lab in KEYS), flush=True)
    return rows


def table(rows, Ns):
    """Markdown, one row per (gamma, Sp), the grids side by side ("a / b"): errors at
    N = Ns[-2] (the issue's N = 80 with the default Ns) and the observed orders
    Ns[-3] -> Ns[-2]."""
    n = Ns[-2]
    grids = list(dict.fromkeys(r["grid"] for r in rows))
    head = ["γ", "Sp"] + [f"{lab} (N = {n})" for _, lab in KEYS] \
        + [f"order {lab} ({Ns[-3]}→{n})" for _, lab in KEYS]
    body = []
    for gamma, Sp in dict.fromkeys((r["gamma"], r["Sp"]) for r in rows):
        rr = {r["grid"]: r for r in rows if (r["gamma"], r["Sp"]) == (gamma, Sp)}
        body.append([f"{gamma:g}", f"{Sp:g}"]
                    + [" / ".join(f"{rr[g][k][-2]:.1e}" for g in grids) for k, _ in KEYS]
                    + [" / ".join(f"{rr[g][k + '_order'][-2]:.2f}" for g in grids)
                       for k, _ in KEYS])
    return f"Each cell: {' / '.join(grids)}.\n\n" + md_table(head, body)


def summary(rows):
    """Worst error at N = Ns[-2] and lowest order (last two pairs) per grid."""
    out = {}
    for g in dict.fromkeys(r["grid"] for r in rows):
        rr = [r for r in rows if r["grid"] == g]
        out[g] = {lab: (max(r[k][-2] for r in rr),
                        min(min(r[k + "_order"][-2:]) for r in rr)) for k, lab in KEYS}
    return out


def cost(mu, gamma, Sp, Ns, grids, repeats=5):
    """Median wall per beat (from the periodic state) and integrator steps, per grid."""
    import numpy as np

    from counterbend.nonlinear import Actuation, BundleParameters, find_periodic, simulate
    p = BundleParameters(mu=mu, gamma=gamma, Sp=Sp)
    rows = []
    for N in Ns:
        for text in grids:
            grid, grading = parse_grid(text)
            per, _ = find_periodic(p, Actuation(start="linear"), N=N, rtol=1e-6, atol=1e-8,
                                   tol=1e-5, n_frames=2, grid=grid, grading=grading)
            walls = []
            for _ in range(repeats):
                r = simulate(p, Actuation(periods=1), N=N, n_frames=2, initial=per.theta[0],
                             grid=grid, grading=grading, observables=())
                walls.append(r.stats.wall_s)
            print(f"mu={mu:g} gamma={gamma:g} Sp={Sp:g} N={N} {text:>10}: "
                  f"{1e3 * float(np.median(walls)):.1f} ms/beat (median of {repeats}), "
                  f"{r.stats.steps} steps, {r.stats.nlu} factorisations", flush=True)
            rows.append(dict(N=N, grid=text, ms_per_beat=1e3 * float(np.median(walls)),
                             steps=r.stats.steps, nlu=r.stats.nlu))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mu", type=float, default=1000.0)
    ap.add_argument("--gammas", type=float, nargs="+", default=[0.0, 0.5, 1.0])
    ap.add_argument("--Sps", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0, 16.0])
    ap.add_argument("--Ns", type=int, nargs="+", default=[20, 40, 80, 160])
    ap.add_argument("--grids", nargs="+", default=["uniform", "auto"])
    ap.add_argument("--markdown", default=None, help="also write the table to this file")
    ap.add_argument("--cost", action="store_true",
                    help="instead: median wall time and steps of one beat (rtol 1e-6, A = 0.4362) "
                         "per grid at each N, gamma = gammas[0], Sp = Sps[0], same run")
    add_write_option(ap, "graded_grid")
    args = ap.parse_args(argv)
    if args.cost:
        rows = cost(args.mu, args.gammas[0], args.Sps[0], args.Ns, args.grids)
        if args.write:
            write_results(
                args.write, f"Graded grid: cost per beat at mu = {args.mu:g}", script=__file__,
                argv=argv, data=rows,
                settings=f"gamma = {args.gammas[0]:g}, Sp = {args.Sps[0]:g}, A = 0.4362, one beat "
                         "from the periodic state, rtol 1e-6, wall time of simulate's step loop, "
                         "median of 5, the grids in the same run.",
                body=md_table(["N", "grid", "ms per beat", "steps", "factorisations"],
                              [[r["N"], r["grid"], f"{r['ms_per_beat']:.3g}", r["steps"], r["nlu"]]
                               for r in rows]))
        return rows
    if len(args.Ns) < 3:
        raise SystemExit("--Ns: give at least three N")
    rows = run(args.mu, args.gammas, args.Sps, args.Ns, args.grids)
    md = table(rows, args.Ns)
    lines = [md, ""]
    for g, s in summary(rows).items():
        lines.append(f"{g}: " + "; ".join(f"worst {lab} {e:.2e}, lowest order {o:.2f}"
                                          for lab, (e, o) in s.items()))
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text + "\n")
    if args.write:
        write_results(
            args.write, f"Small-amplitude limit at mu = {args.mu:g}: uniform and graded grids",
            script=__file__, argv=argv, data=dict(rows=rows, summary=summary(rows)), body=text,
            settings=f"The periodic state at A = 1e-3, rtol 1e-10 (CompiledBDF) against "
                     f"counterbend.linear.actuation, N = {', '.join(map(str, args.Ns))}; err Υx: "
                     "relative error of Upsilon_x/A^2, err A: max_s |A_nl - A_lin|/A, err Φ: "
                     "max_s |Φ_nl - Φ_lin| (rad); orders from consecutive N.")


if __name__ == "__main__":
    main()
