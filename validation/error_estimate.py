"""Validation of ``error_estimate=True``: the Richardson error bars against converged
references.

For every case of Sp in {2, 4, 8} x mu in {0, 100} x gamma in {0, 1} at the paper's
amplitude A = 0.4362 (the periodic state of the angular actuation, ``find_periodic``):

* the estimate: ``find_periodic(..., N=base, error_estimate=True)`` (levels base/4,
  base/2, base; rtol and tol as given, find_periodic's defaults 1e-9 and 1e-7);
* the reference: the simulator's own high-N Richardson sequence, find_periodic at
  N = 160, 320, 640 (rtol 1e-10, tol 1e-10), extrapolated twice (h^2 then h^4 removed);
  its own uncertainty is the last change, |R(320, 640) - R(160, 320)| / 15;
* the table: the extrapolated value's true error, the estimate, their ratio
  (true / estimate; the requirement: at most 3), the observed order and the regime,
  for Upsilon_x and the tip harmonic (A and Phi of theta at s = 1);
* the independent continuum reference (``--continuum``): the nonlinear periodic state
  solved directly by space-time spectral collocation (Chebyshev in s, Fourier in t,
  Newton; validation/continuum_reference.py), which shares only the equations with the
  simulator; the table also gives how far the simulator's converged sequence is from it;
* the independent small-amplitude reference: the linear theory (an exact continuum solution,
  counterbend.linear) at small amplitude A = 1e-3, where the nonlinear correction to
  Upsilon_x / A^2 is ~0.16 A^2 ~ 2e-7 relative, far below the discretisation errors
  checked (``--small``).

``--swimmer``: the free swimmer (the shipped defaults: A = 100, k = 2 pi, head 0.1 L of
aspect 2, Sp = 4; 2 beats from the linear start) at mu, gamma in ``SWIMMER_CASES``:
``simulate(..., N=base, error_estimate=True)`` (levels base/4, base/2, base; rtol 1e-8)
against the simulator's converged sequence N = 128, 256, 512 (rtol 1e-10, extrapolated
twice), for the swimming speed, efficiency, rotation rate and power over the last beat
(the swimmer converges at second order: ``validation/swimmer_study.py --convergence``).

``--timing``: the paper's case (mu = 100, gamma = 0, Sp = 4): wall time per beat of the
error-estimated result (one beat at each level from its periodic state, medians of
``--repeats``; the machine is shared, so the medians are noisy) and of the plain route
``simulate(Actuation(periods=5, start="linear"), error_estimate=True)`` per simulated beat.

    python validation/error_estimate.py [--N 80] [--rtol 1e-9] [--continuum] [--small] [--timing]
        [--swimmer] [--swimmer-N 64] [--method CompiledBDF] [--json out.json] [--write [FILE]]

Exit status 1 if a check fails: a ratio above 3, or (base N >= 80) Upsilon_x off by more
than 0.1 % or the paper's case by more than 0.01 %, or (--timing) one beat with its error
bar above 50 ms of integration.
"""
from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
import warnings

import numpy as np

from counterbend.linear import actuation
from counterbend.nonlinear import Actuation, BundleParameters, find_periodic, simulate
from counterbend.nonlinear.scenes import Swimmer
from counterbend.nonlinear.units import ParameterWarning
from counterbend.validation.continuum_reference import converged as continuum_converged
from counterbend.validation._record import add_write_option, write_results

__all__ = ["CASES", "NAMES", "PAPER", "SWIMMER_CASES", "compare", "main", "reference",
           "swimmer_compare", "swimmer_reference", "timing"]

A_PAPER = 0.4362
CASES = [(Sp, mu, g) for Sp, mu, g in itertools.product((2.0, 4.0, 8.0), (0.0, 100.0), (0.0, 1.0))]
PAPER = (4.0, 100.0, 0.0)
NAMES = ("upsilon_x", "tip_amplitude", "tip_phase")
REF_N = 640
RATIO_MAX = 3.0
#: (mu, gamma) of the swimmer's cases
SWIMMER_CASES = ((0.0, 0.0), (100.0, 1.0))
SWIMMER_REF_N = 512


def _twice(est):
    """{name: (value, uncertainty)}: a three-level estimate extrapolated twice (h^2, then
    h^4 removed); the uncertainty is the last change / 15."""
    out = {}
    Ns = np.array(est.levels, float)
    for name, e in est.estimates.items():
        q = np.array(e.values)
        r1 = q[1] + (q[1] - q[0]) / ((Ns[1] / Ns[0]) ** 2 - 1)
        r2 = q[2] + (q[2] - q[1]) / ((Ns[2] / Ns[1]) ** 2 - 1)
        out[name] = (float(r2 + (r2 - r1) / 15.0), float(abs(r2 - r1) / 15.0))
    return out


