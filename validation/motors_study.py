"""Self-organised beating (issue 21): the simulator's Hopf onset, small and large limit
cycles of the held bundle with dynein motors, against counterbend.linear.hopf.

    python validation/motors_study.py [--quick] [--write [FILE]] [-o FIGURE]

Per case (mu, gamma) (default motor groups: eta = 0.1, f* = 2, tau = c = 1e-3):

* onset bracket: the simulator's linearisation at rest (its exact Jacobian, N = 40) has
  every eigenvalue decaying at 0.98 mu_a* and one pair growing at 1.02 mu_a*;
* the small limit cycle (find_limit_cycle on the beating scene at 1.02, 1.04, 1.06 mu_a*,
  continued downwards from the largest, and at 1.01 from the 1.02 one scaled by the
  amplitude law over 150 periods): the smallest cycle's (1.01 mu_a*) frequency within
  0.5 % of omega* (it carries the O(mu_a - mu_a*) nonlinear frequency shift), the
  frequency of the 1.02-1.06 cycles extrapolated linearly to the onset within 0.1 %;
  its wave direction as hopf(...).direction;
* motor power = fluid + internal dissipation over the 1.04 mu_a* cycle (the elastic energy
  returns), relative to the motor work, <= 1e-6 (spectral quadrature of the periodic
  integrands, motor_power and internal_dissipation from the motors' frame fields);
* second order in N of the 1.06 cycle's period and amplitude (N = 20, 40, 80);
* the Hopf's type from the amplitude law (classify_hopf on A^2 against mu_a; at gamma = 1,
  whose first onset does not bend, on the basal sliding's amplitude).

The study: at 1.5 and 2 mu_a* over gamma in [0, 1] and mu in [10, 1000], the wave
direction, the frequency relative to omega*, the tip amplitude and the Floquet stability of
the large beat, and its shape (figure); the same for the motor-driven swimmer (drive =
"motors": direction, frequency, swimming speed from a simulation, its cycle being
shape-periodic only); and the bifurcation diagram (amplitude and frequency against
mu_a / mu_a* with the Floquet stability, figure ``<output>_bifurcation.png``).
"""
import argparse
import math
import os
import sys
import time

import numpy as np

from counterbend.linear import hopf
from counterbend.nonlinear import Beating, BundleParameters, MotorParameters, find_limit_cycle
from counterbend.nonlinear.simulation import build_model
from counterbend.nonlinear.sweep.bifurcation import classify_hopf
from counterbend.nonlinear.terms.motors import motor_rows
from counterbend.validation._record import add_write_option, write_results

CASES = ((10.0, 0.5), (100.0, 0.0), (100.0, 0.5), (1000.0, 0.5), (1000.0, 0.0))
QUICK_CASES = ((100.0, 0.0), (100.0, 0.5))
#: gamma = 1 (no basal spring): the first onset is the non-bending sliding mode
SLIDING_CASES = ((100.0, 1.0),)
STUDY_MU = (10.0, 100.0, 1000.0)
STUDY_GAMMA = (0.0, 0.5, 1.0)
SMALL = (1.06, 1.04, 1.02)
NS = (20, 40, 80)


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def scene(mu, gamma, ratio, onset, periods=60.0, start="perturbation"):
    return Beating(MotorParameters(ratio * onset.activity),
                   duration=periods * 2 * math.pi / onset.frequency, perturbation=0.05,
                   start=start)


def bracket(mu, gamma, onset, N=40):
    """max Re lambda of the simulator's linearisation at rest, at 0.98 and 1.02 mu_a*."""
    P = BundleParameters(mu=mu, gamma=gamma)
    out = []
    for f in (0.98, 1.02):
        sc = scene(mu, gamma, f, onset)
        model = build_model(P, sc, N)
        y = model.complete_state(np.zeros(N))
        ev = np.linalg.eigvals(model.jac(0.0, y))
        out.append(ev[np.argmax(ev.real)])
    return out


