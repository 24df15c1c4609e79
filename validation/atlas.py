"""The atlas of where the linear theory holds: a sweep of periodic states against the
linear theory over mu, gamma, Sp and the base amplitude A, drawn as maps with the 1 % and
10 % contours of the relative deviation of Upsilon_x and of the tip amplitude.

    python validation/atlas.py [--out validation/figures] [--results atlas.nc]
        [--workers 2 | --scheduler local:2] [--compare OTHER.nc] [--n-sp 13 --n-amp 13] [--N 40]
        [--write [FILE]]

runs ``counterbend sweep`` machinery (the same sweep file is written beside the results,
``counterbend sweep atlas.toml -o atlas.nc`` reruns it), times it, and writes
``atlas.png`` + ``atlas.txt`` (caption with the measured numbers). ``--compare`` checks
that another results file of the same sweep (e.g. from a Dask LocalCluster) holds
bit-identical numbers.

The deviation drawn is the nonlinear part: the ratio nonlinear/linear divided by the same
ratio at the smallest amplitude (same mu, gamma, Sp, N), minus one. At N = 40 the
discretisation error (O(h^2), growing with Sp: a few % at Sp = 16) is in both ratios and
divides out; the raw deviation at the smallest amplitude (the discretisation floor) is
stated in the caption and kept in the results file.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from counterbend.validation._record import add_write_option, write_results

MUS = (0.0, 10.0, 100.0, 1000.0)
GAMMAS = (0.0, 0.5, 1.0)
SP_RANGE = (1.0, 16.0)
AMP_RANGE = (0.05, 1.2)
RTOL = 1e-7


def sweep_text(mus=MUS, gammas=GAMMAS, n_sp=13, n_amp=13, N=40, rtol=RTOL, timeout=120.0,
               sp_range=SP_RANGE, amp_range=AMP_RANGE):
    """The atlas as a sweep file (a smaller one with other arguments)."""
    def lst(v):
        return "[" + ", ".join(f"{x!r}" for x in map(float, v)) + "]"
    return f"""# The atlas of where the linear theory holds (validation/atlas.py)
base = "actuation"
[axes]
"bundle.mu" = {lst(mus)}
"bundle.gamma" = {lst(gammas)}
"bundle.Sp" = {{ log = [{float(sp_range[0])!r}, {float(sp_range[1])!r}, {n_sp}] }}
"scene.amplitude" = {{ log = [{float(amp_range[0])!r}, {float(amp_range[1])!r}, {n_amp}] }}
[numerics]
N = {N}
rtol = {rtol!r}
atol = {rtol * 1e-2!r}
method = "auto"
[record]
observables = ["upsilon_x", "upsilon_x_linear", "upsilon_x_deviation", "tip_amplitude",
               "tip_amplitude_linear", "tip_amplitude_deviation", "periodicity", "converged",
               "map_evaluations", "wall_s", "steps"]
