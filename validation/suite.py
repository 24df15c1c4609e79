"""Validation suite of counterbend (issue 5): one command, one report.

    python validation/suite.py [--quick] --out DIR      (also: counterbend validate ...)

Writes into DIR a Markdown report ``report.md`` with PNG plots, ``summary.json``
(the headline figures of every section) and the raw numbers (``*.csv``,
``raw.json``). Every number in the report comes from the run that wrote it.

Sections
  1. small-amplitude limit: nonlinear simulator at small amplitude against
     counterbend.linear (A(s), Phi(s), Upsilon_x/A^2, relaxation decay rates), errors
     and the observed order of convergence in N;
  2. where linear theory holds: Upsilon_x and the tip amplitude against the base
     amplitude A (0.01 .. 1.2 rad), the amplitudes of a 1 % and 10 % departure;
  3. work-precision: error of Upsilon_x and of theta(s, t) over a beat against wall
     time for N x rtol x solver sweeps, against a Richardson-extrapolated reference;
  4. stiff and extreme cases (mu = 1e4, Sp = 30, A = 1.2 at gamma = 0 and 1,
     N = 1000, hundreds of beats, folding probe forces), each in its own process
     with a time limit: finished?, wall, steps, energy, convergence in N, reason of
     a failure;
  5. cost scaling: wall per simulated beat against N with the fitted exponent;
  6. error bars: ``error_estimate=True`` against converged references (cases of
     validation/error_estimate.py; the check: the estimate does not underestimate the
     true error of the extrapolated value by more than 3x);
  7. self-organised beating: the dynein motors' onset bracket, small limit cycles
     against counterbend.linear.hopf, the motor power balance, the Hopf's type
     (validation/motors_study.py's checks).

API: ``run_suite(out_dir, quick=False, smoke=False) -> dict`` (the summary) and
``main(argv)``. ``smoke=True`` is a tiny version (a handful of short runs) for the
default test run.
"""
import argparse
import csv
import json
import math
import multiprocessing
import os
import sys
import time
import traceback
import warnings

import numpy as np

from counterbend.validation._record import add_write_option, machine, results_path, write_results

PAPER = dict(mu=100.0, gamma=0.0, Sp=4.0)
PAPER_A = 0.4362
SOLVERS = ("LSODA", "BDF", "Radau", "ChainBDF", "CompiledBDF")

# ---------------------------------------------------------------------------
# configurations
# ---------------------------------------------------------------------------
FULL = dict(
    name="full",
    s1_mus=(0.0, 10.0, 100.0, 1000.0), s1_gammas=(0.0, 0.5, 1.0), s1_Sps=(1.0, 2.0, 4.0, 8.0, 16.0),
    s1_Ns=(20, 40, 80, 160), s1_amp=1e-3, s1_rtol=1e-10,
    s1_relax_Ns=(20, 40, 80, 160), s1_modes=(1, 2),
    s1_profile_cases=((0.0, 0.0, 4.0), (100.0, 0.0, 4.0), (100.0, 1.0, 4.0), (1000.0, 0.5, 16.0)),
    s2_cases=((0.0, 0.0, 4.0), (100.0, 0.0, 4.0), (100.0, 1.0, 4.0)),
    s2_amps=tuple(np.round(np.geomspace(0.01, 1.2, 18), 5)), s2_Ns=(80, 160),
    s3_Ns=(20, 40, 80, 160, 320, 640), s3_rtols=(1e-3, 1e-5, 1e-7, 1e-9),
    s3_max_N=dict(LSODA=320, BDF=320, Radau=160, ChainBDF=640, CompiledBDF=1280),
    s3_ref_N=1280, s3_ref_rtol=1e-10, s3_repeats=2,
    s4_timeout=240.0, s4_blayer_Ns=(100, 200, 400, 800), s4_sp30_Ns=(60, 120, 240, 480),
    s4_bigA_Ns=(40, 80, 160, 320), s4_long_periods=300, s4_long_N=40, s4_probe_Ns=(40, 80, 160),
    s4_N1000=True,
    s5_Ns=(50, 100, 200, 400, 700, 1000), s5_repeats=3, s5_methods=("CompiledBDF", "ChainBDF"),
    s6_cases=((2.0, 0.0, 0.0), (4.0, 100.0, 0.0), (8.0, 100.0, 1.0)), s6_N=80, s6_ref_N=640,
    s6_continuum=True,
    s6_swimmer=((100.0, 1.0),), s6_swimmer_N=64, s6_swimmer_ref_N=512,
    s7_cases=((10.0, 0.5), (100.0, 0.0), (100.0, 0.5), (1000.0, 0.5)), s7_N=40,
    s7_Ns=(20, 40, 80),
    case_timeout=120.0,
)
QUICK = dict(
    FULL, name="quick",
    s1_Ns=(20, 40, 80), s1_relax_Ns=(20, 40, 80), s1_modes=(1, 2),
    s2_amps=tuple(np.round(np.geomspace(0.01, 1.2, 11), 5)), s2_Ns=(60,),
    s3_Ns=(20, 40, 80, 160), s3_rtols=(1e-4, 1e-6, 1e-8),
    s3_max_N=dict(LSODA=160, BDF=160, Radau=80, ChainBDF=160, CompiledBDF=640),
    s3_ref_N=640, s3_ref_rtol=1e-10, s3_repeats=3,
    s4_timeout=60.0, s4_blayer_Ns=(100, 200, 400), s4_sp30_Ns=(60, 120, 240),
    s4_bigA_Ns=(40, 80, 160), s4_long_periods=100, s4_long_N=40, s4_probe_Ns=(40, 80, 160),
    s5_Ns=(50, 100, 200, 400, 1000), s5_repeats=3, s5_methods=("auto",),
    s6_cases=((4.0, 100.0, 0.0), (8.0, 100.0, 1.0)), s6_N=40, s6_ref_N=320, s6_continuum=False,
    s6_swimmer=((100.0, 1.0),), s6_swimmer_N=32, s6_swimmer_ref_N=256,
    s7_cases=((100.0, 0.0), (100.0, 0.5)), s7_Ns=(),
    case_timeout=60.0,
)
SMOKE = dict(
    FULL, name="smoke",
    s1_mus=(0.0, 100.0), s1_gammas=(0.0,), s1_Sps=(4.0,), s1_Ns=(10, 20), s1_relax_Ns=(10, 20),
    s1_modes=(1,), s1_profile_cases=((100.0, 0.0, 4.0),),
    s2_cases=((100.0, 0.0, 4.0),), s2_amps=(0.01, 0.3, 1.2), s2_Ns=(20,),
    s3_Ns=(10, 20), s3_rtols=(1e-4, 1e-6), s3_max_N=dict(LSODA=20, BDF=10, Radau=10, ChainBDF=20, CompiledBDF=20),
    s3_ref_N=80, s3_ref_rtol=1e-9, s3_repeats=1,
    s4_timeout=30.0, s4_blayer_Ns=(20, 40), s4_sp30_Ns=(20, 40), s4_bigA_Ns=(20, 40),
    s4_long_periods=5, s4_long_N=10, s4_probe_Ns=(10, 20), s4_N1000=False,
    s5_Ns=(20, 40, 80), s5_repeats=1, s5_methods=("auto",),
    s6_cases=((4.0, 100.0, 0.0),), s6_N=32, s6_ref_N=128, s6_continuum=False,
    s6_swimmer=(), s6_swimmer_N=32,
    s6_swimmer_ref_N=128,
    s7_cases=((100.0, 0.5),), s7_N=20, s7_Ns=(),
    case_timeout=20.0,
)


def log(msg):
    print(f"[validate {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def _reason(exc):
    return f"{type(exc).__name__}: {exc}"


def _finite_or_none(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _finite_or_none(obj)
    return obj


def write_csv(path, rows):
    keys = []
    for r in rows:
        for k in r:
            if k not in keys and not isinstance(r[k], (list, tuple, np.ndarray, dict)):
                keys.append(k)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in keys})


def fmt(x, spec=".2e"):
    if x is None:
        return "–"
    if isinstance(x, str):
        return x
    try:
        if not math.isfinite(float(x)):
            return "nan"
    except (TypeError, ValueError):
        return str(x)
    return format(float(x), spec)


def md_table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def observed_orders(Ns, errs):
    """Pairwise orders log(e_i/e_{i+1})/log(N_{i+1}/N_i) and the least-squares slope."""
    Ns, errs = np.asarray(Ns, float), np.asarray(errs, float)
    ok = np.isfinite(errs) & (errs > 0)
    pair = []
    for i in range(len(Ns) - 1):
        if ok[i] and ok[i + 1]:
            pair.append(float(np.log(errs[i] / errs[i + 1]) / np.log(Ns[i + 1] / Ns[i])))
        else:
            pair.append(math.nan)
    fit = (float(-np.polyfit(np.log(Ns[ok]), np.log(errs[ok]), 1)[0]) if ok.sum() >= 2
           else math.nan)
    return pair, fit


def _warm():
    """Load/compile the numba kernels outside every timing."""
    from counterbend.nonlinear import Actuation, BundleParameters, Relaxation, simulate
    for method in SOLVERS:                  # N = 16 resolves Sp = 4 (no ParameterWarning)
        simulate(BundleParameters(Sp=4.0), Actuation(amplitude=0.05, periods=0.2), N=16,
                 n_frames=2, method=method)
    simulate(BundleParameters(Sp=4.0), Actuation(amplitude=0.05, periods=0.2), N=200, n_frames=2)
    simulate(BundleParameters(mu=10.0), Relaxation(duration=0.01), N=8, n_frames=2)


def periodic_beat(p, A, N, rtol, method="auto", atol=None, tol=None, n_frames=2,
                  observables=("fluid",), repeats=1, maxiter=50, grid="auto", grading=None):
    """Periodic state by shooting (start='linear'), then ``repeats`` timed beats from it.

    Returns (result of the last timed beat, dict with wall_s_per_beat (median), periodic
    solve wall, map evaluations, residual, converged)."""
    from counterbend.nonlinear import Actuation, find_periodic, simulate
    atol = rtol * A if atol is None else atol
    tol = max(3.0 * rtol, 1e-9) * A if tol is None else tol
    t0 = time.perf_counter()
    per, info = find_periodic(p, Actuation(amplitude=A, periods=1, start="linear"), N=N,
                              rtol=rtol, atol=atol, tol=tol, method=method, n_frames=2,
                              maxiter=maxiter, grid=grid, grading=grading)
    wall_p = time.perf_counter() - t0
    x0 = per.theta[0]
    walls, res = [], None
    for _ in range(max(1, repeats)):
        res = simulate(p, Actuation(amplitude=A, periods=1), N=N, rtol=rtol, atol=atol,
                       method=method, n_frames=n_frames, initial=x0, observables=observables,
                       grid=grid, grading=grading)
        walls.append(res.stats.wall_s)
    return res, dict(wall_s_per_beat=float(np.median(walls)), wall_s_periodic=wall_p,
                     map_evaluations=info.map_evaluations, residual=info.residual,
                     converged=bool(info.converged), method=res.stats.method,
                     steps=res.stats.steps, nfev=res.stats.nfev, njev=res.stats.njev,
                     nlu=res.stats.nlu)