def cycles(mu, gamma, onset, N, ratios, start="perturbation"):
    """Limit cycles at ``ratios`` x mu_a*, each started from the previous one's state."""
    P = BundleParameters(mu=mu, gamma=gamma)
    out, x = [], None
    for r in ratios:
        kw = {} if x is None else dict(initial=x)
        c = find_limit_cycle(P, scene(mu, gamma, r, onset, start=start), N=N, **kw)
        out.append(c)
        if c.converged:
            x = c.states[0]
    return out


#: the smallest cycle computed (x mu_a*): its raw frequency against omega*
SMALLEST = 1.01
#: its transient (periods of the 1.02 cycle): near the onset the amplitude relaxes at
#: ~2 Re(lambda) ~ 0.1 omega* / 10^2, slowly (the scene's default 60 periods left it at 1e-7)
SMALLEST_WARMUP = 150


def smallest_cycle(mu, gamma, onset, N, above):
    """The cycle at SMALLEST x mu_a*, started from the cycle ``above`` (at 1.02) scaled
    towards rest by the amplitude law A ~ sqrt(mu_a - mu_a*), over SMALLEST_WARMUP of its
    periods."""
    rest = above.model.complete_state(np.zeros(N))
    eps_above = above.scene.motors.activity / onset.activity - 1
    x = rest + math.sqrt((SMALLEST - 1) / eps_above) * (above.states[0] - rest)
    return find_limit_cycle(BundleParameters(mu=mu, gamma=gamma),
                            scene(mu, gamma, SMALLEST, onset), N=N, initial=x,
                            warmup=SMALLEST_WARMUP, period=above.period)


def balance(c):
    """(motor work, residual) over one cycle: the integral of P_m - D - P_fluid."""
    model, t, y = c.model, c.t[:-1], c.states[:-1]
    rates = np.array([model.rhs(ti, yi) for ti, yi in zip(t, y)])
    rows = motor_rows(model, t, y, rates)
    fluid = np.array([model.power(ti, yi, ri) for ti, yi, ri in zip(t, y, rates)])
    dt = c.period / t.size                  # trapezoid = spectral for a periodic integrand
    work = float(np.sum(rows["motor_power"]) * dt)
    resid = float(np.sum(rows["motor_power"] - rows["internal_dissipation"] - fluid) * dt)
    return work, resid


def order(q):
    d1, d2 = abs(q[0] - q[1]), abs(q[1] - q[2])
    return math.log2(d1 / d2) if d2 > 0 and d1 > 0 else math.nan


#: the checks' limits (issue 21)
OMEGA_TOLERANCE = 5e-3        # the smallest cycle's (1.01 mu_a*) raw frequency
OMEGA_EXTRAPOLATED = 1e-3     # the cycles' frequency extrapolated linearly to the onset
POWER_TOLERANCE = 1e-6


def validate_case(mu, gamma, quick, N=40, Ns=NS):
    """One case's checks (module docstring); ``quick``: without the N study."""
    onset = hopf(mu, gamma)
    lo, hi = bracket(mu, gamma, onset)
    row = dict(mu=mu, gamma=gamma, N=N, onset=onset.activity, omega=onset.frequency,
               direction_linear=onset.direction, decay_098=lo.real, growth_102=hi.real,
               bracket_ok=bool(lo.real < 0 < hi.real))
    small = cycles(mu, gamma, onset, N, SMALL)
    ok = [c for c in small if c.converged]
    row["cycles_converged"] = len(ok)
    if len(ok) >= 2:
        eps = np.array([c.scene.motors.activity / onset.activity - 1 for c in ok])
        w = np.array([c.frequency for c in ok])
        fit = np.polyfit(eps, w, 1)
        row["omega_at_onset"] = float(fit[1])
        row["omega_error"] = float(fit[1] / onset.frequency - 1)
        smallest = smallest_cycle(mu, gamma, onset, N, ok[-1])
        row["status_smallest"] = smallest.status
        row["omega_error_smallest"] = (smallest.frequency / onset.frequency - 1
                                       if smallest.converged else math.nan)
        row["direction"] = int(ok[-1].direction)
        row["stability_small"] = ok[-1].stability
        h = classify_hopf([c.scene.motors.activity for c in ok], [c.amplitude for c in ok],
                          onset.activity, onset_tolerance=0.01)
        row["hopf"], row["hopf_reason"] = h.kind, h.reason
        mid = next((c for c in ok if abs(c.scene.motors.activity / onset.activity - 1.04)
                    < 1e-9), ok[0])
        work, resid = balance(mid)
        row["power_work"], row["power_residual"] = work, resid / abs(work)
    if not quick:
        conv = [cycles(mu, gamma, onset, n, (1.06,))[0] for n in Ns]
        if all(c.converged for c in conv):
            row["period_order"] = order([c.period for c in conv])
            row["amplitude_order"] = order([c.amplitude for c in conv])
            row["period_N"] = [c.period for c in conv]
            row["amplitude_N"] = [c.amplitude for c in conv]
    row["failures"] = failures(row)
    return row


