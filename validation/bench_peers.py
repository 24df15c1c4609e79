"""Side by side with a peer: PyElastica (a Cosserat-rod code) on the actuated filament, per
beat at matched error, counterbend timed as a user calls it and by its step loop alone.

    python validation/bench_peers.py [--Sp 4] [--amplitude 0.05] [--elastica-N 100]
        [--beats 6] [--loop-beats 20] [--inertia 1e-3 1e-2] [--radius 0.01 0.02] [--dt-factor 0.75]
        [--base element centred] [--N 12 16 24 32 48 64 96] [--rtol 1e-4 1e-6] [--repeats 5]
        [--write [FILE]]

The protocol (the peers' validation benchmark): one elastic filament, length L = 1, bending
stiffness B = 1, its base pinned and turned in angle, theta(0, t) = A cos(omega t), its tip
free, in resistive-force-theory drag with zeta_perp / zeta_par = 2, at the sperm number
Sp = L (zeta_perp omega / B)^(1/4) and a small amplitude, so that the linear theory is the
reference. Time unit 1/omega (a beat lasts 2 pi), so zeta_perp = Sp^4. counterbend's bundle
at mu = 0, gamma = 0 is this filament (B the bundle's bending stiffness); the script checks
``counterbend.linear.actuation`` at mu = 0 (and its mu -> 0 limit) against the
Euler-Bernoulli cantilever solved here independently. Error measure: the complex first
harmonic of the tip element's (segment's) angle at s = 1 - h/2, over the last beat,
|theta_1 / theta_1,linear - 1| (amplitude and phase together), against the linear theory at
the same s.

PyElastica side (``import elastica``; the script exits with one line if it is missing): a
``CosseratRod`` of N elements, radius r (B = E pi r^4 / 4 = 1, so stretch and shear are
stiff: EA / B = 4 / r^2), mass per length m = inertia * zeta_perp / omega (PyElastica's
rods have inertia; ``--inertia`` is m omega / zeta_perp, whose own effect on the reference is
computed here from the cantilever with inertia and reported), PyElastica's own
``SlenderBodyTheory`` drag (-4 pi eta / ln(L/r) (I - t t^T / 2) v per element: RFT with
ratio 2; eta set to give zeta_perp), and the base angle imposed through a constraint class on
the first element's director (``--base element``: the base node fixed and element 0 turned,
PyElastica's ``OneEndFixedBC`` made time-dependent; ``centred``: element 0 centred on
s = 0, the rod running from -h/2, which puts the prescribed angle at s = 0). Time stepping:
``PositionVerlet`` at dt = dt-factor x the explicit stability limit of the stiffest wave
(stretch: h r sqrt(m/B) / 2; shear-rotation: 0.89 r^2 sqrt(m/B)). Start: the linear
solution at t = 0 (positions, velocities, angular velocities), then ``--beats`` beats; the
change of the tip harmonic over the last beat is reported as the periodicity. CPU time per
beat (time.process_time) of the stepping loop; the set-up (rod, finalize) is reported apart,
and the whole run per beat (set-up plus every beat, divided by the beats). One run per
(base, inertia, radius): the rod's inertia and thickness are PyElastica's modelling knobs
(its stiffest wave sets dt ~ h r sqrt(m) or r^2 sqrt(m); a thicker or heavier rod steps
faster and errs more), so the table shows what each costs and how far it lands.

counterbend side: ``simulate`` of ``Actuation`` at mu = 0, gamma = 0 over N and rtol;
(a) the whole call per beat as a user makes it (default recording, one call of ``--beats``
beats, from start="linear" and from rest: the call's CPU time / beats), and (b) the loop
only (``observables=()``, 2 frames, one beat from the periodic state found by
``find_periodic``). Medians of ``--repeats``, the two kinds alternating. The matched
counterbend case is the cheapest (N, rtol) whose error is at most PyElastica's; the ratios
PyElastica / counterbend per beat are given for (a) and (b).

The outside benchmark's second peer, Filament (an Octave N-link code), is not run: Octave is
not installed here.
"""
from __future__ import annotations

import argparse
import itertools
import math
import statistics
import sys
import time
import warnings

import numpy as np

try:
    import elastica as ea
except ImportError:  # pragma: no cover - the message is the behaviour
    ea = None

