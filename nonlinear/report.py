"""Text summaries of a run that say what each number is: nonlinear or linear, at which
amplitude and N, in which units; where the linear theory has the same number, both with
their relative difference.

    summary_lines(result, "run.h5", units="um-s-pN")   # -> list of lines (counterbend run)
"""
from __future__ import annotations

import math

import numpy as np

from counterbend.linear import actuation, relaxation_eigenvalues

from .units import check_units, input_units, propulsive_force_dimensional, scales, unit_string

__all__ = ["decay_rate", "error_lines", "late_decay_rate", "linear_counterpart", "relative_difference", "summary_lines"]


def relative_difference(nonlinear, linear):
    """(nonlinear - linear) / |linear| (nan when the linear value is 0 or not finite)."""
    if not (math.isfinite(linear) and linear != 0.0 and math.isfinite(nonlinear)):
        return math.nan
    return (nonlinear - linear) / abs(linear)


def _pct(x):
    return "n/a" if not math.isfinite(x) else f"{100 * x:+.2f} %"


def linear_counterpart(res):
    """Linear-theory values of the scene's headline numbers at the same parameters, or {}.

    Actuation: Upsilon_x, A and Phi of theta at the last segment midpoint s_N; transverse
    drive: Upsilon_x and the tip displacement's first harmonic.
    """
    sc = res.scene
    kind = getattr(sc, "kind", None)
    p = res.params
    # an extrapolated tip harmonic is the continuum tip's (errorbars.observables)
    s_tip = 1.0 if res.error_estimate is not None else float(res.s[-1])
    if kind == "actuation":
        sol = actuation(p.Sp, p.mu, p.gamma, sc.amplitude)
        return {"upsilon_x": float(sol.propulsive_force()),
                "tip_amplitude": float(sol.amplitude_profile(s_tip)),
                "tip_phase": float(sol.phase(s_tip))}
    if kind == "transverse":
        lin = sc.linear(p)
        return {"upsilon_x": float(lin.upsilon_x()), "tip_displacement": float(lin.tip_amplitude)}
    return {}


def late_decay_rate(res):
    """-d ln E / dt / 2 fitted over the second half of a relaxation (E the total elastic
    energy, so the rate of the shape's decay, lambda_1^4 for the first linear mode), or None
    without energies or with fewer than 5 frames there."""
    if res.energy_bending is None:
        return None
    return decay_rate(res.t, res.energy)


#: energies below this fraction of the largest one (shape amplitudes below 1e-6 of the
#: largest) are the integrator's absolute-tolerance noise, not a decaying shape
ENERGY_FLOOR = 1e-12


def decay_rate(t, energy):
    """-d ln E / dt / 2 fitted over the second half of the frames ``t`` (None with fewer
    than 5 frames there whose energy is above ``ENERGY_FLOOR`` of the largest: a shape
    relaxed to round-off has no measurable rate)."""
    t = np.asarray(t, float)
    e = np.asarray(energy, float)
    finite = np.isfinite(e)
    if not finite.any():
        return None
    floor = ENERGY_FLOOR * float(np.max(e[finite]))
    keep = (t >= t[0] + 0.5 * (t[-1] - t[0])) & (e > floor) & finite
    if np.count_nonzero(keep) < 5:
        return None
    slope = np.polyfit(t[keep], np.log(e[keep]), 1)[0]
    return float(-slope / 2)


def _amplitude_text(res):
    sc = res.scene
    kind = getattr(sc, "kind", None)
    if kind == "actuation":
        return f"A = {sc.amplitude:g} rad"
    if kind == "transverse":
        return f"A = {sc.amplitude:g} L, {sc.base} base"
    return ""


def swimmer_lines(res, out, units, sc):
    """The swimmer's summary: speed, heading, rotation, efficiency, linear counterpart."""
    U = float(out["swimming_speed"])
    ul = float(out.get("linear_swimming_speed", math.nan))
    sp = res.scene
    phys = ""
    if sc:
        phys = f" = {U * sc['length'] / sc['time']:.4g} {unit_string('length', units)}/s"
    head = np.asarray(out["heading"], float)
    moment = f", m_a = {sp.active_moment:g} E/L^2" if getattr(sp, "active_moment", 0.0) else ""
    lines = [f"swimming over the last beat (nonlinear, A = {sp.amplitude:g} E/(a L^2){moment}, k = "
             f"{sp.wavenumber:.4g}/L, head_radius = {sp.head_radius:g} L, N = {res.N}): speed along "
             f"the mean heading U = {U:.6g} L omega{phys} (> 0: head first), heading "
             f"({head[0]:.4g}, {head[1]:.4g})"]
    if math.isfinite(ul):
        lines.append(f"  linear theory (U ~ A^2), same parameters: U = {ul:.6g} L omega; relative "
                     f"difference = {_pct(relative_difference(U, ul))}")
    lines += [f"rotation rate {float(out['rotation_rate']):.3g} rad omega, lateral speed "
             f"{float(out['lateral_speed']):.3g} L omega; Lighthill efficiency "
             f"{float(out['efficiency']):.4g} (linear {float(out.get('linear_efficiency', math.nan)):.4g}); "
             f"mean power {float(out['power']):.4g} E omega/L",
             f"periodicity of the shape max|(theta - phi)(T) - (theta - phi)(T - 2 pi)| = "
             f"{float(out['periodicity']):.2e} rad; max |net force| on the swimmer "
             f"{float(np.max(np.abs(res.net_force))) if res.net_force is not None else math.nan:.1e} E/L^2"]
    return lines