# ---------------------------------------------------------------------------
# 1. small-amplitude limit
# ---------------------------------------------------------------------------
def _align_phase(phi_nl, phi_lin):
    k = np.round((phi_lin[0] - phi_nl[0]) / (2 * np.pi))
    return phi_nl + 2 * np.pi * k


#: integrator of sections 1 and 2 (LSODA, the "auto" choice below N = 150, can hang:
#: see the LSODA case of section 4)
S12_METHOD = "CompiledBDF"


def _s1_case(mu, gamma, Sp, N, A, rtol, grid="auto", grading=None):
    from counterbend.linear import actuation
    from counterbend.nonlinear import BundleParameters
    lin = actuation(Sp, mu, gamma, A)
    ups_lin = float(lin.propulsive_force()) / A ** 2
    p = BundleParameters(mu=mu, gamma=gamma, Sp=Sp)
    # tol well below the discretisation error of every observable: at tol = 1e-7 A the linear
    # start already passes at mu = 1000, gamma = 1, Sp = 1, N = 160 (residual 6.9e-11) and
    # that first beat's Upsilon_x is off by 1.0e-4 where the periodic state's is 1.05e-5
    res, info = periodic_beat(p, A, N, rtol, method=S12_METHOD, tol=1e-9 * A, grid=grid,
                              grading=grading)
    s = res.s
    a_lin = np.asarray(lin.amplitude_profile(s), float)
    ph_lin = np.asarray(lin.phase(s), float)
    ph_nl = _align_phase(np.asarray(res.harmonic_phase), ph_lin)
    ups = res.upsilon_x / A ** 2
    return dict(upsilon_nl=ups,
                err_A=float(np.max(np.abs(res.harmonic_amplitude - a_lin)) / A),
                err_phi=float(np.max(np.abs(ph_nl - ph_lin))),
                err_ups=abs(ups - ups_lin) / abs(ups_lin), err_ups_abs=abs(ups - ups_lin),
                wall_s=info["wall_s_periodic"] + info["wall_s_per_beat"],
                residual=info["residual"], converged=info["converged"],
                method=info["method"], steps=info["steps"],
                profile=dict(s=s, A_nl=res.harmonic_amplitude / A, phi_nl=ph_nl))


def _relax_case(mu, gamma, n, N, A, rate, t_lo, t_hi):
    from counterbend.nonlinear import BundleParameters, Relaxation, simulate
    p = BundleParameters(mu=mu, gamma=gamma)
    res = simulate(p, Relaxation(initial=("mode", n, A), duration=t_hi / rate), N=N, rtol=1e-9,
                   atol=1e-12 * A, n_frames=81, observables=("energies",), method=S12_METHOD)
    sel = res.t >= t_lo / rate
    rate_nl = -np.polyfit(res.t[sel], np.log(np.sqrt(res.energy[sel])), 1)[0]
    return dict(rate_nl=float(rate_nl), err_rate=abs(rate_nl / rate - 1), wall_s=res.stats.wall_s,
                steps=res.stats.steps, method=res.stats.method,
                energy_monotone=bool(np.all(np.diff(res.energy) <= 1e-14 * res.energy[0])))


def section_small_amplitude(cfg, out_dir):
    from counterbend.linear import actuation, relaxation_eigenvalues
    from counterbend.nonlinear import BundleParameters, Relaxation, simulate
    A, rtol = cfg["s1_amp"], cfg["s1_rtol"]
    act_rows, profiles = [], {}
    for mu in cfg["s1_mus"]:
        for gamma in cfg["s1_gammas"]:
            for Sp in cfg["s1_Sps"]:
                lin = actuation(Sp, mu, gamma, A)
                ups_lin = float(lin.propulsive_force()) / A ** 2
                for N in cfg["s1_Ns"]:
                    row = dict(mu=mu, gamma=gamma, Sp=Sp, N=N, amplitude=A, rtol=rtol,
                               method=S12_METHOD, upsilon_lin=ups_lin)
                    status, val, _ = run_isolated(_s1_case, (mu, gamma, Sp, N, A, rtol),
                                                  cfg["case_timeout"])
                    if not _failed(row, status, val, f"s1 actuation mu={mu} gamma={gamma} Sp={Sp} N={N}"):
                        prof = val.pop("profile")
                        row.update(val, failed=False)
                        if (mu, gamma, Sp) in cfg["s1_profile_cases"] and N == max(cfg["s1_Ns"]):
                            profiles[(mu, gamma, Sp)] = dict(prof, N=N)
                    act_rows.append(row)
        log(f"  s1 actuation mu={mu} done")
    # relaxation
    relax_rows = []
    for mu in cfg["s1_mus"]:
        for gamma in cfg["s1_gammas"]:
            lam = np.asarray(relaxation_eigenvalues(mu, gamma, n=max(cfg["s1_modes"])), float)
            for n in cfg["s1_modes"]:
                rate = float(lam[n - 1] ** 4)
                t_lo, t_hi = (0.5, 2.5) if n == 1 else (0.3, 1.5)
                for N in cfg["s1_relax_Ns"]:
                    row = dict(mu=mu, gamma=gamma, mode=n, N=N, amplitude=A, rate_lin=rate)
                    status, val, _ = run_isolated(_relax_case, (mu, gamma, n, N, A, rate, t_lo, t_hi),
                                                  cfg["case_timeout"])
                    if not _failed(row, status, val, f"s1 relaxation mu={mu} gamma={gamma} n={n} N={N}"):
                        row.update(val, failed=False)
                    relax_rows.append(row)
    log("  s1 relaxation done")
    # orders
    Ns = list(cfg["s1_Ns"])
    order_rows = []
    for mu in cfg["s1_mus"]:
        for gamma in cfg["s1_gammas"]:
            for Sp in cfg["s1_Sps"]:
                rr = [r for r in act_rows if (r["mu"], r["gamma"], r["Sp"]) == (mu, gamma, Sp)]
                o = dict(mu=mu, gamma=gamma, Sp=Sp)
                for q in ("err_A", "err_phi", "err_ups"):
                    e = [r.get(q, math.nan) for r in rr]
                    pair, fit = observed_orders(Ns, e)
                    o[q] = e[-1]
                    o[q.replace("err", "order")] = pair[-1] if pair else math.nan
                o["failed"] = any(r["failed"] for r in rr)
                o["reasons"] = "; ".join(r["reason"] for r in rr if r["failed"])
                order_rows.append(o)
    relax_order = []
    for mu in cfg["s1_mus"]:
        for gamma in cfg["s1_gammas"]:
            for n in cfg["s1_modes"]:
                rr = [r for r in relax_rows if (r["mu"], r["gamma"], r["mode"]) == (mu, gamma, n)]
                e = [r.get("err_rate", math.nan) for r in rr]
                pair, fit = observed_orders(cfg["s1_relax_Ns"], e)
                relax_order.append(dict(mu=mu, gamma=gamma, mode=n, err_rate=e[-1],
                                        order_rate=pair[-1] if pair else math.nan,
                                        rate_lin=rr[0]["rate_lin"],
                                        rate_nl=rr[-1].get("rate_nl", math.nan),
                                        failed=any(r["failed"] for r in rr),
                                        reasons="; ".join(r["reason"] for r in rr if r["failed"])))
    write_csv(os.path.join(out_dir, "small_amplitude_actuation.csv"), act_rows)
    write_csv(os.path.join(out_dir, "small_amplitude_relaxation.csv"), relax_rows)
    figs = _plot_s1(cfg, act_rows, relax_rows, profiles, out_dir)

    def med(rows, key):
        v = [r[key] for r in rows if r.get(key) is not None and np.isfinite(r[key])]
        return float(np.median(v)) if v else math.nan

    def mx(rows, key):
        v = [r[key] for r in rows if r.get(key) is not None and np.isfinite(r[key])]
        return float(np.max(v)) if v else math.nan

    Nf = max(Ns)
    fin = [r for r in act_rows if r["N"] == Nf and not r["failed"]]
    worst = max(fin, key=lambda r: r["err_ups"]) if fin else None
    summary = dict(
        amplitude=A, rtol=rtol, N=Nf, Ns=Ns, cases=len(order_rows),
        failures=[dict(mu=r["mu"], gamma=r["gamma"], Sp=r["Sp"], N=r["N"], reason=r["reason"])
                  for r in act_rows if r["failed"]]
        + [dict(mu=r["mu"], gamma=r["gamma"], mode=r["mode"], N=r["N"], reason=r["reason"])
           for r in relax_rows if r["failed"]],
        max_err_A=mx(fin, "err_A"), max_err_phi=mx(fin, "err_phi"),
        max_err_upsilon=mx(fin, "err_ups"), median_err_upsilon=med(fin, "err_ups"),
        worst_upsilon_case=(dict(mu=worst["mu"], gamma=worst["gamma"], Sp=worst["Sp"],
                                 err=worst["err_ups"]) if worst else None),
        median_order_A=med(order_rows, "order_A"), median_order_phi=med(order_rows, "order_phi"),
        median_order_upsilon=med(order_rows, "order_ups"),
        min_order_upsilon=float(np.nanmin([r["order_ups"] for r in order_rows]))
        if order_rows else math.nan,
        relaxation=dict(N=max(cfg["s1_relax_Ns"]), modes=list(cfg["s1_modes"]),
                        max_err_rate=mx(relax_order, "err_rate"),
                        median_order_rate=med(relax_order, "order_rate")),
    )
    # markdown
    md = [f"## 1. Small-amplitude limit against the linear theory\n",
          f"Base amplitude A = {A:g} rad (nonlinear corrections ~A² = {A*A:.0e}), integrator "
          f"rtol = {rtol:g}, atol = rtol·A; periodic state by shooting (`find_periodic`, start "
          f"from the linear solution, residual ≤ 1e-7·A). Errors at the segment midpoints: "
          f"`err A` = max_s |A_nl(s) − A_lin(s)|/A, `err Φ` = max_s |Φ_nl − Φ_lin| (rad), "
          f"`err Υ` = |Υx/A²(nl) − Υx/A²(lin)| / |Υx/A²(lin)|. Orders: from the last two N "
          f"({Ns[-2]}, {Ns[-1]}). Segment grid: the default (`grid=\"auto\"`: uniform for "
          f"μ ≤ 100, graded towards base and tip above, ratio 12 at μ = 1000; "
          f"`validation/graded_grid.py` compares it with the uniform grid).\n",
          f"**Headline (N = {Nf}, {len(order_rows)} cases):** max err A = {fmt(summary['max_err_A'])}, "
          f"max err Φ = {fmt(summary['max_err_phi'])} rad, max err Υx = {fmt(summary['max_err_upsilon'])} "
          f"(median {fmt(summary['median_err_upsilon'])}); median observed order "
          f"A: {fmt(summary['median_order_A'], '.2f')}, Φ: {fmt(summary['median_order_phi'], '.2f')}, "
          f"Υx: {fmt(summary['median_order_upsilon'], '.2f')}. "
          f"Failures: {len(summary['failures'])}.\n"]
    md += [f"![profiles]({figs['profiles']})\n", f"![errors]({figs['errors']})\n"]
    rows = []
    for o in order_rows:
        rows.append([fmt(o["mu"], "g"), fmt(o["gamma"], "g"), fmt(o["Sp"], "g"),
                     fmt(o["err_A"]), fmt(o["order_A"], ".2f"), fmt(o["err_phi"]),
                     fmt(o["order_phi"], ".2f"), fmt(o["err_ups"]), fmt(o["order_ups"], ".2f"),
                     ("FAILED: " + o["reasons"]) if o["failed"] else ""])
    md.append(f"Actuation, N = {Nf}:\n")
    md.append(md_table(["μ", "γ", "Sp", "err A", "order", "err Φ", "order", "err Υx", "order",
                        "failure"], rows))
    md.append(f"\nRelaxation from the linear mode n (amplitude {A:g}), decay rate from a log fit of "
              f"√(elastic energy) over t·λₙ⁴ ∈ [0.5, 2.5] (n = 1) or [0.3, 1.5] (n = 2), "
              f"rtol = 1e-9; N = {max(cfg['s1_relax_Ns'])}; max error "
              f"{fmt(summary['relaxation']['max_err_rate'])}, median order "
              f"{fmt(summary['relaxation']['median_order_rate'], '.2f')}.\n")
    rows = [[fmt(o["mu"], "g"), fmt(o["gamma"], "g"), o["mode"], fmt(o["rate_lin"], ".6g"),
             fmt(o["rate_nl"], ".6g"), fmt(o["err_rate"]), fmt(o["order_rate"], ".2f"),
             ("FAILED: " + o["reasons"]) if o["failed"] else ""] for o in relax_order]
    md.append(md_table(["μ", "γ", "n", "λₙ⁴ linear", "rate nonlinear", "rel. error", "order",
                        "failure"], rows))
    md.append(f"\n![relaxation]({figs['relaxation']})\n")
    return summary, dict(actuation=act_rows, relaxation=relax_rows), "\n".join(md)