def failures(row):
    """The checks a case fails (one line each)."""
    out = []
    where = f"mu={row['mu']:g} gamma={row['gamma']:g}"
    if not row["bracket_ok"]:
        out.append(f"{where}: onset bracket max Re {row['decay_098']:.3g} at 0.98, "
                   f"{row['growth_102']:.3g} at 1.02")
    if not abs(row.get("omega_error", math.inf)) <= OMEGA_EXTRAPOLATED:
        out.append(f"{where}: frequency extrapolated to the onset off omega* by "
                   f"{100 * row.get('omega_error', math.nan):.3g} %")
    if not abs(row.get("omega_error_smallest", math.inf)) <= OMEGA_TOLERANCE:
        out.append(f"{where}: frequency of the {SMALLEST:g} mu_a* cycle off omega* by "
                   f"{100 * row.get('omega_error_smallest', math.nan):.3g} % "
                   f"({row.get('status_smallest', 'not computed')})")
    if row.get("direction") != row["direction_linear"]:
        out.append(f"{where}: direction {row.get('direction')} against "
                   f"{row['direction_linear']}")
    if not abs(row.get("power_residual", math.inf)) <= POWER_TOLERANCE:
        out.append(f"{where}: power balance {row.get('power_residual', math.nan):.3g}")
    for key in ("period_order", "amplitude_order"):
        if key in row and not 1.7 <= row[key] <= 2.5:
            out.append(f"{where}: {key} {row[key]:.2f}")
    return out


def sliding_case(mu, gamma):
    """gamma = 1: the first onset is the non-bending mode (theta = 0, basal sliding)."""
    onset = hopf(mu, gamma)
    lo, hi = bracket(mu, gamma, onset)
    row = dict(mu=mu, gamma=gamma, onset=onset.activity, omega=onset.frequency,
               bending=onset.bending, direction_linear=onset.direction,
               decay_098=lo.real, growth_102=hi.real, bracket_ok=bool(lo.real < 0 < hi.real))
    ratios = (1.02, 1.04, 1.06, 1.08)
    cs = cycles(mu, gamma, onset, 40, ratios, start="critical_mode")
    c = cs[1]
    row.update(cycle_converged=c.converged, direction=c.direction, tip_amplitude=c.amplitude,
               sliding_amplitude=c.section_amplitude, frequency_ratio=c.frequency / onset.frequency,
               stability=c.stability)
    # its amplitude law on the basal sliding (the tip does not move)
    h = classify_hopf([r * onset.activity for r in ratios],
                      [d.section_amplitude if d.converged else math.nan for d in cs],
                      onset.activity)
    row["hopf"], row["hopf_reason"] = h.kind, h.reason
    return row


def which_cycle(c, branch):
    """The large beat's cycle against the continued branch's row at the same activity."""
    if branch is None or not c.converged:
        return "found from the transient (80 periods)" if c.converged else "-"
    if branch["branch"].startswith("off") or not math.isfinite(branch["frequency"]):
        return "found from the transient; the continued branch has no row here"
    w = c.frequency / hopf(c.params.mu, c.params.gamma).frequency
    if abs(w / branch["frequency"] - 1) < 1e-3:
        return "the continued branch's"
    return (f"found from the transient, unverified (the continued branch: omega/omega* "
            f"{branch['frequency']:.4f}, {branch['stability']})")