from counterbend.linear import actuation
from counterbend.nonlinear import Actuation, BundleParameters, find_periodic, simulate
from counterbend.validation._record import add_write_option, write_results

GAMMA_RFT = 2.0  # zeta_perp / zeta_par, as counterbend's default


# ---------------------------------------------------------------------------------------
# the reference: the Euler-Bernoulli cantilever turned at its base, solved independently


def cantilever_theta_tilde(Sp, amplitude, s, inertia=0.0):
    """Complex amplitude theta~(s) of theta = Re{theta~ e^{-it}} for the elastic filament
    B y'''' = -zeta_perp y_t - m y_tt (units L = B = omega = 1, zeta_perp = Sp^4,
    m = inertia Sp^4), base pinned with theta(0) = A, tip free (theta' = theta'' = 0).

    theta'''' = q theta, q = i Sp^4 (1 - i inertia); pinned base: theta'''(0) = 0."""
    q = 1j * Sp ** 4 * (1.0 - 1j * inertia)
    r = q ** 0.25 * np.array([1, 1j, -1, -1j])
    # rows: theta(0) = A, theta'''(0) = 0, theta'(1) = 0, theta''(1) = 0; columns e^{r_k s}
    M = np.array([np.ones(4), r ** 3, r * np.exp(r), r ** 2 * np.exp(r)])
    c = np.linalg.solve(M, np.array([amplitude, 0, 0, 0], complex))
    s = np.atleast_1d(np.asarray(s, float))
    return np.exp(np.outer(s, r)) @ c


def check_reference(Sp, amplitude, s_tip):
    """counterbend.linear at mu = 0 (and mu -> 0) against the cantilever at s_tip."""
    exact = cantilever_theta_tilde(Sp, amplitude, s_tip)[0]
    rows = []
    for mu in (0.0, 1e-6, 1e-3):
        lin = actuation(Sp, mu, 0.0, amplitude)
        rows.append(dict(mu=mu, rel_difference=abs(complex(lin.theta_tilde(np.array([s_tip]))[0])
                                                   / exact - 1.0)))
    return exact, rows


def first_harmonic(t, theta):
    """theta_1 with theta ~ Re{theta_1 e^{-it}} from samples over one beat (uniform in t)."""
    return 2.0 * np.mean(theta * np.exp(1j * t))


# ---------------------------------------------------------------------------------------
# PyElastica


def _director(theta):
    """PyElastica's director (rows d1, d2, d3) of an element at angle theta in the x-y plane:
    d3 the tangent, d1 the normal, d2 = e_z (bending is about d2)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[-s, c, 0.0], [0.0, 0.0, 1.0], [c, s, 0.0]])


if ea is not None:
    class BaseAngle(ea.ConstraintBase):
        """theta(0, t) = A cos t on element 0; the base node fixed (``centred=False``) or
        element 0's midpoint fixed at the origin (``centred=True``)."""

        def __init__(self, fixed_position, fixed_director, *, amplitude, h, centred, **kwargs):
            # PyElastica hands a constraint the constrained node's position and element's
            # director at the start; the drive replaces them at every stage
            super().__init__(**kwargs)
            self.amplitude, self.h, self.centred = amplitude, h, centred

        def constrain_values(self, system, time):
            rod = system
            th = self.amplitude * math.cos(time)
            rod.director_collection[..., 0] = _director(th)
            t = np.array([math.cos(th), math.sin(th), 0.0])
            if self.centred:
                rod.position_collection[:, 0] = -0.5 * self.h * t
                rod.position_collection[:, 1] = 0.5 * self.h * t
            else:
                rod.position_collection[:, 0] = 0.0

        def constrain_rates(self, system, time):
            rod = system
            th = self.amplitude * math.cos(time)
            thd = -self.amplitude * math.sin(time)
            rod.omega_collection[:, 0] = (0.0, thd, 0.0)
            if self.centred:
                n = np.array([-math.sin(th), math.cos(th), 0.0])
                rod.velocity_collection[:, 0] = -0.5 * self.h * thd * n
                rod.velocity_collection[:, 1] = 0.5 * self.h * thd * n
            else:
                rod.velocity_collection[:, 0] = 0.0

    class _Simulator(ea.BaseSystemCollection, ea.Constraints, ea.Forcing):
        pass