def _plot_s1(cfg, act_rows, relax_rows, profiles, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from counterbend.linear import actuation
    figs = {}
    # profiles
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    sf = np.linspace(0, 1, 301)
    for i, ((mu, gamma, Sp), pr) in enumerate(profiles.items()):
        c = f"C{i}"
        lin = actuation(Sp, mu, gamma, 1.0)
        ax[0].plot(sf, np.asarray(lin.amplitude_profile(sf), float), c, lw=1.2,
                   label=f"linear μ={mu:g}, γ={gamma:g}, Sp={Sp:g}")
        ax[0].plot(pr["s"], pr["A_nl"], c + "o", ms=3, mfc="none")
        phl = np.asarray(lin.phase(sf), float)
        ax[1].plot(sf, phl, c, lw=1.2)
        ax[1].plot(pr["s"], pr["phi_nl"] - 2 * np.pi * np.round((pr["phi_nl"][0] - np.interp(pr["s"][0], sf, phl)) / (2 * np.pi)),
                   c + "o", ms=3, mfc="none")
    ax[0].plot([], [], "ko", mfc="none", ms=3, label=f"nonlinear, N = {max(cfg['s1_Ns'])}")
    ax[0].set_xlabel("s / L"); ax[0].set_ylabel("A(s) / A"); ax[0].legend(fontsize=7)
    ax[1].set_xlabel("s / L"); ax[1].set_ylabel("Φ(s)  [rad]")
    ax[0].set_title(f"amplitude, A = {cfg['s1_amp']:g}"); ax[1].set_title("phase")
    fig.tight_layout()
    figs["profiles"] = "s1_profiles.png"
    fig.savefig(os.path.join(out_dir, figs["profiles"]), dpi=110); plt.close(fig)
    # error vs N
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.3))
    Ns = np.array(cfg["s1_Ns"], float)
    cmap = plt.get_cmap("viridis")
    Sps = list(cfg["s1_Sps"])
    for j, (q, lab) in enumerate((("err_A", "max |A_nl − A_lin| / A"), ("err_phi", "max |Φ_nl − Φ_lin|  [rad]"),
                                  ("err_ups", "|Υx,nl / Υx,lin − 1|"))):
        allv = []
        for mu in cfg["s1_mus"]:
            for gamma in cfg["s1_gammas"]:
                for k, Sp in enumerate(Sps):
                    rr = [r for r in act_rows if (r["mu"], r["gamma"], r["Sp"]) == (mu, gamma, Sp)]
                    e = np.array([r.get(q, np.nan) for r in rr], float)
                    ax[j].loglog(Ns, e, "-", color=cmap(k / max(1, len(Sps) - 1)), alpha=0.45, lw=0.9)
                    allv.append(e)
        allv = np.array(allv)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = np.nanmedian(allv, axis=0)
        ax[j].loglog(Ns, m, "k-o", lw=2, label="median over cases")
        ax[j].loglog(Ns, m[0] * (Ns / Ns[0]) ** -2, "k--", lw=1, label="N⁻² guide")
        ax[j].set_xlabel("N (segments)"); ax[j].set_ylabel(lab)
        ax[j].grid(True, which="both", alpha=0.3)
    for k, Sp in enumerate(Sps):
        ax[2].plot([], [], color=cmap(k / max(1, len(Sps) - 1)), label=f"Sp = {Sp:g}")
    ax[2].legend(fontsize=7)
    fig.suptitle(f"Small-amplitude actuation vs linear theory, all (μ, γ, Sp), A = {cfg['s1_amp']:g}")
    fig.tight_layout()
    figs["errors"] = "s1_errors.png"
    fig.savefig(os.path.join(out_dir, figs["errors"]), dpi=110); plt.close(fig)
    # relaxation
    fig, ax = plt.subplots(figsize=(6, 4.3))
    Nr = np.array(cfg["s1_relax_Ns"], float)
    i = 0
    for mu in cfg["s1_mus"]:
        for gamma in cfg["s1_gammas"]:
            for n in cfg["s1_modes"]:
                rr = [r for r in relax_rows if (r["mu"], r["gamma"], r["mode"]) == (mu, gamma, n)]
                e = np.array([r.get("err_rate", np.nan) for r in rr], float)
                ax.loglog(Nr, e, "-o" if n == 1 else "--s", ms=3, color=f"C{i % 10}",
                          label=f"μ={mu:g} γ={gamma:g} n={n}")
            i += 1
    ax.loglog(Nr, 1e-2 * (Nr / Nr[0]) ** -2, "k:", label="N⁻²")
    ax.set_xlabel("N (segments)"); ax.set_ylabel("|rate_nl / λₙ⁴ − 1|")
    ax.set_title("Relaxation decay rates vs linear theory")
    ax.grid(True, which="both", alpha=0.3); ax.legend(fontsize=5.5, ncol=2)
    fig.tight_layout()
    figs["relaxation"] = "s1_relaxation.png"
    fig.savefig(os.path.join(out_dir, figs["relaxation"]), dpi=110); plt.close(fig)
    return figs


# ---------------------------------------------------------------------------
# 2. where linear theory holds
# ---------------------------------------------------------------------------
def _tip_linear_amplitude(lin, s_last):
    return float(np.asarray(lin.amplitude_profile(np.array([s_last])), float)[0])


def _crossing(amps, dev, level):
    """Smallest amplitude where |dev| reaches ``level`` (log-linear interpolation in A)."""
    amps, dev = np.asarray(amps, float), np.abs(np.asarray(dev, float))
    for i in range(len(amps)):
        if np.isfinite(dev[i]) and dev[i] >= level:
            if i == 0:
                return float(amps[0]), "below range"
            a0, a1, d0, d1 = amps[i - 1], amps[i], dev[i - 1], dev[i]
            if not np.isfinite(d0) or d0 <= 0:
                return float(a1), "exact"
            f = (np.log(level) - np.log(d0)) / (np.log(d1) - np.log(d0))
            return float(np.exp(np.log(a0) + f * (np.log(a1) - np.log(a0)))), "interpolated"
    return None, "not reached"


def _s2_case(mu, gamma, Sp, A, N, ups1, tip1):
    from counterbend.nonlinear import BundleParameters
    p = BundleParameters(mu=mu, gamma=gamma, Sp=Sp)
    res, info = periodic_beat(p, A, N, 1e-9, method=S12_METHOD, tol=1e-7 * A, maxiter=80)
    return dict(upsilon_nl=res.upsilon_x, tip_nl=float(res.harmonic_amplitude[-1]),
                ratio_ups=res.upsilon_x / (ups1 * A * A),
                ratio_tip=float(res.harmonic_amplitude[-1]) / (tip1 * A),
                converged=info["converged"], residual=info["residual"],
                map_evaluations=info["map_evaluations"], method=info["method"])


def section_amplitude(cfg, out_dir):
    from counterbend.linear import actuation
    from counterbend.nonlinear import BundleParameters
    rows = []
    for (mu, gamma, Sp) in cfg["s2_cases"]:
        lin1 = actuation(Sp, mu, gamma, 1.0)
        ups1 = float(lin1.propulsive_force())
        for N in cfg["s2_Ns"]:
            from counterbend.nonlinear.grid import segment_grid
            h = segment_grid(N, "auto", mu)          # the default grid of the runs
            s_last = (N - 0.5) / N if h is None else float(1.0 - h[-1] / 2)
            tip1 = _tip_linear_amplitude(lin1, s_last)
            for A in cfg["s2_amps"]:
                row = dict(mu=mu, gamma=gamma, Sp=Sp, N=N, A=float(A), upsilon_lin=ups1 * A * A,
                           tip_lin=tip1 * A)
                status, val, _ = run_isolated(_s2_case, (mu, gamma, Sp, float(A), N, ups1, tip1),
                                              cfg["case_timeout"])
                if not _failed(row, status, val, f"s2 mu={mu} gamma={gamma} A={A} N={N}"):
                    row.update(val, failed=False)
                rows.append(row)
        log(f"  s2 case mu={mu} gamma={gamma} Sp={Sp} done")
    # normalised ratios: divide by the smallest-amplitude ratio at the same N
    # (removes the discretisation error, leaves the nonlinearity)
    cases = []
    for (mu, gamma, Sp) in cfg["s2_cases"]:
        for N in cfg["s2_Ns"]:
            rr = [r for r in rows if (r["mu"], r["gamma"], r["Sp"], r["N"]) == (mu, gamma, Sp, N)]
            base = rr[0]
            for r in rr:
                if not r["failed"] and not base["failed"]:
                    r["ratio_ups_norm"] = r["ratio_ups"] / base["ratio_ups"]
                    r["ratio_tip_norm"] = r["ratio_tip"] / base["ratio_tip"]
            amps = [r["A"] for r in rr]
            c = dict(mu=mu, gamma=gamma, Sp=Sp, N=N,
                     failed=[dict(A=r["A"], reason=r["reason"]) for r in rr if r["failed"]],
                     unconverged=[r["A"] for r in rr if not r["failed"] and not r["converged"]])
            for q in ("ups", "tip"):
                dev = [r.get(f"ratio_{q}_norm", np.nan) - 1 for r in rr]
                for lvl in (0.01, 0.1):
                    a, how = _crossing(amps, dev, lvl)
                    c[f"A_{q}_{int(lvl*100)}pct"] = a
                    c[f"A_{q}_{int(lvl*100)}pct_how"] = how
                last = rr[-1]
                c[f"ratio_{q}_at_Amax"] = last.get(f"ratio_{q}", math.nan)
            c["A_max"] = amps[-1]
            cases.append(c)
    write_csv(os.path.join(out_dir, "amplitude_sweep.csv"), rows)
    fig = _plot_s2(cfg, rows, out_dir)
    md = ["## 2. Where linear theory holds\n",
          "Periodic states (shooting from the linear solution, rtol = 1e-9) for base amplitudes "
          f"A = {cfg['s2_amps'][0]:g} … {cfg['s2_amps'][-1]:g} rad. Ratios nonlinear/linear of Υx and "
          "of the tip's first-harmonic amplitude (last segment, linear theory at the same s). "
          "The departure amplitudes use the ratio normalised by its value at the smallest A at "
          "the same N (so that the discretisation error, ~1e-3 here, does not count as "
          "nonlinearity); 'A(1 %)' is the smallest A with |ratio − 1| ≥ 1 % (log-interpolated).\n",
          f"![amplitude]({fig})\n"]
    trows = []
    for c in cases:
        trows.append([fmt(c["mu"], "g"), fmt(c["gamma"], "g"), fmt(c["Sp"], "g"), c["N"],
                      fmt(c["A_ups_1pct"], ".3f"), fmt(c["A_ups_10pct"], ".3f"),
                      fmt(c["A_tip_1pct"], ".3f"), fmt(c["A_tip_10pct"], ".3f"),
                      fmt(c["ratio_ups_at_Amax"], ".3f"), fmt(c["ratio_tip_at_Amax"], ".3f"),
                      ("; ".join(f"A={f['A']:g}: {f['reason']}" for f in c["failed"]) or "")
                      + (f" unconverged at A={c['unconverged']}" if c["unconverged"] else "")])
    md.append(md_table(["μ", "γ", "Sp", "N", "Υx: A(1 %)", "Υx: A(10 %)", "tip: A(1 %)",
                        "tip: A(10 %)", f"Υx ratio at A={cfg['s2_amps'][-1]:g}",
                        f"tip ratio at A={cfg['s2_amps'][-1]:g}", "failures"], trows))
    md.append("")
    summary = dict(cases=_jsonable(cases), amplitudes=list(map(float, cfg["s2_amps"])))
    return summary, rows, "\n".join(md)