[run]
timeout = {timeout!r}
"""


def nonlinear_part(dev):
    """(1 + dev) / (1 + dev at the smallest amplitude) - 1, amplitude the last axis."""
    return (1.0 + dev) / (1.0 + dev[..., :1]) - 1.0


def departures(A, nl, level):
    """Over every (mu, gamma, Sp): the smallest computed amplitude where the nonlinear part
    reaches ``level`` -> (median, smallest, fraction never reached up to A_max)."""
    hit = nl >= level
    first = np.where(hit.any(-1), np.asarray(A)[np.argmax(hit, axis=-1)], np.nan)
    if np.all(np.isnan(first)):
        return math.nan, math.nan, 1.0
    return float(np.nanmedian(first)), float(np.nanmin(first)), float(np.mean(np.isnan(first)))


def draw(path_nc, out_png, wall_s=None, how=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    from counterbend.nonlinear.sweep import read_results
    from counterbend.nonlinear.sweep.plotting import cell_edges
    res = read_results(path_nc)
    mu, gamma = res.coords["mu"][1], res.coords["gamma"][1]
    Sp, A = res.coords["Sp"][1], res.coords["amplitude"][1]
    fig, axs = plt.subplots(len(mu), 2 * len(gamma), figsize=(2.5 * 2 * len(gamma) + 1.5,
                            2.2 * len(mu) + 0.9), sharex=True, sharey=True, constrained_layout=True)
    axs = np.atleast_2d(axs)
    norm = LogNorm(1e-4, 1.0)
    X, Y = np.meshgrid(A, Sp)
    XE, YE = np.meshgrid(cell_edges(A, True), cell_edges(Sp, True))
    floors, reach = {}, {}
    for q, name in enumerate(("upsilon_x_deviation", "tip_amplitude_deviation")):
        dev = np.asarray(res.variables[name], float)
        f0 = np.abs(dev[..., 0])
        k = np.unravel_index(np.nanargmax(f0), f0.shape)
        floors[name] = (float(np.nanmedian(f0)), float(f0[k]),
                        f"mu = {mu[k[0]]:g}, gamma = {gamma[k[1]]:g}, Sp = {Sp[k[2]]:.3g}")
        nl = np.abs(nonlinear_part(dev))
        reach[name] = {lvl: departures(A, nl, lvl) for lvl in (0.01, 0.1)}
        for i in range(len(mu)):
            for j in range(len(gamma)):
                ax = axs[i, q * len(gamma) + j]
                z = np.clip(nl[i, j], 1e-4, 1.0)
                im = ax.pcolormesh(XE, YE, np.ma.masked_invalid(z), norm=norm, cmap="viridis")
                lz = np.log10(np.where(np.isfinite(z), z, 1.0))
                cs = ax.contour(X, Y, lz, levels=[-2, -1], colors=["white", "red"], linewidths=1.3)
                ax.clabel(cs, fmt={-2: "1 %", -1: "10 %"}, fontsize=6)
                bad = np.array([[str(s).startswith("failed") for s in row] for row in res.status[i, j]])
                if bad.any():
                    ax.plot(X[bad], Y[bad], "rx", ms=4)
                ax.set_xscale("log"); ax.set_yscale("log")
                if i == 0:
                    ax.set_title(("Υx" if q == 0 else "tip amplitude") + f", γ = {gamma[j]:g}",
                                 fontsize=8)
                if j == 0 and q == 0:
                    ax.set_ylabel(f"μ = {mu[i]:g}\nSp")
                if i == len(mu) - 1:
                    ax.set_xlabel("base amplitude A [rad]")
    fig.colorbar(im, ax=axs, shrink=0.6, label="|relative deviation from linear theory| (nonlinear part)")
    n = res.status.size
    failed = int(sum(str(s).startswith("failed") for s in res.status.reshape(-1)))
    fig.suptitle(f"Where the linear theory holds: {n} periodic states at N = "
                 f"{_N(res)} (white: 1 %, red: 10 %)", fontsize=10)
    fig.savefig(out_png, dpi=100)
    plt.close(fig)
    conv = np.asarray(res.variables["converged"], float)
    caption = [
        "Atlas of where the linear theory holds (validation/atlas.py).",
        f"{n} actuation cases: mu in {list(map(float, mu))}, gamma in {list(map(float, gamma))}, "
        f"{len(Sp)} log-spaced Sp from {Sp[0]:g} to {Sp[-1]:g}, {len(A)} log-spaced base amplitudes "
        f"A from {A[0]:g} to {A[-1]:g} rad; N = {_N(res)}, periodic orbit by shooting from the "
        f"linear solution (counterbend.nonlinear.find_periodic, method {_numerics(res, 'method')}, "
        f"rtol {_numerics(res, 'rtol')}).",
        "Colour: |(X_nl/X_lin) / (X_nl/X_lin at A = 0.05) - 1| for X = Upsilon_x (left block) and "
        "the tip segment's first-harmonic amplitude (right block); contours 1 % (white), 10 % (red).",
        "Discretisation floor (raw |deviation| at A = 0.05, divided out above): "
        + "; ".join(f"{lab} median {floors[k][0]:.2g}, largest {floors[k][1]:.2g} at {floors[k][2]}"
                    for lab, k in (("Upsilon_x", "upsilon_x_deviation"),
                                   ("tip", "tip_amplitude_deviation"))) + ".",
        *[f"{lab} reaches {lvl:.0%} (nonlinear part) at A = {r[0]:.2f} rad (median over mu, gamma, Sp; "
          f"smallest {r[1]:.2f}; not within A <= {A[-1]:g} for {r[2]:.0%} of them)."
          for lab, k in (("Upsilon_x", "upsilon_x_deviation"), ("tip amplitude", "tip_amplitude_deviation"))
          for lvl, r in reach[k].items()],
        "Where the linear Upsilon_x changes sign with Sp its relative deviation is large at any "
        "amplitude (the zero moves with A).",
        f"failed cases: {failed} (marked x); periodic solves not converged: "
        f"{int(np.sum(conv == 0))}.",
    ]
    if wall_s is not None:
        caption.append(f"Run time: {wall_s:.0f} s for {n} cases on {how} "
                       f"({n / wall_s:.2f} cases/s; shared 2-core machine).")
    with open(os.path.splitext(out_png)[0] + ".txt", "w") as fh:
        fh.write("\n".join(caption) + "\n")
    return out_png


def _numerics(res, key):
    import json
    try:
        return json.loads(res.attrs["base_data"])["numerics"][key]
    except (KeyError, ValueError):
        return "?"


def _N(res):
    return _numerics(res, "N")


def compare(a, b):
    """Bit-identical recorded numbers (wall times aside) and statuses of two results files."""
    from counterbend.nonlinear.sweep import read_results
    ra, rb = read_results(a), read_results(b)
    if ra.attrs["fingerprint"] != rb.attrs["fingerprint"]:
        return False, "different sweeps"
    diffs = [k for k in ra.variables if k != "wall_s"
             and not np.array_equal(np.asarray(ra.variables[k]), np.asarray(rb.variables[k]),
                                    equal_nan=np.asarray(ra.variables[k]).dtype.kind == "f")]
    if ra.status.tolist() != rb.status.tolist():
        diffs.append("status")
    return not diffs, ", ".join(diffs) or "identical"


def main(argv=None):
    from counterbend.nonlinear.sweep import load_sweep_text, run_sweep
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "figures"))
    ap.add_argument("--results", default="atlas.nc")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--n-sp", type=int, default=13)
    ap.add_argument("--n-amp", type=int, default=13)
    ap.add_argument("--N", type=int, default=40)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--compare", metavar="OTHER.nc")
    ap.add_argument("--no-figure", action="store_true")
    add_write_option(ap, "atlas")
    args = ap.parse_args(argv)
    text = sweep_text(n_sp=args.n_sp, n_amp=args.n_amp, N=args.N)
    toml = os.path.splitext(args.results)[0] + ".toml"
    with open(toml, "w") as fh:
        fh.write(text)
    spec = load_sweep_text(text, toml)
    print(f"atlas: {spec.n_cases} cases -> {args.results}", file=sys.stderr)
    t0 = time.perf_counter()
    store = run_sweep(spec, args.results, workers=args.workers, scheduler=args.scheduler,
                      resume=args.resume, force=not args.resume, progress=True)
    wall = time.perf_counter() - t0
    done, failed, missing = store.counts()
    print(f"{done} complete, {failed} failed, {missing} missing in {wall:.1f} s "
          f"({store.backend_name})")
    if args.compare:
        same, what = compare(args.results, args.compare)
        print(f"compared with {args.compare}: {what}")
        if not same:
            return 1
    if not args.no_figure:
        os.makedirs(args.out, exist_ok=True)
        png = draw(args.results, os.path.join(args.out, "atlas.png"), wall, store.backend_name)
        print(png)
        if args.write:
            with open(os.path.splitext(png)[0] + ".txt") as fh:
                caption = fh.read().splitlines()
            write_results(args.write, "The atlas of where the linear theory holds", script=__file__,
                          argv=argv, data=dict(cases=done + failed + missing, complete=done,
                                               failed=failed, missing=missing, wall_s=wall,
                                               backend=store.backend_name, caption=caption),
                          settings=caption[1], body=f"![atlas]({os.path.relpath(png, os.path.dirname(os.path.abspath(args.write)))})\n\n"
                          + "\n".join(f"- {line}" for line in caption[2:]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