def stable_dt(h, radius, mass_per_length):
    """The explicit limit of the stiffest wave (B = 1): stretch h r sqrt(m)/2, shear against
    rotation 0.89 r^2 sqrt(m) (27/28 G A with G = E/3)."""
    return min(0.5 * h * radius, 0.89 * radius ** 2) * math.sqrt(mass_per_length)


def elastica_run(Sp, amplitude, N, beats, inertia, radius, dt_factor, base, samples=256):
    """One PyElastica run from the linear solution; the tip harmonic of each beat, the
    propulsive force of the last, CPU times."""
    c_setup = time.process_time()
    zeta = Sp ** 4
    m = inertia * zeta
    centred = base == "centred"
    h = 1.0 / (N - 0.5) if centred else 1.0 / N
    s0 = -0.5 * h if centred else 0.0
    E = 4.0 / (math.pi * radius ** 4)
    density = m / (math.pi * radius ** 2)
    eta = zeta * math.log((N * h) / radius) / (4.0 * math.pi)
    # initial state: the linear solution at t = 0 (element angles at their midpoints)
    lin = actuation(Sp, 0.0, 0.0, amplitude)
    s_mid = s0 + h * (np.arange(N) + 0.5)
    s_node = s0 + h * np.arange(N + 1)
    th = np.asarray(lin.theta(np.clip(s_mid, 0.0, 1.0), 0.0), float)
    th[0] = amplitude
    thd = np.asarray(lin.theta(np.clip(s_mid, 0.0, 1.0), math.pi / 2), float)  # theta_t at t = 0
    thd[0] = 0.0
    pos = np.zeros((3, N + 1))
    pos[0, 1:] = np.cumsum(h * np.cos(th))
    pos[1, 1:] = np.cumsum(h * np.sin(th))
    if centred:
        pos[:2] -= pos[:2, :1] + 0.5 * (pos[:2, 1:2] - pos[:2, :1])
    directors = np.stack([_director(x) for x in th], axis=-1)
    rod = ea.CosseratRod.straight_rod(N, np.zeros(3), np.array([1.0, 0, 0]),
                                      np.array([0, 1.0, 0]), N * h, radius, density,
                                      youngs_modulus=E, position=pos, directors=directors)
    # node velocities: y_t of the linear solution (x_t is second order)
    yt = np.asarray(lin.y(np.clip(s_node, 0.0, 1.0), math.pi / 2), float)
    rod.velocity_collection[1] = np.where(s_node > 0, yt, 0.0)
    rod.omega_collection[1] = thd
    sim = _Simulator()
    sim.append(rod)
    sim.constrain(rod).using(BaseAngle, constrained_position_idx=(0,),
                             constrained_director_idx=(0,), amplitude=amplitude, h=h,
                             centred=centred)
    sim.add_forcing_to(rod).using(ea.SlenderBodyTheory, dynamic_viscosity=eta)
    sim.finalize()
    stepper = ea.PositionVerlet()
    dt_limit = stable_dt(h, radius, m)
    per_beat = int(math.ceil(2 * math.pi / (dt_factor * dt_limit) / samples)) * samples
    dt = 2 * math.pi / per_beat
    every = per_beat // samples
    setup_cpu = time.process_time() - c_setup
    from elastica.interaction import slender_body_forces
    harmonics, beat_cpu, fx = [], [], []
    t = 0.0
    for beat in range(beats):
        tip = np.empty(samples)
        ts = np.empty(samples)
        fx_beat = np.empty(samples)
        c0 = time.process_time()
        for k in range(samples):
            try:
                for _ in range(every):
                    t = stepper.step(sim, t, dt)
            except ZeroDivisionError:   # a NaN length reaches SlenderBodyTheory's log
                raise FloatingPointError(f"PyElastica diverged in beat {beat + 1} "
                                         f"(dt = {dt:.3g})") from None
            tg = rod.tangents[:, -1]
            tip[k], ts[k] = math.atan2(tg[1], tg[0]), t
            f = slender_body_forces(rod.tangents, rod.velocity_collection, eta, rod.lengths,
                                    rod.radius, rod.mass)
            fx_beat[k] = f[0, 1:].sum() + (0.5 if centred else 1.0) * f[0, 0]
        beat_cpu.append(time.process_time() - c0)
        if not np.all(np.isfinite(tip)):
            raise FloatingPointError(f"PyElastica diverged in beat {beat + 1} (dt = {dt:.3g})")
        harmonics.append(first_harmonic(ts, tip))
        fx.append(float(np.mean(fx_beat)))
    # F_x(fluid on filament) = -(zeta_perp - zeta_par) (omega / 2 pi) sqrt(B / (omega zeta)) Upsilon
    upsilon = -fx[-1] / ((zeta - zeta / GAMMA_RFT) / (2 * math.pi) / Sp ** 2)
    return dict(N=N, base=base, radius=radius, inertia=inertia, dt=dt, dt_limit=dt_limit,
                steps_per_beat=per_beat, beats=beats, s_tip=float(s_mid[-1]),
                harmonics=harmonics, upsilon_x=upsilon, setup_cpu_s=setup_cpu,
                beat_cpu_s=beat_cpu, cpu_s_per_beat=statistics.median(beat_cpu))


