"""``counterbend linear ...``: tables (or JSON) from the linear theory."""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import (PAPER_AMPLITUDE, NoOnsetError, actuation, extremum_sign_map, force_extrema, force_zeros,
               hopf, motor_spectrum, propulsive_force, relaxation_eigenvalues, relaxation_mode,
               relaxation_rates, relaxation_time, swimming)

__all__ = ["add_parser", "run"]

PAPER_DEFAULT = dict(Sp=4.0, mu=100.0, gamma=0.0, amplitude=PAPER_AMPLITUDE)


#: at most this many arclength points (--points) or values (start:stop:count) in a table
POINTS_MAX = 100_001
#: at most this many relaxation modes (-n)
MODES_MAX = 100                 # n = 50 takes ~10 s, 200 ~90 s


def _floats(text):
    """``1,2,4`` or ``0:5:11`` (start:stop:count, inclusive) → list of floats."""
    try:
        if ":" in text:
            a, b, n = text.split(":")
            if not (1 <= int(n) <= POINTS_MAX and np.isfinite(float(a)) and np.isfinite(float(b))):
                raise ValueError
            return list(np.linspace(float(a), float(b), int(n)))
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a comma list like 1,2,4 or finite start:stop:count with count in [1, {POINTS_MAX}], got {text!r}") from None


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """The ``counterbend linear`` subcommand and its own subcommands, on ``sub``."""
    p = sub.add_parser("linear", help="linear theory (Coy & Gadelha 2017): tables or JSON",
                       description="Linear theory of the cross-linked bundle. Without a "
                                   "subcommand prints a summary of the paper's default case.")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    lsub = p.add_subparsers(dest="linear_command")

    a = lsub.add_parser("actuation", help="periodic waveform: A(s), Phi(s), v_p(s), sliding amplitude")
    a.add_argument("--Sp", type=float, default=PAPER_DEFAULT["Sp"],
                   help="sperm number Sp = L (zeta_perp omega / E)^(1/4) (default %(default)g)")
    a.add_argument("--mu", type=float, default=PAPER_DEFAULT["mu"],
                   help="sliding resistance mu = a^2 L^2 k / E (default %(default)g)")
    a.add_argument("--gamma", type=float, default=PAPER_DEFAULT["gamma"],
                   help="basal compliance gamma = kL/(kL + kappa_e), in [0, 1] (default %(default)g)")
    a.add_argument("--amplitude", type=float, default=PAPER_AMPLITUDE,
                   help="base-angle amplitude A, rad (Upsilon_x scales as A^2) (default %(default)g)")
    a.add_argument("--points", type=int, default=11, help="number of arclength points (default 11)")
    a.add_argument("--json", action="store_true", default=argparse.SUPPRESS,
                   help="print JSON instead of a table")

    f = lsub.add_parser("force", help="propulsive force Upsilon_x(Sp), extrema and zeros")
    f.add_argument("--Sp", type=_floats, default=_floats("0.5:10:20"),
                   help="Sp values: comma list or start:stop:count (default 0.5:10:20)")
    f.add_argument("--mu", type=float, default=PAPER_DEFAULT["mu"],
                   help="sliding resistance mu = a^2 L^2 k / E (default %(default)g)")
    f.add_argument("--gamma", type=float, default=PAPER_DEFAULT["gamma"],
                   help="basal compliance gamma = kL/(kL + kappa_e), in [0, 1] (default %(default)g)")
    f.add_argument("--amplitude", type=float, default=PAPER_AMPLITUDE,
                   help="base-angle amplitude A, rad (Upsilon_x scales as A^2) (default %(default)g)")
    f.add_argument("--map", action="store_true",
                   help="instead: sign map of the extremum over mu in [0,100], gamma in [0,1] (Fig. 5)")
    f.add_argument("--json", action="store_true", default=argparse.SUPPRESS,
                   help="print JSON instead of a table")

    r = lsub.add_parser("relaxation", help="relaxation eigenvalues, modes, tau_1(L)")
    r.add_argument("--mu", type=float, default=PAPER_DEFAULT["mu"],
                   help="sliding resistance mu = a^2 L^2 k / E (default %(default)g)")
    r.add_argument("--gamma", type=float, default=PAPER_DEFAULT["gamma"],
                   help="basal compliance gamma = kL/(kL + kappa_e), in [0, 1] (default %(default)g)")
    r.add_argument("-n", type=int, default=3, help="number of modes (default 3)")
    r.add_argument("--L", type=_floats, default=_floats("1,3,10,30,100"),
                   help="lengths L/L0 for tau_1 (mu0 = --mu), default 1,3,10,30,100")
    r.add_argument("--sliding-friction", type=float, default=0.0, metavar="XI",
                   help="Kelvin-Voigt cross-links F = mu Delta + xi dDelta/dt, xi in units of the time "
                        "zeta_perp L^4/E (default 0: elastic); tau_1(L) is for elastic links only")
    r.add_argument("--json", action="store_true", default=argparse.SUPPRESS,
                   help="print JSON instead of a table")

    w = lsub.add_parser("swimmer", help="free swimmer with a head, driven by active sliding: U, efficiency",
                        description="Small-amplitude free swimmer: f_a = amplitude sin(wavenumber s - t) "
                                    "(see linear/PHYSICS.md, section 10).")
    w.add_argument("--Sp", type=float, default=PAPER_DEFAULT["Sp"], help="sperm number (default %(default)g)")
    w.add_argument("--mu", type=float, default=PAPER_DEFAULT["mu"], help="sliding resistance (default %(default)g)")
    w.add_argument("--gamma", type=float, default=PAPER_DEFAULT["gamma"],
                   help="basal compliance in [0, 1] (default %(default)g)")
    w.add_argument("--amplitude", type=float, default=1.0,
                   help="active force amplitude, units E/(a L^2); U scales as its square (default %(default)g)")
    w.add_argument("--wavenumber", type=float, default=2 * np.pi, help="per L (default 2 pi)")
    w.add_argument("--head-radius", type=float, default=0.05,
                   help="head semi-major axis, units L; 0 = bare bundle (default %(default)g)")
    w.add_argument("--head-aspect", type=float, default=1.0, help="head semi-major/semi-minor >= 1 (default 1)")
    w.add_argument("--drag-ratio", type=float, default=0.5, help="zeta_par/zeta_perp (default 0.5)")
    w.add_argument("--viscosity", type=float, default=0.5, help="eta/zeta_perp for the head (default 0.5)")
    w.add_argument("--points", type=int, default=11, help="number of arclength points (default 11)")
    w.add_argument("--json", action="store_true", default=argparse.SUPPRESS,
                   help="print JSON instead of a table")
    h = lsub.add_parser("hopf", help="dynein motors: Hopf onset of the quiescent bundle, mu_a* and omega*",
                        description="First Hopf onset of the clamped bundle with sliding-controlled dynein "
                                    "motors (linear/PHYSICS.md, section 12); time unit T = zeta_perp L^4/E.")
    h.add_argument("--mu", type=float, default=100.0, help="sliding resistance mu in [0, 1e6] (default %(default)g)")
    h.add_argument("--gamma", type=float, default=0.0, help="basal compliance in [0, 1] (default %(default)g)")
    h.add_argument("--duty-ratio", type=float, default=0.1, help="eta in (0, 1) (default %(default)g)")
    h.add_argument("--force-ratio", type=float, default=2.0,
                   help="load sensitivity f* = f0/fc in [0, 100] (default %(default)g)")
    h.add_argument("--binding-time", type=float, default=1e-3, help="tau in (0, 1e6], units T, with (eta + (1 - eta) e^f*)/tau in [0.05, 1e8] (default %(default)g)")
    h.add_argument("--sliding-time", type=float, default=1e-3,
                   help="c = a/(v0 T) in [0, 1e6], units T (default %(default)g)")
    h.add_argument("--bending-only", action="store_true",
                   help="the first onset of a mode that bends (skips the uniform sliding mode at gamma = 1)")
    h.add_argument("--modes", type=int, default=6,
                   help="eigenvalues of the spectrum at the onset to list, in [1, 50] (default %(default)s)")
    h.add_argument("--points", type=int, default=11, help="number of arclength points (default 11)")
    h.add_argument("--json", action="store_true", default=argparse.SUPPRESS,
                   help="print JSON instead of a table")
    p.set_defaults(handler=run)
    return p