def study(quick, diag=None):
    """The large beats at 1.5 and 2 mu_a* (bending onset), each from the scene's 80-period
    transient; where the bifurcation diagram continued the branch, compared with it."""
    diag = diag or {}
    rows, shapes = [], {}
    mus = (10.0, 1000.0) if quick else STUDY_MU
    gammas = (0.0, 1.0) if quick else STUDY_GAMMA
    for mu in mus:
        for gamma in gammas:
            onset = hopf(mu, gamma, bending_only=True)
            for ratio in (1.5, 2.0):
                t0 = time.process_time()
                P = BundleParameters(mu=mu, gamma=gamma)
                sc = Beating(MotorParameters(ratio * onset.activity),
                             duration=80 * 2 * math.pi / onset.frequency, perturbation=0.05)
                try:
                    c = find_limit_cycle(P, sc, N=40)
                except Exception as exc:
                    rows.append(dict(mu=mu, gamma=gamma, ratio=ratio, status=str(exc)))
                    continue
                on = next((p for p in diag.get((mu, gamma), ())
                           if abs(p["ratio"] - ratio) < 1e-9), None)
                rows.append(dict(mu=mu, gamma=gamma, ratio=ratio, status=c.status,
                                 cycle=which_cycle(c, on), travelling=c.travelling,
                                 direction=c.direction, direction_linear=onset.direction,
                                 frequency_ratio=c.frequency / onset.frequency,
                                 amplitude=c.amplitude, stability=c.stability,
                                 margin=c.stability_margin, cpu_s=time.process_time() - t0))
                if c.converged and ratio == 2.0:
                    shapes[(mu, gamma)] = c
                log(f"study mu={mu:g} gamma={gamma:g} x{ratio}: {c.status}, dir {c.direction}, "
                    f"A = {c.amplitude:.3g}, {c.stability}")
    return rows, shapes


#: a swimmer whose late bend stays below this (rad) does not beat
NO_BEAT = 1e-6


def swim_study(quick):
    """The motor-driven swimmer (drive = "motors", head 0.1 L of aspect 2) at 1.5 x the
    held bundle's bending onset, 30 beats of the held omega* from a seeded perturbation
    (time unit 1/omega with Sp^4 = omega* T): the wave direction along the flagellum, its
    frequency, the swimming speed (the scene's analysis over the last half)."""
    from counterbend.nonlinear import Swimmer, simulate
    rows = []
    mus = (10.0, 1000.0) if quick else STUDY_MU
    gammas = (0.0, 1.0) if quick else STUDY_GAMMA
    for mu in mus:
        for gamma in gammas:
            onset = hopf(mu, gamma, bending_only=True)
            Sp = onset.frequency ** 0.25
            try:
                r = simulate(BundleParameters(mu=mu, gamma=gamma, Sp=Sp),
                             Swimmer(drive="motors", motors=MotorParameters(
                                 1.5 * onset.activity), start="perturbation",
                                 perturbation=0.05, periods=30), N=40, n_frames=301)
            except Exception as exc:
                rows.append(dict(mu=mu, gamma=gamma, status=str(exc)))
                continue
            so = r.scene_output
            late = float(np.max(np.abs(r.theta[r.t >= r.t[-1] / 2]
                                       - r.theta[r.t >= r.t[-1] / 2][:, :1])))
            beats = late >= NO_BEAT              # below: no beat, its phases are round-off's
            rows.append(dict(mu=mu, gamma=gamma, status="complete" if beats else
                             f"complete: no beat (late bend {late:.2g} rad < {NO_BEAT:g})",
                             direction=int(so.get("direction", 0)) if beats else "-",
                             travelling=float(so.get("travelling", math.nan)) if beats
                             else math.nan,
                             phase_change=float(so.get("phase_change", math.nan)) if beats
                             else math.nan,
                             direction_held=onset.direction,
                             frequency_ratio=float(so.get("beat_frequency", math.nan)),
                             speed=float(so.get("swimming_speed", math.nan)),
                             beats=int(so.get("beats", 0)), bend=late))
            log(f"swimmer mu={mu:g} gamma={gamma:g}: dir {rows[-1]['direction']}, "
                f"U {rows[-1]['speed']:.3g}, bend {late:.3g}")
    return rows