# ---------------------------------------------------------------------------------------
# counterbend


def counterbend_error(res, Sp, amplitude, N):
    """|theta_1 / theta_1,linear - 1| of the tip segment (s = 1 - h/2) over the last beat."""
    s_tip = 1.0 - 0.5 / N
    got = res.harmonic_amplitude[-1] * np.exp(1j * res.harmonic_phase[-1])
    return float(abs(got / cantilever_theta_tilde(Sp, amplitude, s_tip)[0] - 1.0))


def counterbend_case(Sp, amplitude, N, rtol, beats, loop_beats, repeats):
    """Per beat CPU of (a) the whole default call of ``beats`` beats from start="linear" and
    from rest, (b) a call of ``loop_beats`` beats from the periodic state with observables=()
    and 2 frames (the fixed cost spread thin: the loop); the repeats alternate the three."""
    p = BundleParameters(mu=0.0, gamma=0.0, Sp=Sp)
    atol = rtol * amplitude
    rtol_p = min(rtol, 1e-7)
    per, _ = find_periodic(p, Actuation(amplitude=amplitude, periods=1, start="linear"), N=N,
                           rtol=rtol_p, atol=rtol_p * amplitude, tol=2e-6 * amplitude,
                           n_frames=2)
    x0 = per.theta[0]
    calls = {
        "linear": lambda: simulate(p, Actuation(amplitude=amplitude, periods=beats,
                                                start="linear"), N=N, rtol=rtol, atol=atol),
        "rest": lambda: simulate(p, Actuation(amplitude=amplitude, periods=beats), N=N,
                                 rtol=rtol, atol=atol),
        "loop": lambda: simulate(p, Actuation(amplitude=amplitude, periods=loop_beats), N=N,
                                 rtol=rtol, atol=atol, initial=x0, n_frames=2, observables=()),
    }
    cpu = {k: [] for k in calls}
    wall_loop, results = [], {}
    for _ in range(repeats):
        for k, call in calls.items():
            c0 = time.process_time()
            results[k] = call()
            cpu[k].append((time.process_time() - c0) / (loop_beats if k == "loop" else beats))
            if k == "loop":
                wall_loop.append(results[k].stats.wall_s / loop_beats)
    return dict(N=N, rtol=rtol, beats=beats, loop_beats=loop_beats,
                error=counterbend_error(results["loop"], Sp, amplitude, N),
                error_linear_call=counterbend_error(results["linear"], Sp, amplitude, N),
                error_rest_call=counterbend_error(results["rest"], Sp, amplitude, N),
                cpu_s_per_beat_linear=statistics.median(cpu["linear"]),
                cpu_s_per_beat_rest=statistics.median(cpu["rest"]),
                cpu_s_per_beat_loop=statistics.median(cpu["loop"]),
                loop_wall_s_per_beat=statistics.median(wall_loop),
                steps_per_beat=results["loop"].stats.steps / loop_beats,
                upsilon_x=float(results["loop"].upsilon_x), method=results["loop"].stats.method)