def _plot_s2(cfg, rows, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.4))
    i = 0
    for (mu, gamma, Sp) in cfg["s2_cases"]:
        for N in cfg["s2_Ns"]:
            rr = [r for r in rows if (r["mu"], r["gamma"], r["Sp"], r["N"]) == (mu, gamma, Sp, N)
                  and not r["failed"]]
            if not rr:
                continue
            A = np.array([r["A"] for r in rr])
            ls = "-" if N == max(cfg["s2_Ns"]) else ":"
            lab = f"μ={mu:g} γ={gamma:g} Sp={Sp:g} N={N}"
            ax[0].semilogx(A, [r["upsilon_nl"] / r["A"] ** 2 for r in rr], f"C{i}o" + ls, ms=3, label=lab)
            ax[0].axhline(rr[0]["upsilon_lin"] / rr[0]["A"] ** 2, color=f"C{i}", lw=0.8, ls="--")
            ax[1].semilogx(A, [r.get("ratio_ups_norm", np.nan) for r in rr], f"C{i}o" + ls, ms=3, label=lab)
            ax[2].semilogx(A, [r.get("ratio_tip_norm", np.nan) for r in rr], f"C{i}o" + ls, ms=3, label=lab)
        i += 1
    ax[0].set_ylabel("Υx / A²  (dashed: linear theory)")
    ax[1].set_ylabel("Υx nonlinear / linear (normalised at smallest A)")
    ax[2].set_ylabel("tip amplitude nonlinear / linear (normalised)")
    for a in ax[1:]:
        for y, st in ((0.99, ":"), (1.01, ":"), (0.9, "--"), (1.1, "--")):
            a.axhline(y, color="grey", lw=0.8, ls=st)
    ax[1].text(0.012, 1.012, "±1 %", fontsize=7, color="grey")
    ax[1].text(0.012, 1.102, "±10 %", fontsize=7, color="grey")
    for a in ax:
        a.set_xlabel("base amplitude A [rad]"); a.grid(True, which="both", alpha=0.3)
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    name = "s2_amplitude.png"
    fig.savefig(os.path.join(out_dir, name), dpi=110); plt.close(fig)
    return name


# ---------------------------------------------------------------------------
# 3. work-precision
# ---------------------------------------------------------------------------
S_GRID = np.arange(1, 21) / 20.0     # common points s = k/20 for theta(s, t)
WP_FRAMES = 33                       # frames over the beat (t = 0 .. 2 pi)


def _theta_on_grid(res):
    """theta at S_GRID for every frame: linear interpolation of the midpoint values,
    with theta(0, t) = base angle (so the interpolation is O(h^2) everywhere;
    theta_s(1) = 0 makes the constant extension past the last midpoint O(h^2) too)."""
    s = np.concatenate([[0.0], res.s])
    A = res.scene.amplitude
    out = np.empty((res.t.size, S_GRID.size))
    for i, t in enumerate(res.t):
        out[i] = np.interp(S_GRID, s, np.concatenate([[A * math.cos(t)], res.theta[i]]))
    return out


def _s3_point(N, rtol, solver, repeats, R1, F1):
    from counterbend.nonlinear import BundleParameters
    p = BundleParameters(**PAPER)
    A = PAPER_A
    res, info = periodic_beat(p, A, N, rtol, method=solver, n_frames=WP_FRAMES, repeats=repeats)
    err_u = abs(res.upsilon_x - R1) / abs(R1)
    err_t = float(np.max(np.abs(_theta_on_grid(res) - F1))) / A
    return dict(wall_s=info["wall_s_per_beat"], wall_s_periodic=info["wall_s_periodic"],
                error=max(err_u, err_t), error_upsilon=err_u, error_theta=err_t,
                steps=info["steps"], nfev=info["nfev"], njev=info["njev"], nlu=info["nlu"],
                map_evaluations=info["map_evaluations"], converged=info["converged"])