def swimmer_scene():
    return Swimmer(periods=2.0, start="linear")


def swimmer_reference(mu, gamma, N=SWIMMER_REF_N, rtol=1e-10, atol=1e-13):
    """{name: (value, uncertainty)} of the swimmer's last-beat scalars from simulate at
    N/4, N/2, N extrapolated twice."""
    res = simulate(BundleParameters(mu=mu, gamma=gamma, Sp=4.0), swimmer_scene(), N=N,
                   rtol=rtol, atol=atol, n_frames=2, error_estimate=True)
    return _twice(res.error_estimate)


def swimmer_compare(mu, gamma, ref, N=64, rtol=1e-8, atol=1e-11):
    """The swimmer's error-estimated scalars at base N against ``ref``: rows as
    :func:`compare`'s."""
    t0 = time.perf_counter()
    res = simulate(BundleParameters(mu=mu, gamma=gamma, Sp=4.0), swimmer_scene(), N=N,
                   rtol=rtol, atol=atol, n_frames=2, error_estimate=True)
    return _rows(res.error_estimate, ref, Swimmer.error_estimated, dict(Sp=4.0, mu=mu, gamma=gamma, N=N,
                                                        wall_s=time.perf_counter() - t0,
                                                        converged=True))


def _rows(est, ref, names, meta, continuum=None):
    """One row per observable: value, reference, true error, estimate, ratio, ..."""
    rows = []
    for name in names:
        e = est.estimates[name]
        value, (rv, ru) = e.value, ref[name]
        true = abs(_difference(name, value, rv))
        row = dict(meta, name=name, value=value, reference=rv, reference_uncertainty=ru,
                   true_error=true, raw_error=abs(_difference(name, e.values[-1], rv)),
                   estimate=e.error, ratio=true / e.error if e.error > 0 else math.inf,
                   relative_error=true / abs(rv) if rv else math.nan, order=e.order,
                   regime=e.regime)
        if continuum is not None:
            cv, cu = continuum[name]
            ce = abs(_difference(name, value, cv))
            row.update(continuum=cv, continuum_uncertainty=cu, continuum_error=ce,
                       continuum_ratio=ce / e.error if e.error > 0 else math.inf,
                       reference_vs_continuum=abs(_difference(name, rv, cv)))
        rows.append(row)
    return rows


def reference(Sp, mu, gamma, amplitude=A_PAPER, N=REF_N, method="CompiledBDF", rtol=1e-10,
              atol=1e-12):
    """{name: (value, uncertainty)} from find_periodic at N/4, N/2, N extrapolated twice."""
    res, info = find_periodic(BundleParameters(mu=mu, gamma=gamma, Sp=Sp),
                              Actuation(amplitude=amplitude, start="linear", periods=1), N=N,
                              rtol=rtol, atol=atol, tol=1e-10, method=method,
                              error_estimate=True)
    return _twice(info.error_estimate)


def linear_reference(Sp, mu, gamma, amplitude):
    """The linear theory's Upsilon_x and tip harmonic (s = 1) at this amplitude."""
    sol = actuation(Sp, mu, gamma, amplitude)
    return {"upsilon_x": (float(sol.propulsive_force()), 0.0),
            "tip_amplitude": (float(sol.amplitude_profile(1.0)), 0.0),
            "tip_phase": (float(sol.phase(1.0)), 0.0)}


def _difference(name, a, b):
    """a - b; phases compared modulo 2 pi (the simulator unwraps Phi along s)."""
    d = a - b
    if name == "tip_phase":
        d = (d + math.pi) % (2.0 * math.pi) - math.pi
    return d


def compare(Sp, mu, gamma, ref, N=80, amplitude=A_PAPER, rtol=1e-9, atol=1e-11, tol=1e-7,
            method="CompiledBDF", continuum=None):
    """One case: the error-estimated result at base N against ``ref`` (from
    :func:`reference` or :func:`linear_reference`) and, if given, ``continuum`` (from
    :func:`counterbend.validation.continuum_reference.converged`); rows {name, value,
    reference, true_error, estimate, ratio, ..., continuum, continuum_error,
    continuum_ratio, reference_vs_continuum}."""
    t0 = time.perf_counter()
    res, info = find_periodic(BundleParameters(mu=mu, gamma=gamma, Sp=Sp),
                              Actuation(amplitude=amplitude, start="linear", periods=1), N=N,
                              rtol=rtol, atol=atol, tol=tol, method=method, error_estimate=True)
    wall = time.perf_counter() - t0
    return _rows(info.error_estimate, ref, NAMES,
                 dict(Sp=Sp, mu=mu, gamma=gamma, N=N, wall_s=wall,
                      converged=bool(info.converged)), continuum)