def elastica_summary(r, Sp, amplitude):
    """Errors of a PyElastica run against the massless linear theory (the protocol's
    reference) and against the cantilever with the rod's own inertia."""
    ref = cantilever_theta_tilde(Sp, amplitude, r["s_tip"])[0]
    ref_m = cantilever_theta_tilde(Sp, amplitude, r["s_tip"], r["inertia"])[0]
    last = r["harmonics"][-1]
    timed = r["beat_cpu_s"][1:] or r["beat_cpu_s"]   # the first beat may compile kernels
    lin = actuation(Sp, 0.0, 0.0, amplitude)
    return dict(error=float(abs(last / ref - 1.0)),
                error_vs_inertial=float(abs(last / ref_m - 1.0)),
                inertia_effect=float(abs(ref_m / ref - 1.0)),
                error_per_beat=[float(abs(x / ref - 1.0)) for x in r["harmonics"]],
                periodicity=float(abs(r["harmonics"][-1] / r["harmonics"][-2] - 1.0))
                if len(r["harmonics"]) > 1 else float("nan"),
                cpu_s_per_beat=statistics.median(timed),
                # the whole run as a user makes it: set-up plus every beat
                cpu_s_per_beat_whole=(r["setup_cpu_s"] + sum(r["beat_cpu_s"])) / len(r["beat_cpu_s"]),
                upsilon_error=float(abs(r["upsilon_x"] / lin.propulsive_force() - 1.0)))


def matched(cases, error):
    """The cheapest counterbend case (loop CPU per beat) with an error at most ``error``."""
    ok = [c for c in cases if c["error"] <= error]
    return min(ok, key=lambda c: c["cpu_s_per_beat_loop"]) if ok else None