def section_work_precision(cfg, out_dir):
    from counterbend.nonlinear import BundleParameters
    p = BundleParameters(**PAPER)
    A = PAPER_A
    # reference: CompiledBDF at N_f, N_f/2, N_f/4, Richardson (order 2)
    Nf, rr = cfg["s3_ref_N"], cfg["s3_ref_rtol"]
    ref_runs, ref_fail = {}, None
    for N in (Nf // 4, Nf // 2, Nf):
        for rt in (rr, rr * 10, rr * 100):
            try:
                res, info = periodic_beat(p, A, N, rt, method="CompiledBDF", n_frames=WP_FRAMES,
                                          tol=max(rt, 1e-9) * A)
                ref_runs[N] = dict(ups=res.upsilon_x, field=_theta_on_grid(res), rtol=rt,
                                   wall_s=info["wall_s_per_beat"], converged=info["converged"])
                break
            except Exception as exc:
                ref_fail = f"N={N} rtol={rt}: {_reason(exc)}"
                log(f"  s3 reference failed {ref_fail}")
    log("  s3 reference done")
    if not all(N in ref_runs for N in (Nf // 4, Nf // 2, Nf)):
        raise RuntimeError(f"reference runs failed ({ref_fail})")
    a, b, c = ref_runs[Nf // 4], ref_runs[Nf // 2], ref_runs[Nf]
    R1 = c["ups"] + (c["ups"] - b["ups"]) / 3
    R0 = b["ups"] + (b["ups"] - a["ups"]) / 3
    F1 = c["field"] + (c["field"] - b["field"]) / 3
    F0 = b["field"] + (b["field"] - a["field"]) / 3
    ref = dict(N=Nf, rtol=c["rtol"], solver="CompiledBDF", upsilon_x=R1,
               upsilon_x_finest=c["ups"],
               upsilon_err_estimate=abs(R1 - R0) / abs(R1),
               upsilon_err_finest=abs(c["ups"] - R1) / abs(R1),
               theta_err_estimate=float(np.max(np.abs(F1 - F0))) / A,
               theta_err_finest=float(np.max(np.abs(c["field"] - F1))) / A,
               richardson_order_upsilon=float(np.log2(abs(b["ups"] - a["ups"]) / abs(c["ups"] - b["ups"])))
               if c["ups"] != b["ups"] else math.nan,
               Ns=[Nf // 4, Nf // 2, Nf])
    points = []
    for solver in SOLVERS:
        for rtol in cfg["s3_rtols"]:
            for N in cfg["s3_Ns"]:
                if N > cfg["s3_max_N"].get(solver, 0):
                    continue
                pt = dict(N=N, rtol=rtol, solver=solver)
                status, val, _ = run_isolated(_s3_point, (N, rtol, solver, cfg["s3_repeats"], R1, F1),
                                              cfg["case_timeout"])
                if not _failed(pt, status, val, f"s3 {solver} rtol={rtol} N={N}"):
                    pt.update(val, failed=False)
                points.append(pt)
        log(f"  s3 {solver} done")
    write_csv(os.path.join(out_dir, "work_precision.csv"), points)
    recs = {}
    ok = [q for q in points if not q["failed"]]
    for target in (1e-2, 1e-3, 1e-4):
        key = f"{target:g}"
        good = [q for q in ok if q["error"] <= target]
        floor = max(ref["upsilon_err_estimate"], ref["theta_err_estimate"])
        trust = floor < 0.3 * target
        if good:
            best = min(good, key=lambda q: q["wall_s"])
            recs[key] = dict(N=best["N"], rtol=best["rtol"], solver=best["solver"],
                             wall_s=best["wall_s"], error=best["error"],
                             error_upsilon=best["error_upsilon"], error_theta=best["error_theta"],
                             reference_resolves_target=trust)
        else:
            recs[key] = dict(N=None, reason="no tested setting reached it",
                             best_error=min((q["error"] for q in ok), default=None),
                             reference_resolves_target=trust)
    fig = _plot_s3(cfg, points, ref, out_dir)
    md = ["## 3. Work–precision\n",
          f"Paper case μ = {PAPER['mu']:g}, γ = {PAPER['gamma']:g}, Sp = {PAPER['Sp']:g}, "
          f"A = {A}. For every (solver, rtol, N): the periodic state by shooting at that "
          "setting (residual ≤ 3·rtol·A, atol = rtol·A), then one beat from it, timed (median of "
          f"{cfg['s3_repeats']} repeats, wall time of the integration only). Errors against the "
          f"reference: `err Υ` = |Υx − Υx,ref|/|Υx,ref|, `err θ` = max over a beat "
          f"({WP_FRAMES} frames) and s = k/20 of |θ − θ_ref|/A; `error` = the larger of the two.\n",
          f"**Reference:** CompiledBDF, N = {ref['Ns']}, rtol = {ref['rtol']:g}, Richardson-"
          f"extrapolated (order 2; observed order of the three {fmt(ref['richardson_order_upsilon'], '.2f')}): "
          f"Υx,ref = {ref['upsilon_x']:.10f}; its error estimate (difference of the two Richardson "
          f"values) {fmt(ref['upsilon_err_estimate'])} (Υx), {fmt(ref['theta_err_estimate'])} (θ); "
          f"the finest raw run differs from it by {fmt(ref['upsilon_err_finest'])} (Υx), "
          f"{fmt(ref['theta_err_finest'])} (θ).\n",
          f"![work-precision]({fig})\n", "**Which setting for which accuracy** (cheapest tested "
          "setting with both errors below the target; wall per beat):\n"]
    rrows = []
    for key, r in recs.items():
        if r.get("N"):
            rrows.append([f"{float(key)*100:g} %", r["solver"], r["N"], fmt(r["rtol"], "g"),
                          fmt(r["wall_s"], ".3g"), fmt(r["error_upsilon"]), fmt(r["error_theta"]),
                          "yes" if r["reference_resolves_target"] else "NO"])
        else:
            rrows.append([f"{float(key)*100:g} %", "–", "–", "–", "–", r["reason"], "",
                          "yes" if r["reference_resolves_target"] else "NO"])
    md.append(md_table(["target", "solver", "N", "rtol", "wall s/beat", "err Υ", "err θ",
                        "reference good enough"], rrows))
    md.append("\nAll points (failures included):\n")
    prow = []
    for q in points:
        if q["failed"]:
            prow.append([q["solver"], q["N"], fmt(q["rtol"], "g"), "FAILED", "", "", "", q["reason"]])
        else:
            prow.append([q["solver"], q["N"], fmt(q["rtol"], "g"), fmt(q["wall_s"], ".3g"),
                         fmt(q["wall_s_periodic"], ".3g"), fmt(q["error_upsilon"]),
                         fmt(q["error_theta"]), q["steps"]])
    md.append(md_table(["solver", "N", "rtol", "wall s/beat", "wall s periodic solve", "err Υ",
                        "err θ", "steps / failure"], prow))
    md.append("")
    summary = dict(case=dict(PAPER, A=A), reference=ref, recommendation=recs,
                   points=[dict(N=q["N"], rtol=q["rtol"], solver=q["solver"],
                                wall_s=q.get("wall_s"), error=q.get("error"),
                                error_upsilon=q.get("error_upsilon"),
                                error_theta=q.get("error_theta"),
                                **({"failed": True, "reason": q["reason"]} if q["failed"] else {}))
                           for q in points])
    return summary, dict(points=points, reference=ref), "\n".join(md)


def _plot_s3(cfg, points, ref, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    fig, ax = plt.subplots(1, 2, figsize=(13, 5))
    markers = ["o", "s", "^", "v", "D", "P", "X", "*"]
    rtols = list(cfg["s3_rtols"])
    for j, (q, lab) in enumerate((("error_upsilon", "relative error of Υx"),
                                  ("error_theta", "max |θ − θ_ref| / A over a beat"))):
        for si, solver in enumerate(SOLVERS):
            for ri, rtol in enumerate(rtols):
                pts = sorted([x for x in points if x["solver"] == solver and x["rtol"] == rtol
                              and not x["failed"]], key=lambda x: x["N"])
                if not pts:
                    continue
                ax[j].loglog([x["wall_s"] for x in pts], [max(x[q], 1e-16) for x in pts],
                             "-", color=f"C{si}", marker=markers[ri % len(markers)], ms=5,
                             lw=0.8, alpha=0.85)
                if ri == len(rtols) - 1 or rtol == rtols[0]:
                    x = pts[-1]
                    ax[j].annotate(f"N={x['N']}", (x["wall_s"], max(x[q], 1e-16)), fontsize=6,
                                   color=f"C{si}", xytext=(3, 0), textcoords="offset points")
        for y in (1e-2, 1e-3, 1e-4):
            ax[j].axhline(y, color="grey", ls=":", lw=0.8)
        est = ref["upsilon_err_estimate"] if q == "error_upsilon" else ref["theta_err_estimate"]
        if est > 0:
            ax[j].axhline(est, color="red", ls="--", lw=0.8)
        ax[j].set_xlabel("wall time per beat [s]"); ax[j].set_ylabel(lab)
        ax[j].grid(True, which="both", alpha=0.3)
    handles = [Line2D([], [], color=f"C{i}", lw=2, label=s) for i, s in enumerate(SOLVERS)]
    handles += [Line2D([], [], color="k", marker=markers[i % len(markers)], ls="none",
                       label=f"rtol {r:g}") for i, r in enumerate(rtols)]
    handles += [Line2D([], [], color="red", ls="--", label="reference error estimate"),
                Line2D([], [], color="grey", ls=":", label="1 %, 0.1 %, 0.01 %")]
    ax[1].legend(handles=handles, fontsize=7, loc="best")
    fig.suptitle(f"Work–precision, μ={PAPER['mu']:g} γ={PAPER['gamma']:g} Sp={PAPER['Sp']:g} "
                 f"A={PAPER_A} (lines: N sweep at fixed solver and rtol)")
    fig.tight_layout()
    name = "s3_work_precision.png"
    fig.savefig(os.path.join(out_dir, name), dpi=110); plt.close(fig)
    return name


# ---------------------------------------------------------------------------
# 4. stiff and extreme cases (each run in a child process with a time limit)
# ---------------------------------------------------------------------------
def _child(conn, fn, args):
    try:
        warnings.simplefilter("ignore", RuntimeWarning)
        conn.send(("ok", fn(*args)))
    except BaseException as exc:  # report everything, including SimulationFailed
        conn.send(("error", _reason(exc) + "\n" + traceback.format_exc(limit=3)))
    finally:
        conn.close()


def _failed(row, status, val, label):
    """Record a failed case in ``row`` (with the first line of its reason) and log it."""
    if status == "ok":
        return False
    row.update(failed=True, reason=val.splitlines()[0])
    log(f"  {label} failed: {row['reason']}")
    return True


def run_isolated(fn, args, timeout):
    """fn(*args) in a forked child; ('ok', value) | ('error', reason) | ('timeout', reason)."""
    ctx = multiprocessing.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, fn, args), daemon=True)
    t0 = time.perf_counter()
    proc.start()
    child.close()
    try:
        if parent.poll(timeout):
            status, value = parent.recv()
        else:
            status, value = "timeout", f"did not finish within the {timeout:g} s limit"
    except EOFError:
        status, value = "error", f"child process died (exit code {proc.exitcode})"
    finally:
        if proc.is_alive():
            proc.terminate()
        proc.join(5)
        if proc.is_alive():
            proc.kill()
            proc.join()
    return status, value, time.perf_counter() - t0


def _actuated_case(mu, gamma, Sp, A, N, rtol, method="auto"):
    from counterbend.nonlinear import BundleParameters
    p = BundleParameters(mu=mu, gamma=gamma, Sp=Sp)
    res, info = periodic_beat(p, A, N, rtol, method=method, n_frames=129,
                              observables=("energies", "fluid"), maxiter=80)
    E = res.energy
    return dict(N=N, value=float(res.upsilon_x), quantity="Υx", wall_s=info["wall_s_per_beat"],
                wall_s_periodic=info["wall_s_periodic"], steps=info["steps"], nfev=info["nfev"],
                method=info["method"], converged=info["converged"], residual=info["residual"],
                tip_amplitude=float(res.harmonic_amplitude[-1]),
                energy=dict(kind="periodic", max=float(E.max()), min=float(E.min()),
                            period_mismatch=float(abs(E[-1] - E[0]) / max(E.max(), 1e-300)),
                            finite=bool(np.all(np.isfinite(E)))))


def _long_case(mu, gamma, Sp, A, N, periods):
    from counterbend.nonlinear import Actuation, BundleParameters, find_periodic, simulate
    p = BundleParameters(mu=mu, gamma=gamma, Sp=Sp)
    per_beat = 16
    res = simulate(p, Actuation(amplitude=A, periods=periods, start="rest"), N=N, rtol=1e-8,
                   atol=1e-8 * A, n_frames=int(periods) * per_beat + 1, observables=("energies", "fluid"))
    E = res.energy
    Eb = E[::per_beat]                     # energy at t = 2 pi k
    ref, info = find_periodic(p, Actuation(amplitude=A, periods=1, start="linear"), N=N,
                              rtol=1e-8, atol=1e-8 * A, tol=1e-7 * A, n_frames=2)
    return dict(N=N, value=float(res.upsilon_x), quantity="Υx (last beat)", wall_s=res.stats.wall_s,
                steps=res.stats.steps, nfev=res.stats.nfev, method=res.stats.method,
                periods=periods, wall_s_per_beat=res.stats.wall_s / periods,
                upsilon_periodic_state=float(ref.upsilon_x),
                rel_diff_vs_periodic_state=float(abs(res.upsilon_x / ref.upsilon_x - 1)),
                periodicity=float(res.periodicity),
                energy=dict(kind="periodic", max=float(E.max()), min=float(E.min()),
                            beat_to_beat_last=float(abs(Eb[-1] - Eb[-2]) / max(E.max(), 1e-300)),
                            beat_to_beat_10=float(abs(Eb[min(10, len(Eb) - 1)] - Eb[min(9, len(Eb) - 2)]) / max(E.max(), 1e-300)),
                            finite=bool(np.all(np.isfinite(E))),
                            drift_last_half=float((Eb[-1] - Eb[len(Eb) // 2]) / max(E.max(), 1e-300))))


def _probe_case(mu, gamma, F, angle_deg, N):
    from counterbend.nonlinear import BundleParameters, simulate
    from counterbend.nonlinear.scenes.probe import Probe
    f = (F * math.cos(math.radians(angle_deg)), F * math.sin(math.radians(angle_deg)))
    res = simulate(BundleParameters(mu=mu, gamma=gamma), Probe(force=f, position=1.0, duration=5.0),
                   N=N, rtol=1e-8, atol=1e-10, n_frames=201, observables=("energies", "positions"))
    so = res.scene_output
    # Lyapunov function U - F . r_tip must not increase
    V = res.energy - (res.positions[:, -1, 0] * f[0] + res.positions[:, -1, 1] * f[1])
    dV = np.diff(V)
    scale = max(float(np.ptp(V)), 1e-300)
    tip = np.asarray(so["tip_position"], float)
    return dict(N=N, value=float(tip[0]), value2=float(tip[1]), quantity="tip x (y beside)",
                wall_s=res.stats.wall_s, steps=res.stats.steps, nfev=res.stats.nfev,
                method=res.stats.method, status=res.status, converged=bool(so["converged"]),
                tip_angle=float(so["equilibrium_theta"][-1]),
                folded=bool(abs(so["equilibrium_theta"][-1]) > math.pi / 2),
                equilibrium_residual=float(so["equilibrium_residual"]),
                energy=dict(kind="Lyapunov U - F.r_tip (must not increase)",
                            max_increase=float(max(dV.max(), 0.0) / scale),
                            monotone=bool(dV.max() <= 1e-9 * scale), start=float(V[0]),
                            end=float(V[-1])))


def _lsoda_case(N):
    """Found by this suite: LSODA does not return on the second beat of the shooting at
    mu = 1000, gamma = 0.5, Sp = 1, N = 20, A = 1e-3, rtol = 1e-10, atol = 1e-13."""
    from counterbend.nonlinear import Actuation, BundleParameters, simulate
    from counterbend.nonlinear.simulation import period_map
    p = BundleParameters(mu=1000.0, gamma=0.5, Sp=1.0)
    sc = Actuation(amplitude=1e-3, periods=1, start="linear")
    x1 = period_map(p, sc, N, sc.initial_state(p, N), 1e-10, 1e-13, "LSODA")
    res = simulate(p, Actuation(amplitude=1e-3, periods=1), N=N, rtol=1e-10, atol=1e-13,
                   n_frames=65, method="LSODA", initial=x1, observables=("energies", "fluid"))
    E = res.energy
    return dict(N=N, value=float(res.upsilon_x), quantity="Υx", wall_s=res.stats.wall_s,
                steps=res.stats.steps, nfev=res.stats.nfev, method=res.stats.method,
                energy=dict(kind="periodic", max=float(E.max()), min=float(E.min()),
                            period_mismatch=float(abs(E[-1] - E[0]) / max(E.max(), 1e-300)),
                            finite=bool(np.all(np.isfinite(E)))))


def section_extreme(cfg, out_dir):
    try:
        from counterbend.nonlinear.scenes.probe import Probe  # noqa: F401
        probe_ok, probe_why = True, ""
    except Exception as exc:
        probe_ok, probe_why = False, _reason(exc)
    A = PAPER_A
    cases = [
        dict(name="mu = 1e4 (cross-link length L/100, base boundary layer)",
             key="mu1e4", fn=_actuated_case, Ns=cfg["s4_blayer_Ns"],
             args=lambda N: (1e4, 0.0, 4.0, A, N, 1e-8)),
        dict(name="Sp = 30 (penetration length L/30)", key="Sp30", fn=_actuated_case,
             Ns=cfg["s4_sp30_Ns"], args=lambda N: (100.0, 0.0, 30.0, A, N, 1e-8)),
        dict(name="A = 1.2 rad, gamma = 0 (mu = 100, Sp = 4)", key="A1.2_gamma0", fn=_actuated_case,
             Ns=cfg["s4_bigA_Ns"], args=lambda N: (100.0, 0.0, 4.0, 1.2, N, 1e-8)),
        dict(name="A = 1.2 rad, gamma = 1 (mu = 100, Sp = 4)", key="A1.2_gamma1", fn=_actuated_case,
             Ns=cfg["s4_bigA_Ns"], args=lambda N: (100.0, 1.0, 4.0, 1.2, N, 1e-8)),
    ]
    if cfg["s4_N1000"]:
        cases.append(dict(name="N = 1000 (paper case, rtol 1e-7, auto = CompiledBDF)", key="N1000",
                          fn=_actuated_case, Ns=(250, 500, 1000),
                          args=lambda N: (100.0, 0.0, 4.0, A, N, 1e-7)))
    P = cfg["s4_long_periods"]
    cases.append(dict(name=f"long run: {P} beats from rest (paper case, N = {cfg['s4_long_N']})",
                      key="long_run", fn=_long_case, Ns=(cfg["s4_long_N"],),
                      args=lambda N: (100.0, 0.0, 4.0, A, N, P)))
    cases.append(dict(name=f"long run: {P} beats from rest, A = 1.2, gamma = 1 (N = {cfg['s4_long_N']})",
                      key="long_run_A1.2", fn=_long_case, Ns=(cfg["s4_long_N"],),
                      args=lambda N: (100.0, 1.0, 4.0, 1.2, N, P)))
    if cfg["name"] != "smoke":
        cases.append(dict(name="LSODA, mu = 1000, gamma = 0.5, Sp = 1, A = 1e-3, rtol 1e-10, atol 1e-13: "
                           "second beat from the linear solution (LSODA on purpose: it crawls; 'auto' is CompiledBDF)",
                          key="lsoda_mu1000", fn=_lsoda_case, Ns=(20,), args=lambda N: (N,),
                          timeout=20.0))
    probes = [("probe |F| = 50 at 135°, mu = 0 (folds: tip turns past 90°)", "probe_mu0_F50", 0.0, 0.0, 50.0),
              ("probe |F| = 1000 at 135°, mu = 100, gamma = 0", "probe_mu100_F1000", 100.0, 0.0, 1000.0),
              ("probe |F| = 5000 at 135°, mu = 100, gamma = 1", "probe_mu100g1_F5000", 100.0, 1.0, 5000.0)]
    for name, key, mu, gamma, F in probes:
        if probe_ok:
            cases.append(dict(name=name, key=key, fn=_probe_case, Ns=cfg["s4_probe_Ns"],
                              args=(lambda mu=mu, gamma=gamma, F=F: (lambda N: (mu, gamma, F, 135.0, N)))()))
        else:
            cases.append(dict(name=name, key=key, fn=None, Ns=(), unavailable=probe_why))
    results = []
    for c in cases:
        out = dict(name=c["name"], key=c["key"], runs=[])
        if c.get("unavailable") is not None:
            out.update(finished=False, available=False,
                       reason=f"not available: Probe scene not importable ({c['unavailable']})")
            results.append(out)
            continue
        for N in c["Ns"]:
            status, value, wall = run_isolated(c["fn"], c["args"](N),
                                               min(cfg["s4_timeout"], c.get("timeout", math.inf)))
            if status == "ok":
                value["finished"] = True
                value["process_wall_s"] = wall
                out["runs"].append(value)
            else:
                out["runs"].append(dict(N=N, finished=False, reason=value.splitlines()[0],
                                        detail=value, process_wall_s=wall))
                log(f"  s4 {c['key']} N={N}: {status}: {value.splitlines()[0]}")
        ok = [r for r in out["runs"] if r["finished"]]
        out["finished"] = len(ok) == len(out["runs"]) and bool(ok)
        out["available"] = True
        if not out["finished"]:
            out["reason"] = "; ".join(f"N={r['N']}: {r['reason']}" for r in out["runs"] if not r["finished"])
        if ok:
            big = ok[-1]
            out.update(wall_s=big["wall_s"], steps=big["steps"], N=big["N"], method=big.get("method"),
                       value=big["value"], quantity=big["quantity"], energy=big["energy"])
            vals = [r["value"] for r in ok]
            Ns = [r["N"] for r in ok]
            if len(ok) >= 2:
                d = [abs(vals[i + 1] - vals[i]) for i in range(len(vals) - 1)]
                out["successive_rel_diff"] = [x / max(abs(vals[-1]), 1e-300) for x in d]
                if len(d) >= 2 and d[-1] > 0 and d[-2] > 0:
                    out["observed_order"] = float(np.log(d[-2] / d[-1]) / np.log(Ns[-1] / Ns[-2]))
                out["converges"] = bool(out["successive_rel_diff"][-1] < 1e-2 and
                                        (len(d) < 2 or d[-1] < d[-2]))
            elif c["key"].startswith("long_run"):
                out["converges"] = bool(big["rel_diff_vs_periodic_state"] < 1e-3)
        log(f"  s4 {c['key']} done (finished={out['finished']})")
        results.append(out)
    with open(os.path.join(out_dir, "extreme_cases.json"), "w") as fh:
        json.dump(_jsonable(results), fh, indent=1)
    md = ["## 4. Stiff and extreme cases\n",
          f"Each run in its own process with a {cfg['s4_timeout']:g} s limit. Actuated cases: "
          "periodic state by shooting, then one beat from it (energy over that beat: periodic "
          "mismatch |E(2π) − E(0)|/max E); the converged quantity is Υx. Long runs start from "
          "rest and are compared with the periodic state from shooting at the same N. Probe "
          "cases: lab-fixed tip force at 135° to the clamp (the bundle has to turn past 90°, "
          "i.e. fold), run to the static state; the Lyapunov function U − F·r_tip must not "
          "increase; converged quantity: tip position. 'converges': the change between the "
          "last two N is below 1 % and shrinking.\n"]
    trows = []
    for o in results:
        if not o.get("available", True):
            trows.append([o["name"], "not available", "", "", "", "", "", o["reason"]])
            continue
        runs = ", ".join(f"N={r['N']}: " + (fmt(r['value'], '.6g') if r["finished"] else "FAILED")
                         for r in o["runs"])
        en = o.get("energy") or {}
        if en.get("kind") == "periodic":
            etxt = (f"periodic, max E {fmt(en['max'], '.3g')}, "
                    + (f"beat mismatch {fmt(en.get('period_mismatch'))}" if "period_mismatch" in en
                       else f"beat-to-beat (last) {fmt(en.get('beat_to_beat_last'))}"))
        elif en:
            etxt = ("monotone" if en["monotone"] else "INCREASES") + \
                   f" (max rel. increase {fmt(en['max_increase'])})"
        else:
            etxt = ""
        extra = ""
        if o["key"].startswith("long_run") and o.get("runs") and o["runs"][0]["finished"]:
            r = o["runs"][0]
            extra = (f"vs periodic state {fmt(r['rel_diff_vs_periodic_state'])}, "
                     f"{fmt(r['wall_s_per_beat'], '.3g')} s/beat")
        elif "successive_rel_diff" in o:
            extra = "Δ " + ", ".join(fmt(x) for x in o["successive_rel_diff"])
            if "observed_order" in o:
                extra += f", order {o['observed_order']:.2f}"
        if o["key"].startswith("probe") and o.get("runs") and o["runs"][-1].get("finished"):
            extra += f"; tip angle {o['runs'][-1]['tip_angle']:.3f} rad"
        trows.append([o["name"], "yes" if o["finished"] else "**NO**",
                      fmt(o.get("wall_s"), ".3g"), o.get("steps", ""), etxt, runs,
                      ("yes" if o.get("converges") else "no") + (f" ({extra})" if extra else ""),
                      o.get("reason", "")])
    md.append(md_table(["case", "finished", "wall s (largest N)", "steps", "energy",
                        "value at each N", "converges", "failure reason"], trows))
    md.append("")
    summary = [dict(name=o["name"], key=o["key"], finished=o["finished"],
                    wall_s=o.get("wall_s"), steps=o.get("steps"), N=o.get("N"),
                    value=o.get("value"), quantity=o.get("quantity"),
                    converges=o.get("converges"), observed_order=o.get("observed_order"),
                    **({"reason": o["reason"]} if "reason" in o else {}))
               for o in results]
    return _jsonable(summary), results, "\n".join(md)


# ---------------------------------------------------------------------------
# 5. cost scaling
# ---------------------------------------------------------------------------
def section_cost(cfg, out_dir):
    from counterbend.nonlinear import BundleParameters
    p = BundleParameters(**PAPER)
    rows = []
    for method in cfg["s5_methods"]:
        for N in cfg["s5_Ns"]:
            row = dict(N=N, method_requested=method, rtol=1e-6)
            try:
                res, info = periodic_beat(p, PAPER_A, N, 1e-6, method=method,
                                          tol=1e-6 * PAPER_A, repeats=cfg["s5_repeats"])
                row.update(wall_s_per_beat=info["wall_s_per_beat"], method=info["method"],
                           steps=info["steps"], nfev=info["nfev"], nlu=info["nlu"],
                           upsilon_x=res.upsilon_x, failed=False)
            except Exception as exc:
                row.update(failed=True, reason=_reason(exc))
            rows.append(row)
        log(f"  s5 {method} done")
    fits = {}
    for method in cfg["s5_methods"]:
        r = [x for x in rows if x["method_requested"] == method and not x["failed"]]
        sel = [x for x in r if x["N"] >= 100] if len([x for x in r if x["N"] >= 100]) >= 2 else r
        if len(sel) >= 2:
            k, c = np.polyfit(np.log([x["N"] for x in sel]), np.log([x["wall_s_per_beat"] for x in sel]), 1)
            fits[method] = dict(exponent=float(k), prefactor=float(np.exp(c)),
                                N_range=[sel[0]["N"], sel[-1]["N"]],
                                methods_used=sorted({x["method"] for x in sel}))
    write_csv(os.path.join(out_dir, "cost_scaling.csv"), rows)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for i, method in enumerate(cfg["s5_methods"]):
        r = [x for x in rows if x["method_requested"] == method and not x["failed"]]
        if not r:
            continue
        Ns = np.array([x["N"] for x in r], float)
        ax.loglog(Ns, [x["wall_s_per_beat"] for x in r], f"C{i}o-", label=method)
        for x in r:
            ax.annotate(x["method"], (x["N"], x["wall_s_per_beat"]), fontsize=6, xytext=(3, -8),
                        textcoords="offset points", color=f"C{i}")
        if method in fits:
            f = fits[method]
            ax.loglog(Ns, f["prefactor"] * Ns ** f["exponent"], f"C{i}--", lw=0.8,
                      label=f"fit N^{f['exponent']:.2f} (N ≥ {f['N_range'][0]})")
    ax.set_xlabel("N (segments)"); ax.set_ylabel("wall time per beat [s]")
    ax.set_title(f"Cost per beat, paper case, rtol 1e-6 (median of {cfg['s5_repeats']})")
    ax.grid(True, which="both", alpha=0.3); ax.legend(fontsize=8)
    fig.tight_layout()
    name = "s5_cost.png"
    fig.savefig(os.path.join(out_dir, name), dpi=110); plt.close(fig)
    md = ["## 5. Cost scaling\n",
          f"Paper case, A = {PAPER_A}, rtol = 1e-6, atol = rtol·A: wall time of one beat from "
          f"the periodic state (median of {cfg['s5_repeats']}), against N; exponent from a "
          "least-squares fit of log wall against log N for N ≥ 100.\n", f"![cost]({name})\n"]
    md.append(md_table(["requested", "N", "used", "wall s/beat", "steps", "nfev", "failure"],
                       [[x["method_requested"], x["N"], x.get("method", ""),
                         fmt(x.get("wall_s_per_beat"), ".3g"), x.get("steps", ""),
                         x.get("nfev", ""), x.get("reason", "")] for x in rows]))
    md.append("\n" + "; ".join(f"**{m}: wall/beat ∝ N^{f['exponent']:.2f}** (N = {f['N_range'][0]}–"
                               f"{f['N_range'][1]})" for m, f in fits.items()) + "\n")
    summary = dict(fits=fits, points=[dict(N=x["N"], method=x.get("method"),
                                           requested=x["method_requested"],
                                           wall_s_per_beat=x.get("wall_s_per_beat"),
                                           **({"failed": True, "reason": x["reason"]} if x["failed"] else {}))
                                      for x in rows])
    summary["exponent"] = fits.get("auto", next(iter(fits.values()), {})).get("exponent") if fits else None
    return summary, rows, "\n".join(md)


# ---------------------------------------------------------------------------
# 6. error bars
# ---------------------------------------------------------------------------
def section_error_bars(cfg, out_dir):
    """error_estimate=True against converged references (validation/error_estimate.py):
    the actuation's periodic state (Upsilon_x, tip harmonic) at A = 0.4362 and the free
    swimmer's last-beat scalars (full: the actuation also against the independent
    continuum solution, validation/continuum_reference.py); the check is true / estimate
    <= RATIO_MAX for every observable and reference (a failed case fails the check too)."""
    from counterbend.validation import error_estimate as ee
    from counterbend.validation.continuum_reference import converged as continuum
    rows, broken = [], []
    N, ref_N = cfg["s6_N"], cfg["s6_ref_N"]
    for Sp, mu, g in cfg["s6_cases"]:
        try:
            cont = continuum(Sp, mu, g, ee.A_PAPER) if cfg["s6_continuum"] else None
            rows += [dict(r, scene="actuation")
                     for r in ee.compare(Sp, mu, g, ee.reference(Sp, mu, g, N=ref_N), N=N,
                                         continuum=cont)]
        except Exception as exc:
            broken.append(f"actuation Sp={Sp:g} mu={mu:g} gamma={g:g}: {_reason(exc)}")
        log(f"  s6 actuation Sp={Sp:g} mu={mu:g} gamma={g:g} done")
    for mu, g in cfg["s6_swimmer"]:
        try:
            ref = ee.swimmer_reference(mu, g, N=cfg["s6_swimmer_ref_N"])
            rows += [dict(r, scene="swimmer")
                     for r in ee.swimmer_compare(mu, g, ref, N=cfg["s6_swimmer_N"])]
        except Exception as exc:
            broken.append(f"swimmer mu={mu:g} gamma={g:g}: {_reason(exc)}")
        log(f"  s6 swimmer mu={mu:g} gamma={g:g} done")
    for r in rows:
        r["passed"] = bool(max(r["ratio"], r.get("continuum_ratio", 0.0)) <= ee.RATIO_MAX)
    failures = broken + [f"{r['scene']} {r['name']} at Sp={r['Sp']:g}, mu={r['mu']:g}, "
                         f"gamma={r['gamma']:g}: true/estimate {r['ratio']:.2f}"
                         + (f" (against the continuum {r['continuum_ratio']:.2f})"
                            if "continuum_ratio" in r else "") + f", limit {ee.RATIO_MAX:g}"
                         for r in rows if not r["passed"]]
    write_csv(os.path.join(out_dir, "error_bars.csv"), rows)
    ratios = [max(r["ratio"], r.get("continuum_ratio", 0.0)) for r in rows]
    ups = [r for r in rows if r["name"] == "upsilon_x"]
    summary = dict(N=N, ref_N=ref_N, cases=len(cfg["s6_cases"]) + len(cfg["s6_swimmer"]),
                   observables=len(rows), ratio_max=ee.RATIO_MAX,
                   worst_ratio=max(ratios) if ratios else None,
                   worst_upsilon_relative_error=max((r["relative_error"] for r in ups),
                                                    default=None),
                   worst_upsilon_relative_error_alone=max(
                       (r["raw_error"] / abs(r["reference"]) for r in ups), default=None),
                   passed=not failures and bool(rows), failures=failures)
    md = ["## 6. Error bars\n",
          f"`error_estimate=True` (levels N/4, N/2, N and N/4 at tenfold tighter tolerances, "
          f"Richardson extrapolation: `nonlinear/errorbars.py`) against converged references "
          f"(`validation/error_estimate.py`): the actuation's periodic state at A = "
          f"{ee.A_PAPER} from base N = {N} (`find_periodic`, rtol 1e-9) against the "
          f"simulator's own sequence N = {ref_N // 4}, {ref_N // 2}, {ref_N} (rtol 1e-10, "
          f"extrapolated twice)"
          + (f"; the free swimmer (shipped scene, 2 beats from the linear start) from base "
             f"N = {cfg['s6_swimmer_N']} against N = {cfg['s6_swimmer_ref_N'] // 4}, "
             f"{cfg['s6_swimmer_ref_N'] // 2}, {cfg['s6_swimmer_ref_N']}"
             if cfg["s6_swimmer"] else "")
          + ("; the actuation also against the independent continuum solution of the "
             "nonlinear model (`validation/continuum_reference.py`, space-time spectral "
             "collocation; column `vs continuum`: true / estimate against it)"
             if cfg["s6_continuum"] else "")
          + f". `true error` is that of the extrapolated value; the check: true / estimate "
          f"≤ {ee.RATIO_MAX:g} (the estimate does not underestimate by more than "
          f"{ee.RATIO_MAX:g}×).\n",
          f"**Check {'passed' if summary['passed'] else 'FAILED'}:** worst true / estimate "
          f"{fmt(summary['worst_ratio'], '.2f')} over {len(rows)} observables; worst "
          f"relative error of the extrapolated Υx {fmt(summary['worst_upsilon_relative_error'])}"
          f" (at N = {N} alone {fmt(summary['worst_upsilon_relative_error_alone'])}).\n"]
    md.append(md_table(["scene", "Sp", "μ", "γ", "observable", "extrapolated", "true error",
                        "at N alone", "estimate", "true / estimate", "vs continuum", "order",
                        "regime", "check"],
                       [[r["scene"], fmt(r["Sp"], "g"), fmt(r["mu"], "g"), fmt(r["gamma"], "g"),
                         r["name"], fmt(r["value"], ".8g"), fmt(r["true_error"]),
                         fmt(r["raw_error"]), fmt(r["estimate"]), fmt(r["ratio"], ".2f"),
                         fmt(r.get("continuum_ratio"), ".2f"), fmt(r["order"], ".2f"),
                         r["regime"], "ok" if r["passed"] else "**FAILED**"] for r in rows]))
    if failures:
        md.append("\nFailed: " + "; ".join(failures))
    md.append("")
    return summary, rows, "\n".join(md)


def section_motors(cfg, out_dir):
    """Self-organised beating (validation/motors_study.py's checks): per case the onset
    bracket, the small limit cycle's frequency at onset against omega* (0.5 %), the wave
    direction, the motor power balance over a cycle (1e-6), with s7_Ns the order in N of
    the period and amplitude; the Hopf's type from the amplitude law."""
    from counterbend.validation import motors_study as ms
    rows = []
    for mu, g in cfg["s7_cases"]:
        try:
            rows.append(ms.validate_case(mu, g, not cfg["s7_Ns"], N=cfg["s7_N"],
                                         Ns=cfg["s7_Ns"]))
        except Exception as exc:
            rows.append(dict(mu=mu, gamma=g, failures=[f"mu={mu:g} gamma={g:g}: "
                                                       f"{_reason(exc)}"]))
        log(f"  s7 mu={mu:g} gamma={g:g} done")
    failures = [f for r in rows for f in r["failures"]]
    summary = dict(cases=len(rows), N=cfg["s7_N"], passed=not failures, failures=failures,
                   hopf=sorted({r.get("hopf", "-") for r in rows}),
                   worst_omega_error=max((abs(r["omega_error"]) for r in rows
                                          if "omega_error" in r), default=None),
                   worst_power_residual=max((abs(r["power_residual"]) for r in rows
                                             if "power_residual" in r), default=None))
    write_csv(os.path.join(out_dir, "motors.csv"),
              [{k: v for k, v in r.items() if not isinstance(v, list)} for r in rows])
    md = ["## 7. Self-organised beating (dynein motors)\n",
          f"The held bundle with motors (`beating` scene, default motor groups) against "
          f"`counterbend.linear.hopf`: the linearisation at rest decays at 0.98 μ_a* and grows "
          f"at 1.02 μ_a*; `find_limit_cycle` at 1.02–1.06 μ_a* (N = {cfg['s7_N']}), the "
          f"frequency extrapolated to the onset against ω* (limit {100 * ms.OMEGA_TOLERANCE:g} "
          f"%), the direction, the motor power balance over a cycle (limit "
          f"{ms.POWER_TOLERANCE:g})"
          + (f", the order in N ({', '.join(map(str, cfg['s7_Ns']))})" if cfg["s7_Ns"] else "")
          + "; the Hopf's type (`classify_hopf`). Full study: `validation/motors_study.py`.\n",
          f"**Check {'passed' if summary['passed'] else 'FAILED'}.**\n"]
    md.append(md_table(["μ", "γ", "μ_a*", "max Re 0.98 / 1.02", "ω at onset vs ω*",
                        "direction", "power balance", "order (T, A)", "Hopf"],
                       [[fmt(r["mu"], "g"), fmt(r["gamma"], "g"), fmt(r.get("onset"), ".6g"),
                         f"{fmt(r.get('decay_098'), '.3g')} / {fmt(r.get('growth_102'), '.3g')}",
                         fmt(100 * r["omega_error"] if "omega_error" in r else None, "+.3f")
                         + " %", f"{r.get('direction', '-')} / {r.get('direction_linear', '-')}",
                         fmt(r.get("power_residual")),
                         f"{fmt(r.get('period_order'), '.2f')}, "
                         f"{fmt(r.get('amplitude_order'), '.2f')}", r.get("hopf", "-")]
                        for r in rows]))
    if failures:
        md.append("\nFailed: " + "; ".join(failures))
    md.append("")
    return summary, rows, "\n".join(md)


# ---------------------------------------------------------------------------
# driver
# ---------------------------------------------------------------------------
def machine_info():
    import matplotlib
    return dict(machine(), matplotlib=matplotlib.__version__)


SECTIONS = (("small_amplitude", "1. small-amplitude limit", section_small_amplitude),
            ("amplitude", "2. where linear theory holds", section_amplitude),
            ("work_precision", "3. work-precision", section_work_precision),
            ("extreme", "4. stiff and extreme cases", section_extreme),
            ("cost", "5. cost scaling", section_cost),
            ("error_bars", "6. error bars", section_error_bars),
            ("motors", "7. self-organised beating", section_motors))


def run_suite(out_dir, quick=False, smoke=False, sections=None):
    """Run the validation suite, write the report into ``out_dir``; return the summary.

    quick : reduced sweeps (a few minutes on 2 cores); smoke : tiny (< 30 s, tests).
    sections : optional subset of names (small_amplitude, amplitude, work_precision,
    extreme, cost, error_bars, motors).
    """
    cfg = SMOKE if smoke else (QUICK if quick else FULL)
    os.makedirs(out_dir, exist_ok=True)
    wall0 = time.perf_counter()
    info = machine_info()
    info["mode"] = cfg["name"]
    info["command"] = " ".join([os.path.basename(sys.argv[0])] + sys.argv[1:]) if sys.argv else ""
    summary = dict(machine=info, sections={})
    raw = {}
    md_parts = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        _warm()
        for key, title, fn in SECTIONS:
            if sections is not None and key not in sections:
                continue
            log(f"section {title} ...")
            t0 = time.perf_counter()
            try:
                s, r, md = fn(cfg, out_dir)
                s = dict(s) if isinstance(s, dict) else dict(cases=s)
                s["wall_s"] = time.perf_counter() - t0
                s["failed"] = False
                summary["sections"][key] = s
                raw[key] = r
                md_parts.append(md + f"\n_Section wall time {s['wall_s']:.1f} s._\n")
            except Exception as exc:
                tb = traceback.format_exc()
                summary["sections"][key] = dict(failed=True, reason=_reason(exc),
                                                wall_s=time.perf_counter() - t0)
                md_parts.append(f"## {title}\n\n**SECTION FAILED:** `{_reason(exc)}`\n\n```\n{tb}\n```\n")
                log(f"section {title} FAILED: {exc}")
            log(f"section {title} done in {time.perf_counter() - t0:.1f} s")
    info["load_average_end"] = list(os.getloadavg())
    info["total_wall_s"] = time.perf_counter() - wall0
    summary["headlines"] = _headlines(summary)
    with open(os.path.join(out_dir, "summary.json"), "w") as fh:
        json.dump(_jsonable(summary), fh, indent=1)
    with open(os.path.join(out_dir, "raw.json"), "w") as fh:
        json.dump(_jsonable(raw), fh)
    with open(os.path.join(out_dir, "report.md"), "w") as fh:
        fh.write(_header(info, summary) + "\n" + "\n".join(md_parts))
    log(f"report written to {os.path.join(out_dir, 'report.md')} ({info['total_wall_s']:.1f} s)")
    return _jsonable(summary)


def _headlines(summary):
    h = []
    S = summary["sections"]
    s1 = S.get("small_amplitude", {})
    if s1 and not s1.get("failed"):
        h.append(f"Small amplitude (A = {s1['amplitude']:g}, N = {s1['N']}, rtol = {s1['rtol']:g}, "
                 f"{s1['cases']} actuation cases): max error A(s) {fmt(s1['max_err_A'])}, Φ(s) "
                 f"{fmt(s1['max_err_phi'])} rad, Υx {fmt(s1['max_err_upsilon'])} (median "
                 f"{fmt(s1['median_err_upsilon'])}); observed orders (median) "
                 f"{fmt(s1['median_order_A'], '.2f')} / {fmt(s1['median_order_phi'], '.2f')} / "
                 f"{fmt(s1['median_order_upsilon'], '.2f')}; relaxation rates max error "
                 f"{fmt(s1['relaxation']['max_err_rate'])} at N = {s1['relaxation']['N']}, order "
                 f"{fmt(s1['relaxation']['median_order_rate'], '.2f')}; failures: {len(s1['failures'])}.")
    s2 = S.get("amplitude", {})
    if s2 and not s2.get("failed"):
        parts = []
        for c in s2["cases"]:
            parts.append(f"μ={c['mu']:g} γ={c['gamma']:g} (N={c['N']}): Υx 1 %/10 % at A = "
                         f"{fmt(c['A_ups_1pct'], '.3f')}/{fmt(c['A_ups_10pct'], '.3f')}, tip "
                         f"{fmt(c['A_tip_1pct'], '.3f')}/{fmt(c['A_tip_10pct'], '.3f')}")
        h.append("Linear theory holds to 1 %/10 % up to: " + "; ".join(parts) + ".")
    s3 = S.get("work_precision", {})
    if s3 and not s3.get("failed"):
        parts = []
        for k, r in s3["recommendation"].items():
            parts.append(f"{float(k)*100:g} %: " + (f"{r['solver']} N={r['N']} rtol={r['rtol']:g} "
                                                  f"({fmt(r['wall_s'], '.3g')} s/beat)" if r.get("N") else r["reason"]))
        h.append("Work–precision recommendation (paper case): " + "; ".join(parts) + ".")
    s4 = S.get("extreme", {})
    if s4 and not s4.get("failed"):
        cs = s4["cases"]
        bad = [c for c in cs if not c["finished"]]
        h.append(f"Extreme cases: {len(cs) - len(bad)}/{len(cs)} finished"
                 + ("; not finished: " + "; ".join(f"{c['name']} ({c.get('reason', '')[:160]})" for c in bad)
                    if bad else "") + ".")
    s5 = S.get("cost", {})
    if s5 and not s5.get("failed") and s5.get("fits"):
        h.append("Cost per beat ∝ " + ", ".join(f"N^{f['exponent']:.2f} ({m}, N {f['N_range'][0]}–{f['N_range'][1]})"
                                               for m, f in s5["fits"].items()) + ".")
    s6 = S.get("error_bars", {})
    if s6 and not s6.get("failed"):
        h.append(f"Error bars ({s6['observables']} observables, base N = {s6['N']}): check "
                 f"{'passed' if s6['passed'] else 'FAILED'}, worst true/estimate "
                 f"{fmt(s6['worst_ratio'], '.2f')} (limit {s6['ratio_max']:g}); extrapolated Υx "
                 f"worst relative error {fmt(s6['worst_upsilon_relative_error'])}"
                 + ("" if s6["passed"] else "; " + "; ".join(s6["failures"][:3])) + ".")
    s7 = S.get("motors", {})
    if s7 and not s7.get("failed"):
        h.append(f"Self-organised beating ({s7['cases']} cases, N = {s7['N']}): check "
                 f"{'passed' if s7['passed'] else 'FAILED'}; frequency at onset within "
                 f"{fmt(100 * s7['worst_omega_error'] if s7['worst_omega_error'] is not None else None, '.3f')} "
                 f"% of ω*, power balance {fmt(s7['worst_power_residual'])}; Hopf "
                 f"{', '.join(s7['hopf'])}"
                 + ("" if s7["passed"] else "; " + "; ".join(s7["failures"][:3])) + ".")
    for k, v in S.items():
        if v.get("failed"):
            h.append(f"SECTION {k} FAILED: {v['reason']}")
    return h


def _header(info, summary):
    lines = [f"# counterbend validation report ({info['mode']})\n",
             f"- date: {info['date']}",
             f"- command: `{info['command']}`",
             f"- machine: {info['host']}, {info['cpu']}, {info['cpu_count']} cores, {info['platform']}",
             f"- load average at start / end: {', '.join(f'{x:.2f}' for x in info['load_average_start'])}"
             f" / {', '.join(f'{x:.2f}' for x in info['load_average_end'])} (shared machine: timings are medians of repeats)",
             f"- versions: counterbend {info['counterbend']} (git {str(info['git_commit'])[:12]}"
             f"{', uncommitted changes' if info['git_dirty'] else ''}), Python {info['python']}, "
             f"numpy {info['numpy']}, scipy {info['scipy']}, numba {info['numba']}, matplotlib {info['matplotlib']}",
             f"- total wall time: {info['total_wall_s']:.1f} s",
             "- every number below was produced by this run; raw numbers: `summary.json`, "
             "`raw.json`, `*.csv`, `extreme_cases.json`\n",
             "## Headlines\n"]
    lines += [f"- {h}" for h in summary["headlines"]]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="counterbend validate",
                                 description="Run the validation suite and write a report.")
    ap.add_argument("--quick", action="store_true", help="reduced sweeps (a few minutes)")
    ap.add_argument("--smoke", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", required=True, metavar="DIR", help="report directory")
    ap.add_argument("--only", nargs="+", choices=[k for k, _, _ in SECTIONS], help=argparse.SUPPRESS)
    add_write_option(ap, "validate_<mode>")
    args = ap.parse_args(argv)
    if args.write == results_path("validate_<mode>"):
        args.write = results_path("validate_quick" if args.quick else "validate")
    summary = run_suite(args.out, quick=args.quick, smoke=args.smoke, sections=args.only)
    for h in summary.get("headlines", []):
        print("-", h)
    if args.write:
        wall = {k: v.get("wall_s") for k, v in summary.get("sections", {}).items()}
        write_results(
            args.write, f"Validation suite ({'quick' if args.quick else 'full'}): headlines",
            script=__file__, argv=argv, data=summary,
            settings=f"`{'counterbend validate --quick' if args.quick else 'counterbend validate'}` "
                     f"(sections: {', '.join(k for k in wall)}); the full report with its plots "
                     f"and raw numbers is written to the --out directory, not kept here.",
            body="\n".join(f"- {h}" for h in summary.get("headlines", []))
                 + "\n\nWall time per section (s): "
                 + ", ".join(f"{k} {v:.0f}" for k, v in wall.items() if v is not None))
    print(f"report: {os.path.join(args.out, 'report.md')}")
    failed = [k for k, v in summary.get("sections", {}).items()
              if v.get("failed") or v.get("passed") is False]
    if failed:                       # a check that can fail (error bars) or a broken section
        print(f"checks failed: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