def _q(value, quantity, units, sc):
    """`value` (simulator units) in physical units, as text."""
    return f"{value * sc[quantity]:.4g} {unit_string(quantity, units)}"


def summary_lines(res, path, units=None):
    """The lines `counterbend run` prints at the end of a run.

    units : None (simulator units only) or a unit system ("SI", "um-s-pN"): then every
    dimensioned number is also given in it (needs the bundle's dimensional inputs).
    """
    st = res.stats
    out = res.scene_output
    kind = getattr(res.scene, "kind", None)
    is_driven = res.is_driven
    tu = "1/omega" if is_driven else "zeta_perp L^4/E"
    sc = None
    if units is not None:
        check_units(units)
        sc = scales(res.params.dimensional, is_driven, units)
    t_end = float(res.t[-1]) if res.t.size else math.nan
    phys_t = f" = {_q(t_end, 'time', units, sc)}" if sc else ""
    lines = [f"{res.status}: {res.t.size} frames to t = {t_end:.6g} (units of {tu}){phys_t} "
             f"written to {path}",
             f"solver {st.method}: {st.steps} steps, {st.nfev} RHS and {st.njev} Jacobian "
             f"evaluations, {st.nlu} factorisations, {st.wall_s:.2f} s"]
    p = res.params
    groups = f"mu = {p.mu:.6g}, gamma = {p.gamma:.6g}"
    if is_driven:
        groups += f", Sp = {p.Sp:.6g}"
    groups += f", drag_ratio = {p.drag_ratio:.4g}"
    if p.dimensional:
        groups += f" (from the dimensional inputs, {input_units(p.dimensional)})"
    lines.append(f"bundle: {groups}")
    if res.segment_lengths is not None:
        h = np.asarray(res.segment_lengths, float)
        lines.append(f"graded grid: segments {h.min():.3g} (base, tip) to {h.max():.3g} "
                     f"(middle) long, ratio {h.max() / h.min():.3g}")
    if sc:
        lines.append(f"units: L = {_q(1.0, 'length', units, sc)}, time unit {tu} = "
                     f"{_q(1.0, 'time', units, sc)}, force unit E/L^2 = {_q(1.0, 'force', units, sc)}, "
                     f"energy unit E/L = {_q(1.0, 'energy', units, sc)}")
    est = res.error_estimate
    n_text = (f"Richardson-extrapolated from N = {_levels(est)}" if est is not None
              else f"N = {res.N}")
    where = f"nonlinear, {_amplitude_text(res)}, {n_text}"
    if "upsilon_x" in out:
        lin = linear_counterpart(res)
        ups = float(out["upsilon_x"])
        lines.append(f"propulsive force over the last beat ({where}): Upsilon_x = {ups:.6g}"
                     f"{_pm(res, 'upsilon_x')}")
        if "upsilon_x" in lin:
            ul = lin["upsilon_x"]
            lines.append(f"  linear theory, same parameters and amplitude: Upsilon_x = {ul:.6g}; "
                         f"relative difference (nonlinear - linear)/|linear| = "
                         f"{_pct(relative_difference(ups, ul))}")
        if sc and res.params.dimensional and math.isfinite(ups):
            d = res.params.dimensional
            fn = propulsive_force_dimensional(ups, d, units)
            err = (res.estimated_error or {}).get("upsilon_x")
            pm = ("" if err is None else
                  f" +- {abs(propulsive_force_dimensional(err, d, units)):.2g}")
            txt = (f"  as a force: mean Fx of the fluid on the bundle = {fn:.4g}{pm} "
                   f"{unit_string('force', units)} (nonlinear)")
            if "upsilon_x" in lin:
                fl = propulsive_force_dimensional(lin["upsilon_x"], d, units)
                txt += f", {fl:.4g} {unit_string('force', units)} (linear)"
            lines.append(txt)
        lines.append(f"periodicity max|theta(T) - theta(T - 2 pi)| = {out['periodicity']:.2e} rad")
        if kind == "actuation":
            a, ph = float(out["harmonic_amplitude"][-1]), float(out["harmonic_phase"][-1])
            s_tip = float(res.s[-1])
            if est is not None:
                a, ph, s_tip = float(out["tip_amplitude"]), float(out["tip_phase"]), 1.0
            lines.append(f"tip first harmonic of theta at s = {s_tip:.4g} ({where}): "
                         f"A = {a:.6g}{_pm(res, 'tip_amplitude')} rad, "
                         f"Phi = {ph:.6g}{_pm(res, 'tip_phase')} rad")
            if "tip_amplitude" in lin:
                lines.append(f"  linear theory: A = {lin['tip_amplitude']:.6g} rad, "
                             f"Phi = {lin['tip_phase']:.6g} rad; relative difference of A = "
                             f"{_pct(relative_difference(a, lin['tip_amplitude']))}")
        if kind == "transverse" and "tip_amplitude" in out:
            a = float(out["tip_amplitude"])
            phys = f" = {_q(a, 'length', units, sc)}" if sc else ""
            lines.append(f"tip displacement first harmonic ({where}): "
                         f"{a:.6g}{_pm(res, 'tip_amplitude')} L{phys}, "
                         f"phase {float(out['tip_phase']):.6g}{_pm(res, 'tip_phase')} rad")
            if "tip_displacement" in lin:
                lines.append(f"  linear theory: {lin['tip_displacement']:.6g} L; relative difference = "
                             f"{_pct(relative_difference(a, lin['tip_displacement']))}")
    if kind == "swimmer" and "swimming_speed" in out:
        lines += swimmer_lines(res, out, units, sc)
    if kind == "relaxation":
        rate = late_decay_rate(res) if est is None else out.get("decay_rate")
        if rate is not None and math.isfinite(rate):
            lam4 = float(relaxation_eigenvalues(res.params.mu, res.params.gamma, 1)[0]) ** 4
            phys = (f" = {rate / sc['time']:.4g} s-1" if sc else "")
            lines.append(f"late decay rate of the shape (nonlinear, {n_text}, from the elastic energy "
                         f"E(t) over the second half of the run): -d ln E/dt / 2 = {rate:.6g}"
                         f"{_pm(res, 'decay_rate')} (units of E/(zeta_perp L^4)){phys}")
            lines.append(f"  linear theory, first clamped mode: lambda_1^4 = {lam4:.6g}; relative "
                         f"difference = {_pct(relative_difference(rate, lam4))}")
        elif rate is None and res.energy_bending is not None:
            lines.append("late decay rate of the shape: not measured (fewer than 5 frames in the "
                         "second half of the run with an elastic energy above 1e-12 of its "
                         "largest: the shape had relaxed to the integrator's noise; shorten "
                         "[scene] duration)")
    if kind == "probe" and "counterbend" in out:
        f = np.asarray(res.scene.force, float)
        fphys = (f" = ({f[0] * sc['force']:.4g}, {f[1] * sc['force']:.4g}) "
                 f"{unit_string('force', units)}") if sc else ""
        lines.append(f"probe equilibrium (nonlinear, N = {res.N}): F = ({f[0]:g}, {f[1]:g}) E/L^2{fphys} "
                     f"at s_p = {res.scene.position:g} L; max|dtheta/dt| = "
                     f"{out.get('static_residual', math.nan):.2e} at the stop"
                     + (f", {out.get('equilibrium_residual', math.nan):.1e} after Newton polishing"
                        if out.get("newton_polished") else ""))
        tip = np.asarray(out["tip_position"], float)
        tphys = (f" = ({tip[0] * sc['length']:.4g}, {tip[1] * sc['length']:.4g}) "
                 f"{unit_string('length', units)}") if sc else ""
        lines.append(f"tip at ({tip[0]:.4g}, {tip[1]:.4g}) L{tphys}")
        flips = np.atleast_1d(np.asarray(out.get("curvature_sign_changes", []), float))
        ftxt = ", ".join(f"{x:.3g}" for x in flips) or "none"
        if sc and flips.size:
            ftxt += " (" + ", ".join(f"{x * sc['length']:.3g}" for x in flips) + f" {unit_string('length', units)})"
        lines.append(f"counterbend: {'yes' if out['counterbend'] else 'no'}; the unloaded part turns "
                     f"back {out.get('counterbend_ratio', math.nan):.3g}{_pm(res, 'counterbend_ratio')} of the loaded turning; "
                     f"curvature changes sign at s = {ftxt}")
    elif "static_residual" in out:
        lines.append(f"static_residual: {out['static_residual']}")
    if est is not None:
        lines += error_lines(est)
    return lines


def _levels(est):
    return ", ".join(str(n) for n in est.levels)


def _pm(res, name):
    """' +- error' of an extrapolated result ('' without an estimate)."""
    err = (res.estimated_error or {}).get(name)
    return "" if err is None else f" +- {err:.2g}"


def error_lines(est):
    """The error-bar block of the summary: how the estimate was made and, per observable,
    the extrapolated value, its estimated absolute error, the observed order, the regime."""
    tight = (f"; time-integration check at N = {est.tight_N}, rtol = {est.tight_rtol:g}"
             if est.tight_N else "")
    cost = f"; {est.wall_s:.2f} s" if math.isfinite(est.wall_s) else ""
    out = [f"error bars (Richardson extrapolation in N from N = {_levels(est)}{tight}{cost}): "
           f"{est.status}"]
    for name, e in est.estimates.items():
        order = f"observed order {e.order:.2f}" if math.isfinite(e.order) else "order n/a"
        out.append(f"  {name} = {e.value:.8g} +- {e.error:.2g} ({order}; {e.regime}; "
                   f"at N = {est.levels[-1]}: {e.values[-1]:.8g})")
    return out
