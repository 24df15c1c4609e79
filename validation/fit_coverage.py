"""Coverage of the fits' 95 % intervals with the nonlinear simulator (large amplitude).

    python validation/fit_coverage.py [--draws 40] [--experiment relaxation|probe|beat]
                                      [--method profile|laplace] [--out DIR] [--write [FILE]]

Clean data from the simulator at N = 200 (large amplitude: a relaxing arc of 2 rad, a
probe force bending the bundle by ~0.4 rad; the beat at 0.03 rad, small amplitude, fitted
with ``model="linear"``: a simulator beat fit costs about a minute a draw on a loaded
2-core machine, see validation/fit_independent.py for large-amplitude beats), plus independent
Gaussian noise per draw; each draw is fitted with ``model="nonlinear"`` from N = 16
(refined to 2N, 4N ... as the fit does by default) and the fraction of draws whose ci95
contains the true value is reported per parameter -- for the reported ci95 (``--method``,
default profile likelihood) and for the Laplace interval of the same fits -- with the
spread of the estimates against the mean standard error, the mean z-score (bias in
standard errors), and the linear model's bias on the same data.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

from counterbend.nonlinear.fitting import fit_beat, fit_probe, fit_relaxation, shape_data
from counterbend.nonlinear.fitting.models import transform
from counterbend.nonlinear.fitting.synthetic import beat_data, probe_data, relaxation_data
from counterbend.validation._record import add_write_option, results_path, write_results

CASES = {
    "relaxation": dict(truth=dict(mu=30.0, gamma=0.5, time_scale=1.0), noise=0.01),
    "probe": dict(truth=dict(mu=30.0, gamma=0.5), noise=2e-3),
    # small amplitude (0.03 rad), fitted with the linear theory (continuum, no N): the
    # simulator's data at N = 200 differ from it by O(A^3) and O(1/N^2), far below the noise
    "beat": dict(truth=dict(mu=30.0, gamma=0.5, Sp=4.0), noise=5e-4),
}
BEAT_HZ = 2.0
BEAT_AMPLITUDE = 0.03


def clean_rows(experiment):
    t = CASES[experiment]["truth"]
    if experiment == "relaxation":
        return relaxation_data(t["mu"], t["gamma"], t["time_scale"], initial=("arc", 2.0),
                               n_times=11, n_s=31, N=200)[1]
    if experiment == "beat":
        return beat_data(t["mu"], t["gamma"], t["Sp"], amplitude=BEAT_AMPLITUDE, frequency=BEAT_HZ,
                         n_times=16, n_s=21, N=200)[1]
    return probe_data(t["mu"], t["gamma"], force=(0.0, 10.0), position=0.7, n_s=31, N=200)[1]


def fit_one(experiment, rows, noise, rng, model, method="profile"):
    if experiment == "beat":
        model = "linear"         # small amplitude; a simulator beat fit: ~1 min a draw
    kw = dict(model=model, N=16, method=method)
    if experiment in ("relaxation", "beat"):
        th = rows[:, 2] + noise * rng.standard_normal(len(rows))
        data = shape_data(rows[:, 1], th, t=rows[:, 0])
        if experiment == "beat":
            return fit_beat(data, BEAT_HZ, **kw)
        return fit_relaxation(data, **kw)
    th = rows[:, 1] + noise * rng.standard_normal(len(rows))
    return fit_probe(shape_data(rows[:, 0], th), (0.0, 10.0), 0.7, **kw)


def _x(name, v):
    """Fit coordinate of an interval end (None in JSON: unbounded)."""
    return math.inf if v is None else transform(name).to_x(v)


def _inside(ci, true):
    lo, hi = ci
    return bool((lo is None or lo <= true) and (hi is None or true <= hi))


def run(experiment, draws, seed=0, method="profile"):
    case = CASES[experiment]
    rows = clean_rows(experiment)
    names = list(case["truth"])
    hits = {k: 0 for k in names}
    hits_laplace = {k: 0 for k in names}
    est = {k: [] for k in names}
    xs = {k: [] for k in names}
    sig = {k: [] for k in names}
    lin_est = {k: [] for k in names}
    widths = {k: [] for k in names}
    wall = []
    for d in range(draws):
        rng = np.random.default_rng(seed + d)
        t0 = time.perf_counter()
        res = fit_one(experiment, rows, case["noise"], rng, "nonlinear", method)
        wall.append(time.perf_counter() - t0)
        for k, true in case["truth"].items():
            p = res[k]
            hits[k] += _inside(p["ci95"], true)
            hits_laplace[k] += _inside(p["ci95_laplace"], true)
            est[k].append(res.value(k))
            xs[k].append(transform(k).to_x(res.value(k)))
            sig[k].append(p["std_fit_coordinate"])
            lo, hi = (_x(k, v) for v in p["ci95"])
            lo_l, hi_l = (_x(k, v) for v in p["ci95_laplace"])
            widths[k].append((hi - lo) / (hi_l - lo_l))
            lin = res.info.get("linear_fit")             # absent when auto kept linear
            lin_est[k].append(lin["parameters"][k]["value"] if lin else res.value(k))
        print(f"draw {d}: " + ", ".join(f"{k} = {res.value(k):.4g} {res.ci95(k)}"
                                        for k in names) + f" ({wall[-1]:.1f} s)",
              file=sys.stderr, flush=True)
    x_true = {k: transform(k).to_x(v) for k, v in case["truth"].items()}
    return {
        "experiment": experiment, "draws": draws, "seed": seed, "method": method,
        "truth": case["truth"], "noise": case["noise"],
        "coverage": {k: hits[k] / draws for k in names},
        "coverage_laplace": {k: hits_laplace[k] / draws for k in names},
        "width_ratio_to_laplace": {k: float(np.median(v)) for k, v in widths.items()},
        "mean_estimate": {k: float(np.mean(v)) for k, v in est.items()},
        # in the fit coordinate: spread of the estimates vs the mean Laplace standard error,
        # and the mean of (estimate - truth)/sigma (bias in standard errors)
        "spread_fit_coordinate": {k: float(np.std(v, ddof=1)) if draws > 1 else None
                                  for k, v in xs.items()},
        "mean_std_fit_coordinate": {k: float(np.mean(v)) for k, v in sig.items()},
        "mean_z": {k: float(np.mean((np.array(xs[k]) - x_true[k]) / np.array(sig[k])))
                   for k in names},
        "mean_linear_estimate": {k: float(np.mean(v)) for k, v in lin_est.items()},
        "linear_relative_bias": {k: float(np.mean(v) / case["truth"][k] - 1)
                                 for k, v in lin_est.items()},
        "median_wall_s": float(np.median(wall)),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=40)
    ap.add_argument("--experiment", choices=sorted(CASES), default="relaxation")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--method", choices=("profile", "laplace"), default="profile")
    ap.add_argument("--out", default=None, help="write coverage_<experiment>.json here")
    add_write_option(ap, "fit_coverage_<experiment>")
    args = ap.parse_args(argv)
    if args.write == results_path("fit_coverage_<experiment>"):
        args.write = results_path(f"fit_coverage_{args.experiment}")
    summary = run(args.experiment, args.draws, args.seed, args.method)
    text = json.dumps(summary, indent=2)
    print(text)
    if args.write:
        s = summary
        write_results(
            args.write, f"Fits: coverage of the 95 % intervals, {args.experiment}", script=__file__,
            argv=argv, data=summary,
            settings=f"{args.draws} noise draws (seeds {args.seed}-{args.seed + args.draws - 1}) of "
                     f"simulator data (N = 200, noise {s['noise']:g} rad) fitted from N = 16 "
                     f"({'the linear model: small amplitude' if args.experiment == 'beat' else 'the nonlinear model'}); "
                     f"intervals: {args.method}. spread/σ: standard deviation of the estimates over "
                     "their mean Laplace standard error (fit coordinate); z̄: mean (estimate - "
                     "truth)/σ; linear bias: the linear model's mean estimate on the same data.",
            body="| parameter | truth | coverage ci95 | coverage Laplace | spread/σ | z̄ | "
                 "profile/Laplace width | linear-model bias | s per fit |\n"
                 "|---|---|---|---|---|---|---|---|---|\n"
                 + "\n".join(
                     f"| {k} | {v:g} | {100 * s['coverage'][k]:.1f} % | {100 * s['coverage_laplace'][k]:.1f} % | "
                     + (f"{s['spread_fit_coordinate'][k] / s['mean_std_fit_coordinate'][k]:.2f}"
                        if s["spread_fit_coordinate"][k] is not None else "—")
                     + f" | {s['mean_z'][k]:+.2f} | {s['width_ratio_to_laplace'][k]:.3f} | "
                     + (f"{100 * s['linear_relative_bias'][k]:+.1f} %" if args.experiment != "beat" else "—")
                     + f" | {s['median_wall_s']:.2g} |" for k, v in s["truth"].items()))
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        with open(os.path.join(args.out, f"coverage_{args.experiment}.json"), "w") as fh:
            fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