def _table(headers, rows):
    widths = [max(len(h), *(len(c) for c in col)) for h, col in zip(headers, zip(*rows))] if rows else [len(h) for h in headers]
    line = "  ".join(h.rjust(w) for h, w in zip(headers, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(out)


def _g(x):
    return f"{x:.10g}"


def actuation_report(Sp: float, mu: float, gamma: float, amplitude: float, points: int) -> dict:
    """The periodic solution at (Sp, mu, gamma, amplitude rad) on ``points`` arclengths, as
    JSON-ready data."""
    sol = actuation(Sp, mu, gamma, amplitude)
    s = np.linspace(0, 1, points)
    return {
        "parameters": dict(Sp=Sp, mu=mu, gamma=gamma, amplitude=amplitude),
        "upsilon_x": sol.propulsive_force(),
        "s": s.tolist(),
        "amplitude_profile": sol.amplitude_profile(s).tolist(),
        "phase": sol.phase(s).tolist(),
        "wave_speed": sol.wave_speed(s).tolist(),
        "sliding_amplitude": np.abs(sol.sliding_tilde(s)).tolist(),
    }


def force_report(Sp: ArrayLike, mu: float, gamma: float, amplitude: float) -> dict:
    """Upsilon_x (dimensionless) at each Sp, its extrema over Sp in (0, 5] and its zeros over
    (0, 20], as JSON-ready data."""
    sp = np.asarray(Sp, float)
    return {
        "parameters": dict(mu=mu, gamma=gamma, amplitude=amplitude),
        "Sp": sp.tolist(),
        "upsilon_x": np.atleast_1d(propulsive_force(sp, mu, gamma, amplitude)).tolist(),
        "extrema_Sp_0_5": [e.__dict__ for e in force_extrema(mu, gamma, amplitude)],
        "zeros_Sp_0_20": force_zeros(mu, gamma),
    }


def relaxation_report(mu: float, gamma: float, n: int, L: list[float], sliding_friction: float = 0.0) -> dict:
    """The first ``n`` relaxation modes (eigenvalues, rates in E/(zeta_perp L^4), shapes) and
    the relaxation times of bundles of lengths ``L`` (units L0), as JSON-ready data."""
    lam = relaxation_eigenvalues(mu, gamma, n, sliding_friction=sliding_friction)
    s = np.linspace(0, 1, 11)
    modes = [relaxation_mode(mu, gamma, k + 1, sliding_friction=sliding_friction) for k in range(n)]
    rep = {
        "parameters": dict(mu=mu, gamma=gamma, sliding_friction=sliding_friction),
        "eigenvalues": lam.tolist(),
        "decay_rates": [m.decay_rate for m in modes],
        "bending": [m.bending for m in modes],
        "s": s.tolist(),
        "mode_shapes": [m.shape(s).tolist() for m in modes],
        "mode_sliding": [m.sliding(s).tolist() for m in modes],
    }
    if sliding_friction == 0.0:
        tau, zeta = relaxation_time(np.asarray(L, float), mu, gamma)
        rep["relaxation_time"] = {"mu0": mu, "L": list(L), "tau1": np.atleast_1d(tau).tolist(),
                                  "exponent": np.atleast_1d(zeta).tolist()}
    return rep


def _c(z):
    """A complex number for JSON."""
    return [float(np.real(z)), float(np.imag(z))]


def hopf_report(args: argparse.Namespace) -> dict:
    """The Hopf onsets of the dynein-motor model (``counterbend linear hopf``), as JSON-ready
    data."""
    if not 1 <= args.modes <= 50:
        raise ValueError(f"--modes must be an integer in [1, 50], got {args.modes}")
    motor = dict(duty_ratio=args.duty_ratio, force_ratio=args.force_ratio, binding_time=args.binding_time,
                 sliding_time=args.sliding_time)
    on = hopf(args.mu, args.gamma, bending_only=args.bending_only, **motor)
    spec = motor_spectrum(on.mu, on.gamma, on.activity, n_modes=args.modes, **motor)
    s = np.linspace(0, 1, args.points)
    m = on.mode
    return {
        "parameters": dict(mu=on.mu, gamma=on.gamma, bending_only=args.bending_only, **motor),
        "activity": on.activity, "frequency": on.frequency, "period": on.period,
        "direction": on.direction, "bending": on.bending, "stable_below": on.stable_below,
        "activity_lower_bound": on.lower_bound,
        "s": s.tolist(),
        "theta_amplitude": np.abs(m(s)).tolist(), "theta_phase": (m.phase(s) if m.bending else 0 * s).tolist(),
        "sliding_amplitude": np.abs(m.sliding_tilde(s)).tolist(),
        "motor_amplitude": np.abs(m.motor_tilde(s)).tolist(),
        "basal_sliding": _c(m.basal_sliding),
        "spectrum_at_onset": [_c(z) for z in spec.eigenvalues],
        "symmetric_motor_rate": spec.symmetric_rate,
    }


_DIRECTION = {1: "base to tip", -1: "tip to base", 0: "none (no bending)"}


def _print_hopf(rep):
    p = rep["parameters"]
    print(f"Hopf onset of the quiescent bundle with dynein motors (linear theory): mu = {p['mu']:g}, "
          f"gamma = {p['gamma']:g}, duty_ratio = {p['duty_ratio']:g}, force_ratio = {p['force_ratio']:g}, "
          f"binding_time = {p['binding_time']:g}, sliding_time = {p['sliding_time']:g}"
          + (" (bending modes only)" if p["bending_only"] else ""))
    print(f"activity mu_a* = {rep['activity']:.12g}   frequency omega* = {rep['frequency']:.12g} /T   "
          f"period = {rep['period']:.6g} T")
    print(f"wave direction: {_DIRECTION[rep['direction']]}; bending: {rep['bending']}; quiescent state stable "
          f"below the onset: {rep['stable_below']} (lower bound of any onset {rep['activity_lower_bound']:.6g})")
    print("critical mode, theta~(1) = 1, beat Re{theta~ e^{i omega t}}; Delta~0 = "
          f"{complex(*rep['basal_sliding']):.6g}")
    rows = [(f"{s:.3f}", _g(a), _g(ph), _g(sl), _g(mo)) for s, a, ph, sl, mo in
            zip(rep["s"], rep["theta_amplitude"], rep["theta_phase"], rep["sliding_amplitude"],
                rep["motor_amplitude"])]
    print(_table(["s", "|theta~|", "arg theta~", "|Delta~/a|", "|dn~+ - dn~-|"], rows))
    print("spectrum at the onset (one of each conjugate pair; symmetric motor relaxation "
          f"{rep['symmetric_motor_rate']:.6g} not listed):")
    print(_table(["Re lambda", "Im lambda"], [(_g(a), _g(b)) for a, b in rep["spectrum_at_onset"]]))


def swimmer_report(args: argparse.Namespace) -> dict:
    """The small-amplitude swimmer (``counterbend linear swimmer``): speed (L omega), power,
    efficiency, as JSON-ready data."""
    sw = swimming(args.Sp, args.mu, args.gamma, args.amplitude, args.wavenumber, head_radius=args.head_radius,
                  drag_ratio=args.drag_ratio, head_aspect=args.head_aspect, viscosity=args.viscosity)
    s = np.linspace(0, 1, args.points)
    try:
        sliding = np.abs(sw.sliding_tilde(s)).tolist()
    except ValueError:                  # mu = 0 with gamma > 0: unbounded basal sliding
        sliding = [float("nan")] * s.size
    return {
        "parameters": dict(Sp=sw.Sp, mu=sw.mu, gamma=sw.gamma, amplitude=sw.amplitude,
                           wavenumber=sw.wavenumber, head_radius=sw.head_radius,
                           head_aspect=args.head_aspect, drag_ratio=sw.drag_ratio, viscosity=args.viscosity),
        "head_drag": list(sw.head_drag),
        "swimming_speed": sw.swimming_speed, "efficiency": sw.efficiency, "power": sw.power,
        "rotation_rate": sw.rotation_rate,
        "s": s.tolist(), "y_amplitude": np.abs(sw.y_tilde(s)).tolist(),
        "theta_amplitude": np.abs(sw.theta_tilde(s)).tolist(), "sliding_amplitude": sliding,
    }


def _print_swimmer(rep):
    p = rep["parameters"]
    print(f"Free swimmer (linear theory), f_a = {p['amplitude']:g} sin({p['wavenumber']:g} s - t): "
          f"Sp = {p['Sp']:g}, mu = {p['mu']:g}, gamma = {p['gamma']:g}, head_radius = {p['head_radius']:g} "
          f"(aspect {p['head_aspect']:g})")
    print(f"swimming_speed U = {rep['swimming_speed']:.10g} L omega  (> 0 head first; scales as amplitude^2)")
    print(f"Lighthill efficiency = {rep['efficiency']:.6g}, mean power = {rep['power']:.6g} E omega/L, "
          f"rotation rate = 0 (symmetry)")
    rows = [(f"{s:.3f}", _g(y), _g(th), _g(sl)) for s, y, th, sl in
            zip(rep["s"], rep["y_amplitude"], rep["theta_amplitude"], rep["sliding_amplitude"])]
    print(_table(["s", "|y~|", "|theta~|", "|Delta~/a|"], rows))


def summary_report() -> dict:
    """The paper's case: its periodic solution, Upsilon_x at Sp = 1, 2, 4, 8 and the first three
    relaxation modes and times, as JSON-ready data."""
    d = PAPER_DEFAULT
    force = force_report([1, 2, 4, 8], d["mu"], d["gamma"], d["amplitude"])
    rel = relaxation_report(d["mu"], d["gamma"], 3, [1, 10, 100])
    act = actuation_report(d["Sp"], d["mu"], d["gamma"], d["amplitude"], 6)
    return {"actuation": act, "force": force, "relaxation": rel}


def _print_actuation(rep):
    p = rep["parameters"]
    print(f"Angular actuation (linear theory), pinned base, theta(0,t) = {p['amplitude']:g} cos t: "
          f"Sp = {p['Sp']:g}, mu = {p['mu']:g}, gamma = {p['gamma']:g}")
    print(f"Upsilon_x = {rep['upsilon_x']:.10g}  (linear theory at amplitude A = {p['amplitude']:g} rad, "
          f"scales as A^2; `counterbend run` gives the nonlinear value, relative deviation O(A^2))")
    rows = [(f"{s:.3f}", _g(a), _g(ph), _g(v), _g(sl)) for s, a, ph, v, sl in
            zip(rep["s"], rep["amplitude_profile"], rep["phase"], rep["wave_speed"], rep["sliding_amplitude"])]
    print(_table(["s", "A(s)", "Phi(s)", "v_p(s)", "|Delta~/a|"], rows))


def _print_force(rep):
    p = rep["parameters"]
    print(f"Propulsive force Upsilon_x (linear theory): mu = {p['mu']:g}, gamma = {p['gamma']:g}, "
          f"amplitude A = {p['amplitude']:g} rad")
    print(_table(["Sp", "Upsilon_x"], [(_g(s), _g(u)) for s, u in zip(rep["Sp"], rep["upsilon_x"])]))
    ext = ", ".join(f"{e['kind']} {e['upsilon_x']:.6g} at Sp = {e['Sp']:.6g}" for e in rep["extrema_Sp_0_5"]) or "none"
    zeros = ", ".join(f"{z:.8g}" for z in rep["zeros_Sp_0_20"]) or "none"
    print(f"local extrema in (0, 5]: {ext}")
    print(f"zero crossings in (0, 20]: {zeros}")


def _print_relaxation(rep):
    p = rep["parameters"]
    xi = p["sliding_friction"]
    print(f"Clamped relaxation (linear theory): mu = {p['mu']:g}, gamma = {p['gamma']:g}"
          + (f", Kelvin-Voigt links xi = {xi:g} (rates sigma = -lambda^4)" if xi else ""))
    print(_table(["n", "lambda_n", "lambda_n^4", "bends"],
                 [(str(k + 1), _g(l), _g(r), "yes" if b else "no (uniform sliding)") for k, (l, r, b)
                  in enumerate(zip(rep["eigenvalues"], rep["decay_rates"], rep["bending"]))]))
    if "relaxation_time" not in rep:
        return
    rt = rep["relaxation_time"]
    print(f"tau_1(L) = (L/lambda_1(mu0 L^2))^4 with mu0 = {rt['mu0']:g}:")
    print(_table(["L", "tau_1", "d ln tau_1/d ln L"],
                 [(_g(L), _g(t), _g(z)) for L, t, z in zip(rt["L"], rt["tau1"], rt["exponent"])]))


def _print_map(m):
    print("Sign of Upsilon_x at its extremum in Sp (0, 5] (+ forward, - reversed, . none)")
    print("gamma \\ mu " + " ".join(f"{x:5.0f}" for x in m.mu))
    for i, g in enumerate(m.gamma):
        row = ["    .    " if np.isnan(v) else ("    +    " if v > 0 else "    -    ") for v in m.value[i]]
        print(f"{g:9.2f}  " + "".join(c.strip().rjust(6) for c in row))
    print("separatrix (mu, gamma): " + ", ".join(f"({a:.4g}, {b:.4g})" for a, b in zip(m.separatrix_mu, m.separatrix_gamma)))


def _check_points(points):
    if not 2 <= points <= POINTS_MAX:
        raise ValueError(f"--points must be an integer in [2, {POINTS_MAX}], got {points}")


def run(args: argparse.Namespace) -> int:
    """``counterbend linear ...``: print the report (a table, or JSON); the exit status."""
    cmd = args.linear_command
    if cmd is None:
        rep = summary_report()
        if args.json:
            print(json.dumps(rep, indent=2))
        else:
            print("counterbend linear theory — the paper's default case\n")
            _print_actuation(rep["actuation"]); print()
            _print_force(rep["force"]); print()
            _print_relaxation(rep["relaxation"])
        return 0
    if cmd == "actuation":
        _check_points(args.points)
        rep = actuation_report(args.Sp, args.mu, args.gamma, args.amplitude, args.points)
        printer = _print_actuation
    elif cmd == "force" and args.map:
        m = extremum_sign_map(np.linspace(0, 100, 11), np.linspace(0, 1, 11), args.amplitude)
        if args.json:
            print(json.dumps({k: np.asarray(v).tolist() for k, v in m.__dict__.items()}, allow_nan=True))
        else:
            _print_map(m)
        return 0
    elif cmd == "force":
        rep = force_report(args.Sp, args.mu, args.gamma, args.amplitude)
        printer = _print_force
    elif cmd == "swimmer":
        _check_points(args.points)
        rep = swimmer_report(args)
        printer = _print_swimmer
    elif cmd == "hopf":
        _check_points(args.points)
        try:
            rep = hopf_report(args)
        except NoOnsetError as exc:            # a valid answer, not bad input: exit 1
            if args.json:
                print(json.dumps({"activity": None, "reason": str(exc)}))
            else:
                print(f"counterbend linear hopf: {exc}", file=sys.stderr)
            return 1
        printer = _print_hopf
    else:
        if not 1 <= args.n <= MODES_MAX:
            raise ValueError(f"-n must be an integer in [1, {MODES_MAX}], got {args.n}")
        rep = relaxation_report(args.mu, args.gamma, args.n, args.L, args.sliding_friction)
        printer = _print_relaxation
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        printer(rep)
    return 0