#: the bifurcation diagram's cases and activities (x mu_a*)
DIAGRAM_CASES = ((100.0, 0.0), (100.0, 0.5), (1000.0, 0.5))
DIAGRAM_RATIOS = tuple(np.round(np.concatenate([np.linspace(1.01, 1.1, 6),
                                                np.linspace(1.2, 2.0, 9)]), 4))


#: periods of the previous cycle each continuation step integrates before its Newton
#: (short: an unstable cycle's start must stay near the branch)
CONTINUATION_WARMUP = 6
#: a step whose frequency moves more than this (relative; the legitimate change per 0.1 mu_a*
#: step is <= 5 %, 12 % per --quick step) left the branch
BRANCH_JUMP = 0.15


def floquet_type(c):
    """The leading multiplier's kind: a complex pair (Neimark-Sacker: a torus), real > 1
    (fold / symmetry breaking) or real < -1 (period doubling)."""
    if c.multipliers.size == 0:
        return "-"
    m = c.multipliers[0]
    if abs(m.imag) > max(1e-6, float(c.multiplier_errors[0])):
        return f"complex pair |m| = {abs(m):.4f}, arg {abs(np.angle(m)):.3f}"
    return f"real {m.real:+.4f}"


def diagram(quick):
    """Amplitude and frequency of the cycle against mu_a / mu_a*, continued upwards by
    natural-parameter continuation: each search starts on the previous row's converged
    cycle (its state, CONTINUATION_WARMUP of its periods); a row whose search fails, or
    whose frequency jumps by more than BRANCH_JUMP, is marked off the branch and the next
    row continues from the last one on it.  With the Floquet stability, the leading
    multiplier and where (and how) the branch loses stability."""
    out, losses, ends = {}, {}, {}
    ratios = DIAGRAM_RATIOS[::3] if quick else DIAGRAM_RATIOS
    for mu, gamma in (DIAGRAM_CASES[:1] if quick else DIAGRAM_CASES):
        onset = hopf(mu, gamma)
        P = BundleParameters(mu=mu, gamma=gamma)
        pts, prev = [], None
        for r in ratios:
            sc = scene(mu, gamma, r, onset)
            kw = {} if prev is None else dict(initial=prev.states[0],
                                              warmup=CONTINUATION_WARMUP, period=prev.period)
            try:
                c = find_limit_cycle(P, sc, N=40, **kw)
            except Exception as exc:             # the short transient found no oscillation
                pts.append(dict(ratio=float(r), amplitude=math.nan, frequency=math.nan,
                                stability="undetermined", leading="-",
                                branch=f"off the branch ({str(exc)[:60]})"))
                continue
            w = c.frequency / onset.frequency
            if not c.converged:
                branch = "off the branch (Newton did not converge)"
            elif prev is not None and abs(c.frequency / prev.frequency - 1) > BRANCH_JUMP:
                branch = ("off the branch (frequency jump): another cycle, found from the "
                          "transient, unverified")
            else:
                branch = "continued" if prev is not None else "from the transient (first)"
            pts.append(dict(ratio=c.scene.motors.activity / onset.activity,
                            amplitude=c.amplitude if c.converged else math.nan,
                            frequency=w if c.converged else math.nan, stability=c.stability,
                            leading=floquet_type(c), branch=branch,
                            leading_modulus=float(abs(c.multipliers[0]))
                            if c.multipliers.size else math.nan))
            if branch.startswith(("continued", "from the transient")):
                prev = c
        on = [p for p in pts if not p["branch"].startswith("off")]
        for a, b in zip(on[:-1], on[1:]):
            if a["stability"] == "stable" and b["stability"] == "unstable":
                losses[(mu, gamma)] = (a["ratio"], b["ratio"], b["leading"])
                break
        if on and on[-1] is not pts[-1]:
            after = pts[pts.index(on[-1]) + 1]
            ends[(mu, gamma)] = (on[-1]["ratio"], on[-1]["leading"], after["branch"])
        out[(mu, gamma)] = pts
        log(f"diagram mu={mu:g} gamma={gamma:g}: " + ", ".join(
            f"{p['ratio']:.2f} {p['stability'][0]}{'' if p['branch'][0] != 'o' else '*'}"
            for p in pts))
    return out, losses, ends