def markdown(ref_rows, peers, cases, args):
    L = ["**The reference.** counterbend's bundle at μ = 0, γ = 0 is one elastic filament: "
         "`counterbend.linear.actuation` against the Euler–Bernoulli cantilever solved in this "
         "script (the tip segment's complex harmonic): "
         + ", ".join(f"μ = {r['mu']:g}: {r['rel_difference']:.1e}" for r in ref_rows) + ".", "",
         f"**PyElastica** (N = {args.elastica_N}, PositionVerlet; CPU per beat: the median over "
         f"beats 2–{args.beats}):", "",
         "| base | m ω/ζ⊥ | radius | dt | steps per beat | error (linear theory) | error (with the rod's inertia) "
         "| inertia's own effect | last beat's change | Υx error | CPU s per beat (loop) | whole run per beat | set-up CPU s |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in peers:
        L.append(f"| {r['base']} | {r['inertia']:g} | {r['radius']:g} | {r['dt']:.3g} | {r['steps_per_beat']} | {r['error']:.2e} | "
                 f"{r['error_vs_inertial']:.2e} | {r['inertia_effect']:.1e} | "
                 f"{r['periodicity']:.1e} | {r['upsilon_error']:.1e} | "
                 f"{r['cpu_s_per_beat']:.2f} | {r['cpu_s_per_beat_whole']:.2f} | "
                 f"{r['setup_cpu_s']:.2f} |")
    L += ["", f"**counterbend** (μ = 0, γ = 0; CPU ms per beat, medians of {args.repeats}, "
              "alternating):", "",
          f"| N | rtol | error (periodic) | steps per beat | (a) whole call, {args.beats} beats from "
          f"linear (its error) | (a) whole call, {args.beats} beats from rest (its error) | "
          f"(b) loop ({args.loop_beats} beats, observables=()) | loop wall |",
          "|---|---|---|---|---|---|---|---|"]
    for c in cases:
        L.append(f"| {c['N']} | {c['rtol']:g} | {c['error']:.2e} | {c['steps_per_beat']:.0f} | "
                 f"{1e3 * c['cpu_s_per_beat_linear']:.3g} ({c['error_linear_call']:.1e}) | "
                 f"{1e3 * c['cpu_s_per_beat_rest']:.3g} ({c['error_rest_call']:.1e}) | "
                 f"{1e3 * c['cpu_s_per_beat_loop']:.3g} | {1e3 * c['loop_wall_s_per_beat']:.3g} |")
    decay = math.exp(-2 * math.pi * 1.875104 ** 4 / args.Sp ** 4)
    L += ["", f"From rest, {args.beats} beats do not reach the periodic state (the slowest mode "
              f"decays by {decay:.2f} per beat at Sp = {args.Sp:g}): that column is the cost per "
              "beat of a start-up and its error the transient's. The matched error is the "
              "periodic one."]
    L += ["", "**At matched error** (the cheapest counterbend case with an error at most "
              "PyElastica's), PyElastica / counterbend CPU per beat: (a) PyElastica's whole run "
              "(set-up and every beat) against counterbend's whole call, (b) loop against loop:",
          "",
          "| PyElastica base, m ω/ζ⊥, radius | its error | counterbend N, rtol | its error | (a) whole call from "
          "linear | (a) whole call from rest | (b) loop |", "|---|---|---|---|---|---|---|"]
    for r in peers:
        c = r.get("matched")
        if c is None:
            L.append(f"| {r['base']}, {r['inertia']:g}, {r['radius']:g} | {r['error']:.2e} | none of the cases reaches it | | | | |")
            continue
        L.append(f"| {r['base']}, {r['inertia']:g}, {r['radius']:g} | {r['error']:.2e} | {c['N']}, {c['rtol']:g} | {c['error']:.2e} | "
                 f"{r['ratio_linear']:.0f}× | {r['ratio_rest']:.0f}× | {r['ratio_loop']:.0f}× |")
    hit = [r for r in peers if r.get("matched") is not None]
    if hit:
        L += ["", f"Over the {len(hit)} PyElastica configurations: (a) "
                  f"{min(r['ratio_linear'] for r in hit):.0f}–{max(r['ratio_linear'] for r in hit):.0f}× "
                  f"(from the linear start), (b) {min(r['ratio_loop'] for r in hit):.0f}–"
                  f"{max(r['ratio_loop'] for r in hit):.0f}×."]
        for base in dict.fromkeys(r["base"] for r in hit):
            best = min((r for r in hit if r["base"] == base), key=lambda r: r["cpu_s_per_beat"])
            L.append(f"PyElastica's cheapest run with the {base} base: m ω/ζ⊥ = {best['inertia']:g}, "
                     f"r = {best['radius']:g}, error {best['error']:.2e}, "
                     f"{best['cpu_s_per_beat']:.2f} s per beat: (a) {best['ratio_linear']:.0f}×, "
                     f"(b) {best['ratio_loop']:.0f}×.")
    L += ["", "Filament (the Octave N-link code of the outside benchmark) is not run: Octave is "
              "not installed here."]
    return "\n".join(L)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--Sp", type=float, default=4.0)
    ap.add_argument("--amplitude", type=float, default=0.05)
    ap.add_argument("--elastica-N", type=int, default=100)
    ap.add_argument("--beats", type=int, default=6)
    ap.add_argument("--inertia", type=float, nargs="+", default=[1e-3, 1e-2],
                    help="PyElastica's m omega / zeta_perp (one run per value)")
    ap.add_argument("--radius", type=float, nargs="+", default=[0.01, 0.02],
                    help="PyElastica's rod radius, L = 1 (one run per value)")
    ap.add_argument("--dt-factor", type=float, default=0.75)
    ap.add_argument("--loop-beats", type=int, default=20)
    ap.add_argument("--base", choices=("element", "centred"), nargs="+",
                    default=["element", "centred"])
    ap.add_argument("--N", type=int, nargs="+", default=[12, 16, 24, 32, 48, 64, 96],
                    help="counterbend's segment counts")
    ap.add_argument("--rtol", type=float, nargs="+", default=[1e-4, 1e-6])
    ap.add_argument("--repeats", type=int, default=5)
    add_write_option(ap, "bench_peers")
    args = ap.parse_args(argv)
    if ea is None:
        sys.exit("bench_peers.py needs PyElastica: pip install 'counterbend[peers]' (import elastica failed)")
    warnings.simplefilter("ignore", RuntimeWarning)
    s_tip = 1.0 - 0.5 / args.elastica_N
    _, ref_rows = check_reference(args.Sp, args.amplitude, s_tip)
    for r in ref_rows:
        print(f"linear.actuation(mu = {r['mu']:g}) against the cantilever: {r['rel_difference']:.2e}")
    peers = []
    for base, inertia, radius in itertools.product(args.base, args.inertia, args.radius):
        r = elastica_run(args.Sp, args.amplitude, args.elastica_N, args.beats, inertia, radius,
                         args.dt_factor, base)
        r.update(elastica_summary(r, args.Sp, args.amplitude))
        r["harmonics"] = [[x.real, x.imag] for x in r["harmonics"]]
        peers.append(r)
        print(f"PyElastica N = {r['N']} base {base}, inertia {inertia:g}, radius {radius:g}: dt {r['dt']:.3g}, {r['steps_per_beat']} steps "
              f"per beat, error {r['error']:.2e} (per beat "
              f"{' '.join(f'{e:.1e}' for e in r['error_per_beat'])}), "
              f"{r['cpu_s_per_beat']:.2f} s CPU per beat", flush=True)
    # compile / load counterbend's kernels outside the timings
    simulate(BundleParameters(Sp=args.Sp), Actuation(amplitude=args.amplitude, periods=1), N=8,
             n_frames=2, observables=())
    simulate(BundleParameters(Sp=args.Sp), Actuation(amplitude=args.amplitude, periods=1), N=8)
    cases = []
    for N in args.N:
        for rtol in args.rtol:
            c = counterbend_case(args.Sp, args.amplitude, N, rtol, args.beats, args.loop_beats,
                                 args.repeats)
            cases.append(c)
            print(f"counterbend N = {N} rtol {rtol:g}: error {c['error']:.2e}, ms per beat: whole "
                  f"call {1e3 * c['cpu_s_per_beat_linear']:.3g} (linear start), "
                  f"{1e3 * c['cpu_s_per_beat_rest']:.3g} (rest); loop "
                  f"{1e3 * c['cpu_s_per_beat_loop']:.3g}", flush=True)
    for r in peers:
        c = matched(cases, r["error"])
        r["matched"] = c
        if c is not None:
            r["ratio_linear"] = r["cpu_s_per_beat_whole"] / c["cpu_s_per_beat_linear"]
            r["ratio_rest"] = r["cpu_s_per_beat_whole"] / c["cpu_s_per_beat_rest"]
            r["ratio_loop"] = r["cpu_s_per_beat"] / c["cpu_s_per_beat_loop"]
            print(f"matched to PyElastica ({r['base']}, {r['inertia']:g}, {r['radius']:g}, error {r['error']:.2e}): counterbend N = "
                  f"{c['N']} rtol {c['rtol']:g} (error {c['error']:.2e}); PyElastica / counterbend "
                  f"per beat: whole call {r['ratio_linear']:.0f}x (linear start), "
                  f"{r['ratio_rest']:.0f}x (rest); loop {r['ratio_loop']:.0f}x")
        else:
            print(f"no counterbend case reaches PyElastica's error {r['error']:.2e} ({r['base']})")
    body = markdown(ref_rows, peers, cases, args)
    if args.write:
        write_results(
            args.write, "Side by side with PyElastica at matched error", script=__file__,
            argv=argv, body=body, data=dict(reference=ref_rows, pyelastica=peers, counterbend=cases),
            settings=f"The actuated filament: Sp = {args.Sp:g}, A = {args.amplitude:g} rad, "
                     f"zeta_perp/zeta_par = 2, base pinned and turned, tip free; reference the "
                     f"linear theory; error |theta_1/theta_1,linear - 1| of the tip element's "
                     f"first harmonic (s = 1 - h/2) over the last beat. PyElastica: CosseratRod, "
                     f"N = {args.elastica_N}, radius r in {args.radius} (EA/B = 4/r^2), "
                     f"m omega/zeta_perp in {args.inertia}, SlenderBodyTheory drag, PositionVerlet at "
                     f"{args.dt_factor:g} x the stiffest wave's explicit limit, {args.beats} beats "
                     f"from the linear solution. counterbend: simulate (method auto) over N and rtol "
                     f"(atol = rtol A): (a) the whole call of {args.beats} beats with the default "
                     f"recording (101 frames, all observables) from start='linear' and from rest, "
                     f"(b) {args.loop_beats} beats from the periodic state (find_periodic) with "
                     f"observables=() and 2 frames. CPU time (time.process_time), medians of "
                     f"{args.repeats}.")
    else:
        print(body)
    return dict(reference=ref_rows, pyelastica=peers, counterbend=cases)


if __name__ == "__main__":
    main(sys.argv[1:])