def _beat(params, scene, N, x, rtol, atol, method, repeats):
    """One beat from ``x``, over ``repeats``: (median integration wall, median whole call,
    fastest integration wall; on a shared machine a 1 ms task is often preempted)."""
    integ, whole = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = simulate(params, scene, N=N, rtol=rtol, atol=atol, method=method, initial=x,
                     n_frames=2)
        whole.append(time.perf_counter() - t0)
        integ.append(r.stats.wall_s)
    return float(np.median(integ)), float(np.median(whole)), float(np.min(integ))


def timing(N=80, rtol=1e-6, atol=1e-8, method="CompiledBDF", repeats=5, periods=5):
    """The paper's case: seconds per beat of the error-estimated result.

    Per level (N/4, N/2, N, and N/4 at rtol/10), one beat from its periodic state, the
    bench_nonlinear protocol (integration wall, ``stats.wall_s``) and the whole
    ``simulate`` call (model set-up and the last-beat analysis included); their sums are
    the cost of one beat with its error bar.  Also ``simulate(periods=5,
    start="linear", error_estimate=True)`` as a user runs it, wall per simulated beat."""
    Sp, mu, g = PAPER
    p = BundleParameters(mu=mu, gamma=g, Sp=Sp)
    one = Actuation(amplitude=A_PAPER, start="linear", periods=1)
    runs = [(n, rtol, atol) for n in (N // 4, N // 2, N)] + [(N // 4, rtol / 10, atol / 10)]
    per_level = {}
    for n, r, a in runs:
        res, _ = find_periodic(p, one, N=n, rtol=min(r, 1e-7), atol=min(a, 1e-9),
                               method=method, n_frames=2)
        per_level[f"N={n},rtol={r:g}"] = _beat(p, one, n, res.theta[0], r, a, method, repeats)
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = simulate(p, Actuation(amplitude=A_PAPER, start="linear", periods=periods), N=N,
                       rtol=rtol, atol=atol, method=method, n_frames=2, error_estimate=True)
        walls.append(time.perf_counter() - t0)
    return {"N": N, "rtol": rtol, "method": method, "repeats": repeats,
            "beat_s_per_level": per_level,
            "beat_integration_s_with_estimate": float(sum(v[0] for v in per_level.values())),
            "beat_call_s_with_estimate": float(sum(v[1] for v in per_level.values())),
            "beat_integration_s_alone": per_level[f"N={N},rtol={rtol:g}"][0],
            "beat_fastest_integration_s_with_estimate": float(sum(v[2] for v in per_level.values())),
            "beat_fastest_integration_s_alone": per_level[f"N={N},rtol={rtol:g}"][2],
            "simulate_periods": periods, "simulate_s_per_beat": float(np.median(walls)) / periods,
            "simulate_upsilon_x": float(res.upsilon_x),
            "simulate_estimated_error": float(res.estimated_error["upsilon_x"])}


def _table(rows, title):
    lines = [f"\n{title}\n", "| Sp | mu | gamma | observable | value | true error | at N alone "
             "| estimate | ratio | order | regime |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['Sp']:g} | {r['mu']:g} | {r['gamma']:g} | {r['name']} | "
                     f"{r['value']:.8g} | {r['true_error']:.2e} | {r['raw_error']:.2e} | "
                     f"{r['estimate']:.2e} | {r['ratio']:.2f} | {r['order']:.2f} | {r['regime']} |")
    return "\n".join(lines)


def _continuum_table(rows):
    lines = ["\nagainst the independent continuum reference (Chebyshev x Fourier collocation, "
             "M, K = 24, 32 and 32, 40)\n",
             "| Sp | mu | gamma | observable | continuum | its resolution change | converged "
             "simulator - continuum | true error | estimate | ratio |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['Sp']:g} | {r['mu']:g} | {r['gamma']:g} | {r['name']} | "
                     f"{r['continuum']:.10g} | {r['continuum_uncertainty']:.1e} | "
                     f"{r['reference_vs_continuum']:.1e} | {r['continuum_error']:.2e} | "
                     f"{r['estimate']:.2e} | {r['continuum_ratio']:.2f} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--N", type=int, default=80, help="base N of the estimate (default 80)")
    ap.add_argument("--rtol", type=float, default=1e-9, help="rtol of the estimate (default 1e-9)")
    ap.add_argument("--tol", type=float, default=1e-7, help="periodic-orbit tolerance (1e-7)")
    ap.add_argument("--method", default="CompiledBDF")
    ap.add_argument("--ref-N", type=int, default=REF_N, help="finest reference level (640)")
    ap.add_argument("--cases", choices=("all", "paper", "none"), default="all",
                    help="actuation cases: all 12, the paper's, or none (e.g. --swimmer only)")
    ap.add_argument("--continuum", action="store_true",
                    help="also against the independent continuum reference (space-time "
                         "spectral collocation, validation/continuum_reference.py; ~10 s a case)")
    ap.add_argument("--small", action="store_true",
                    help="also against the linear theory at A = 1e-3 (independent reference)")
    ap.add_argument("--timing", action="store_true", help="the paper's case: seconds per beat")
    ap.add_argument("--swimmer", action="store_true",
                    help="also the free swimmer's speed, efficiency, rotation rate and power "
                         "(SWIMMER_CASES) against its converged sequence")
    ap.add_argument("--swimmer-N", type=int, default=64, help="base N of the swimmer (64)")
    ap.add_argument("--swimmer-ref-N", type=int, default=SWIMMER_REF_N,
                    help=f"finest swimmer reference level ({SWIMMER_REF_N})")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", metavar="FILE", help="write every row as JSON")
    add_write_option(ap, "error_estimate")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore", ParameterWarning)
    cases = {"all": CASES, "paper": [PAPER], "none": []}[args.cases]
    rows, small, swim, failures = [], [], [], []
    for Sp, mu, g in cases:
        ref = reference(Sp, mu, g, N=args.ref_N, method=args.method)
        cont = continuum_converged(Sp, mu, g, A_PAPER) if args.continuum else None
        rows += compare(Sp, mu, g, ref, N=args.N, rtol=args.rtol, atol=args.rtol * 1e-2,
                        tol=args.tol, method=args.method, continuum=cont)
        if args.small:
            A = 1e-3
            small += compare(Sp, mu, g, linear_reference(Sp, mu, g, A), N=args.N, amplitude=A,
                             rtol=1e-10, atol=1e-15, tol=1e-12, method=args.method)
        print(f"done Sp={Sp:g} mu={mu:g} gamma={g:g}", file=sys.stderr, flush=True)
    if args.swimmer:
        for mu, g in SWIMMER_CASES:
            swim += swimmer_compare(mu, g, swimmer_reference(mu, g, N=args.swimmer_ref_N),
                                    N=args.swimmer_N)
            print(f"done swimmer mu={mu:g} gamma={g:g}", file=sys.stderr, flush=True)
    for r in swim:
        if r["ratio"] > RATIO_MAX:
            failures.append(f"swimmer {r['name']} at mu={r['mu']:g}, gamma={r['gamma']:g}: "
                            f"true/estimate = {r['ratio']:.2f}")
    for r in rows:
        if r.get("continuum_ratio", 0.0) > RATIO_MAX:
            failures.append(f"{r['name']} at Sp={r['Sp']:g}, mu={r['mu']:g}, gamma={r['gamma']:g}: "
                            f"true/estimate = {r['continuum_ratio']:.2f} against the continuum")
    for r in rows + small:
        if r["ratio"] > RATIO_MAX:
            failures.append(f"{r['name']} at Sp={r['Sp']:g}, mu={r['mu']:g}, gamma={r['gamma']:g}, "
                            f"A={'1e-3' if r in small else A_PAPER}: true/estimate = {r['ratio']:.2f}")
    for r in rows if args.N >= 80 else []:     # the accuracy targets: base N = 80
        if r["name"] == "upsilon_x" and r["relative_error"] > 1e-3:
            failures.append(f"Upsilon_x at Sp={r['Sp']:g}, mu={r['mu']:g}, gamma={r['gamma']:g}: "
                            f"relative error {r['relative_error']:.2e} > 0.1 %")
        if ((r["Sp"], r["mu"], r["gamma"]) == PAPER and r["name"] == "upsilon_x"
                and r["relative_error"] > 1e-4):
            failures.append(f"paper's case: relative error {r['relative_error']:.2e} > 0.01 %")
    report = []

    def say(text):
        print(text)
        report.append(text)

    if rows:
        say(_table(rows, f"A = {A_PAPER}, base N = {args.N}, rtol = {args.rtol:g}; reference: "
                           f"simulator's Richardson sequence N = {args.ref_N // 4}, "
                           f"{args.ref_N // 2}, {args.ref_N}"))
        ups = [r for r in rows if r["name"] == "upsilon_x"]
        say(f"\nUpsilon_x: worst relative error {max(r['relative_error'] for r in ups):.2e}, "
              f"worst true/estimate {max(r['ratio'] for r in ups):.2f}, "
              f"smallest {min(r['ratio'] for r in ups):.2f}; all observables: worst ratio "
              f"{max(r['ratio'] for r in rows):.2f}")
    if args.continuum:
        say(_continuum_table(rows))
        say(f"\nagainst the continuum: worst true/estimate "
              f"{max(r['continuum_ratio'] for r in rows):.2f}; the simulator's converged "
              f"sequence and the continuum differ by at most "
              f"{max(r['reference_vs_continuum'] for r in rows):.1e} (absolute)")
    if small:
        say(_table(small, f"A = 1e-3 against the linear theory (independent), base N = {args.N}"))
        say(f"\nworst true/estimate against the linear theory: "
              f"{max(r['ratio'] for r in small):.2f}")
    if swim:
        say(_table(swim, f"free swimmer (Sp = 4, shipped scene, 2 beats from the linear "
                           f"start), base N = {args.swimmer_N}, rtol 1e-8; reference: N = "
                           f"{args.swimmer_ref_N // 4}, {args.swimmer_ref_N // 2}, "
                           f"{args.swimmer_ref_N} (rtol 1e-10)"))
        say(f"\nswimmer: worst true/estimate {max(r['ratio'] for r in swim):.2f}")
    out = {"rows": rows, "small_amplitude": small, "swimmer": swim, "failures": failures}
    if args.timing:
        out["timing"] = tm = timing(N=args.N, method=args.method, repeats=args.repeats)
        say(f"\npaper's case, N = {tm['N']}, rtol = {tm['rtol']:g}, {tm['method']}, medians "
              f"of {tm['repeats']}: one beat with its error bar "
              f"{1e3 * tm['beat_integration_s_with_estimate']:.1f} ms integration "
              f"(bench protocol), {1e3 * tm['beat_call_s_with_estimate']:.1f} ms whole calls; "
              f"at N alone {1e3 * tm['beat_integration_s_alone']:.1f} ms; fastest of the "
              f"repeats: {1e3 * tm['beat_fastest_integration_s_with_estimate']:.1f} ms with, "
              f"{1e3 * tm['beat_fastest_integration_s_alone']:.1f} ms alone. Per level "
              "(integration, whole call, fastest integration): "
              + ", ".join(f"{k}: {1e3 * v[0]:.1f}, {1e3 * v[1]:.1f}, {1e3 * v[2]:.1f} ms"
                          for k, v in tm["beat_s_per_level"].items()))
        say(f"  simulate(periods={tm['simulate_periods']}, start='linear', "
              f"error_estimate=True): {1e3 * tm['simulate_s_per_beat']:.1f} ms per simulated "
              f"beat, Upsilon_x = {tm['simulate_upsilon_x']:.8g} +- "
              f"{tm['simulate_estimated_error']:.1e}")
        ref = next(r["reference"] for r in rows if (r["Sp"], r["mu"], r["gamma"]) == PAPER
                   and r["name"] == "upsilon_x") if any((r["Sp"], r["mu"], r["gamma"]) == PAPER
                                                        for r in rows) else None
        if ref is not None:
            rel = abs(tm["simulate_upsilon_x"] - ref) / abs(ref)
            out["timing"]["simulate_relative_error"] = rel
            say(f"  its relative error against the reference: {rel:.2e}")
            if rel > 1e-4:
                failures.append(f"simulate route: relative error {rel:.2e} > 0.01 %")
        if tm["beat_integration_s_with_estimate"] > 0.05:
            failures.append(f"one beat with its error bar: "
                            f"{tm['beat_integration_s_with_estimate']:.3f} s > 50 ms")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    for f in failures:
        say(f"FAILED: {f}")
    if args.write:
        write_results(
            args.write, "Error bars against converged references", script=__file__, argv=argv,
            data=out, body="\n".join(report) + ("" if failures else "\n\nAll checks passed."),
            settings=f"Periodic state of the angular actuation at A = {A_PAPER} (find_periodic), "
                     f"error_estimate=True from base N = {args.N} (levels N/4, N/2, N), rtol "
                     f"{args.rtol:g}, tol {args.tol:g}, {args.method}; ratio = true error / "
                     f"estimate (the check: at most {RATIO_MAX:g}).")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