def diagram_figure(path, diag):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8, 3.2))
    marks = {"stable": "o", "unstable": "x", "undetermined": "^"}
    for i, ((mu, gamma), pts) in enumerate(sorted(diag.items())):
        col = f"C{i}"
        r = np.array([p["ratio"] for p in pts])
        A = np.array([p["amplitude"] for p in pts])
        w = np.array([p["frequency"] for p in pts])
        on = np.array([not p["branch"].startswith("off") for p in pts])
        a1.plot(r[on], A[on] ** 2, "-", color=col, lw=0.8, label=f"mu={mu:g}, gamma={gamma:g}")
        a2.plot(r[on], w[on], "-", color=col, lw=0.8)
        a1.plot(r[~on], A[~on] ** 2, "s", color="0.6", ms=4, mfc="none")
        a2.plot(r[~on], w[~on], "s", color="0.6", ms=4, mfc="none")
        for st, m in marks.items():
            sel = np.array([p["stability"] == st for p in pts]) & on
            a1.plot(r[sel], A[sel] ** 2, m, color=col, ms=4, mfc="none" if st != "stable"
                    else col)
            a2.plot(r[sel], w[sel], m, color=col, ms=4, mfc="none" if st != "stable" else col)
    a1.set_xlabel("mu_a / mu_a*")
    a1.set_ylabel("A^2 (tip angle first harmonic, rad^2)")
    a2.set_xlabel("mu_a / mu_a*")
    a2.set_ylabel("omega / omega*")
    a1.legend(fontsize=7)
    a1.set_title("o stable, x unstable (Floquet) on the continued branch; grey: off it",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"written {path}")


def figure(path, shapes, rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    mus = sorted({r["mu"] for r in rows})
    gammas = sorted({r["gamma"] for r in rows})
    fig, axes = plt.subplots(len(mus), len(gammas), figsize=(3.0 * len(gammas),
                                                             1.9 * len(mus)), squeeze=False)
    for i, mu in enumerate(mus):
        for j, gamma in enumerate(gammas):
            axes[i][j].set_axis_off()
    for key in sorted(shapes):
        ax = axes[mus.index(key[0])][gammas.index(key[1])]
        ax.set_axis_on()
        c = shapes[key]
        th = c.theta
        h = 1.0 / c.N
        for j in range(0, th.shape[0] - 1, max(1, (th.shape[0] - 1) // 12)):
            x = np.concatenate([[0], np.cumsum(h * np.cos(th[j]))])
            y = np.concatenate([[0], np.cumsum(h * np.sin(th[j]))])
            ax.plot(x, y, color=plt.cm.viridis(j / th.shape[0]), lw=1)
        r = next(r for r in rows if (r["mu"], r["gamma"]) == key and r["ratio"] == 2.0)
        arrow = {1: "base to tip", -1: "tip to base", 0: "none"}[c.direction]
        ax.set_title(f"mu={key[0]:g}, gamma={key[1]:g}\n{arrow}, {r['stability']}", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlim(-0.05, 1.05)
        ax.set_ylim(-0.25, 0.25)
        ax.tick_params(labelsize=6)
    fig.suptitle("Beat shapes over one limit cycle at 2 mu_a* (held bundle, dynein motors)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"written {path}")


def md(x, spec=".3g"):
    if isinstance(x, (float, np.floating)):
        return format(x, spec) if math.isfinite(x) else "-"
    return str(x)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="two cases, no N study, a small study")
    ap.add_argument("-o", "--output", default=None, help="the beat-shape figure (PNG)")
    add_write_option(ap, "motors_study")
    args = ap.parse_args(argv)
    t0 = time.process_time()
    cases = QUICK_CASES if args.quick else CASES
    rows = []
    for mu, gamma in cases:
        log(f"case mu={mu:g} gamma={gamma:g}")
        rows.append(validate_case(mu, gamma, args.quick))
    sliding = [sliding_case(mu, g) for mu, g in SLIDING_CASES]
    diag, losses, ends = diagram(args.quick)
    srows, shapes = study(args.quick, diag)
    swim = swim_study(args.quick)
    head = ("| mu | gamma | mu_a* | omega* | max Re at 0.98 / 1.02 | omega of the smallest "
            "cycle (1.01 mu_a*) vs omega* (pass: within 0.5 %) | omega of the 1.02-1.06 "
            "cycles extrapolated to onset vs omega* (pass: within 0.1 %) "
            "| direction (sim / linear) | P_m - D - P_f over a cycle (rel.) | order in N "
            "(period, amplitude) | Hopf |\n|" + "---|" * 11)
    lines = [head]
    for r in rows:
        lines.append(f"| {r['mu']:g} | {r['gamma']:g} | {r['onset']:.6g} | {r['omega']:.6g} "
                     f"| {r['decay_098']:.3g} / {r['growth_102']:.3g} "
                     f"| {md(100 * r.get('omega_error_smallest', math.nan), '+.3f')} % "
                     f"| {md(100 * r.get('omega_error', math.nan), '+.3f')} % "
                     f"| {r.get('direction', '-')} / {r['direction_linear']} "
                     f"| {md(r.get('power_residual', math.nan), '.2e')} "
                     f"| {md(r.get('period_order', math.nan), '.2f')}, "
                     f"{md(r.get('amplitude_order', math.nan), '.2f')} | {r.get('hopf', '-')} |")
    slines = ["| mu | gamma | mu_a* (full) | bending | max Re at 0.98 / 1.02 | cycle | tip "
              "amplitude | basal sliding amplitude | omega/omega* | stability | Hopf (basal "
              "sliding's amplitude law) |", "|" + "---|" * 11]
    for r in sliding:
        slines.append(f"| {r['mu']:g} | {r['gamma']:g} | {r['onset']:.6g} | {r['bending']} "
                      f"| {r['decay_098']:.3g} / {r['growth_102']:.3g} | "
                      f"{r['cycle_converged']} | {r['tip_amplitude']:.2e} | "
                      f"{r['sliding_amplitude']:.3g} | {r['frequency_ratio']:.4f} | "
                      f"{r['stability']} | {r['hopf']} |")
    tl = ["| mu | gamma | mu_a / mu_a* (bending) | direction (sim / linear) | travelling "
          "index | omega / omega* | tip amplitude (rad) | Floquet | status | cycle |",
          "|" + "---|" * 10]
    for r in srows:
        tl.append(f"| {r['mu']:g} | {r['gamma']:g} | {r['ratio']:g} | "
                  f"{r.get('direction', '-')} / {r.get('direction_linear', '-')} | "
                  f"{md(r.get('travelling', math.nan), '.2f')} | "
                  f"{md(r.get('frequency_ratio', math.nan), '.4f')} | "
                  f"{md(r.get('amplitude', math.nan))} | {r.get('stability', '-')} | "
                  f"{r['status']} | {r.get('cycle', '-')} |")
    wl = ["| mu | gamma | direction (swimmer / held linear) | travelling index | net phase "
          "base to tip (rad) | omega / omega*_held | swimming speed (L omega*) | beats "
          "analysed | max bend late (rad) | status |", "|" + "---|" * 10]
    for r in swim:
        wl.append(f"| {r['mu']:g} | {r['gamma']:g} | {r.get('direction', '-')} / "
                  f"{r.get('direction_held', '-')} | {md(r.get('travelling', math.nan), '.2f')} "
                  f"| {md(r.get('phase_change', math.nan), '+.2f')} "
                  f"| {md(r.get('frequency_ratio', math.nan), '.4f')}"
                  f" | {md(r.get('speed', math.nan), '.3g')} | {r.get('beats', '-')} | "
                  f"{md(r.get('bend', math.nan))} | {r['status'][:80]} |")
    dl = ["| mu | gamma | mu_a / mu_a* | amplitude (rad) | omega / omega* | Floquet | leading "
          "multiplier | cycle |", "|" + "---|" * 8]
    for (mu, gamma), pts in sorted(diag.items()):
        for p in pts:
            dl.append(f"| {mu:g} | {gamma:g} | {p['ratio']:.3f} | {md(p['amplitude'])} | "
                      f"{md(p['frequency'], '.4f')} | {p['stability']} | {p['leading']} | "
                      f"{p['branch']} |")
    loss_text = "\n".join(
        f"* mu = {k[0]:g}, gamma = {k[1]:g}: the continued branch loses stability between "
        f"{a:.3f} and {b:.3f} mu_a*, leading multiplier {lead}"
        + (" (a complex pair leaves the unit circle: a Neimark-Sacker, torus, bifurcation; "
           "the non-periodic beat beyond it is not simulated here)"
           if lead.startswith("complex") else "")
        for k, (a, b, lead) in sorted(losses.items())) or \
        "* no continued branch loses stability over the rows"
    loss_text += "".join(
        f"\n* mu = {k[0]:g}, gamma = {k[1]:g}: the continuation stops at {r:.3f} mu_a* "
        f"(leading multiplier there {lead}); the next row is {nxt} and the later rows "
        f"are off the branch too" for k, (r, lead, nxt) in sorted(ends.items()))
    reasons = "\n".join(f"* mu = {r['mu']:g}, gamma = {r['gamma']:g}: {r.get('hopf', '-')}: "
                        f"{r.get('hopf_reason', '-')}" for r in rows)
    body = ("## Onset, small cycle, energy, convergence (N = 40; N study 20/40/80)\n\n"
            + "\n".join(lines) + "\n\n### The Hopf's type (classify_hopf)\n\n" + reasons
            + "\n\n## gamma = 1: the non-bending onset\n\n" + "\n".join(slines)
            + "\n\n## Large-amplitude beats (N = 40)\n\n" + "\n".join(tl)
            + "\n\n## Bifurcation diagram (find_limit_cycle continued upwards, N = 40)\n\n"
            + "\n".join(dl) + "\n\n" + loss_text
            + "\n\n## The motor-driven swimmer (1.5 x the held bending onset, N = 40)\n\n"
            + "\n".join(wl)
            + "\n\nThe direction is the sign of -int Im(conj(h) h') ds of the shape's first "
            "harmonic h(s); the travelling index |int Im(conj(h) h') ds| / int |h| |h'| ds "
            "(1 a travelling wave, 0 a standing one) is its weight: a direction of index "
            "well below 1 is the sign of a nearly cancelling integral (a nearly standing "
            "wave), and only says which way its net base-to-tip phase (the column; < 0: "
            "base to tip) runs. A swimming speed > 0 is head first. "
            f"A swimmer whose late bend stays below {NO_BEAT:g} rad does not beat: its "
            "direction is not given (it would be round-off's)."
            + f"\n\nCPU time: {time.process_time() - t0:.0f} s.")
    print(body)
    if args.output:
        figure(args.output, shapes, srows)
        root, ext = os.path.splitext(args.output)
        diagram_figure(f"{root}_bifurcation{ext or '.png'}", diag)
    if args.write:
        write_results(args.write, "Self-organised beating: onset, limit cycles, large beats",
                      body, script="validation/motors_study.py", argv=argv,
                      settings=("Beating scene, default motor groups (eta 0.1, f* 2, tau = c = "
                                "1e-3), find_limit_cycle at its default tolerances "
                                "(rtol 1e-9, atol 1e-11, tol 1e-7)."
                                + (" --quick." if args.quick else "")),
                      data=dict(cases=rows, sliding=sliding, study=srows, swimmer=swim,
                                diagram={f"{k[0]:g},{k[1]:g}": v for k, v in diag.items()}))
    bad = [f for r in rows for f in r["failures"]]
    for f in bad:
        print("FAILED:", f)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
