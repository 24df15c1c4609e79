"""What a sweep records per case, and how one case is run (inside a worker process).

A driven scene (actuation, transverse drive) on the default route is solved for its
periodic orbit by shooting (:func:`counterbend.nonlinear.find_periodic`) from the linear
periodic solution; the last beat gives the nonlinear values, ``counterbend.linear`` (or
the transverse drive's linear solution) the linear ones at the same tip segment
``s_N = (N - 1/2)/N``. Relative deviation = (nonlinear - linear) / |linear|.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from counterbend.linear import actuation

from ..batch import METHOD, batchable, find_periodic_batch, simulate_batch
from ..estimate import find_periodic, simulate
from ..scenefile import KeyReader, parse_scene
from ..simulation import SimulationFailed
from ..scenes.transverse import LinearTransverse

__all__ = ["ESTIMATED", "batch_key", "observables_for", "describe", "is_text", "run_case",
           "run_cases"]

#: name -> description (netCDF long_name); per route and scene kind below
STATS = {
    "wall_s": "wall time of the case (periodic route: shooting and final beat), s",
    "steps": "integrator steps of the run (periodic route: of the final beat)",
    "nfev": "right-hand-side evaluations of the run (periodic route: of the final beat)",
    "njev": "Jacobian evaluations of the run (periodic route: of the final beat)",
    "nlu": "matrix factorisations of the run (periodic route: of the final beat)",
}
DRIVEN = {
    "upsilon_x": "propulsive force Upsilon_x over the last beat (normalised as counterbend.linear)",
    "upsilon_x_linear": "Upsilon_x of the linear theory",
    "upsilon_x_deviation": "relative deviation of Upsilon_x from the linear theory",
    "tip_amplitude": "first-harmonic amplitude of the tip segment's angle, rad",
    "tip_amplitude_linear": "the linear theory's tip amplitude (same s), rad",
    "tip_amplitude_deviation": "relative deviation of the tip amplitude from the linear theory",
    "tip_phase": "first-harmonic phase of the tip segment's angle, rad",
    "tip_phase_linear": "the linear theory's tip phase, rad",
    "tip_phase_deviation": "tip phase minus the linear theory's, wrapped to (-pi, pi], rad",
    "periodicity": "max |theta(T) - theta(T - 2 pi)| of the last beat, rad",
}
PERIODIC = {
    "converged": "periodic orbit solve converged (1) or not (0)",
    "map_evaluations": "one-beat map evaluations of the periodic orbit solve",
}
SIMULATED = {
    "tip_angle": "tip segment's angle at the end of the run, rad",
}
#: the free swimmer's last-beat results (simulate route; its position drifts: no orbit)
SWIMMER = {
    "swimming_speed": "speed along the mean heading over the last beat, L omega (> 0: head first)",
    "swimming_speed_linear": "the small-amplitude theory's swimming speed (counterbend.linear.swimming)",
    "swimming_speed_deviation": "relative deviation of the swimming speed from the linear theory",
    "efficiency": "Lighthill efficiency over the last beat",
    "efficiency_linear": "the linear theory's Lighthill efficiency",
    "rotation_rate": "mean rotation rate of the head over the last beat, rad omega",
    "power": "mean power dissipated over the last beat, E omega / L",
}
PROBE = {
    "counterbend": "reversed curvature beyond the probe (1) or not (0)",
    "counterbend_ratio": "distal turning / loaded turning (minus sign: counterbend)",
    "reversed_curvature": "largest reversed curvature beyond the probe",
    "static_residual": "max |dtheta/dt| / |F| at the end",
    "balance_residual": "relative residual of the discrete moment balance",
}


#: the recorded values a sweep with ``[numerics] error_estimate = true`` extrapolates, per
#: scene kind (the same quantities as :func:`counterbend.nonlinear.errorbars.observables`;
#: the transverse drive's tip values there are the tip displacement's, not the tip
#: angle's recorded here, so only its Upsilon_x is extrapolated)
ESTIMATED = {"actuation": ("upsilon_x", "tip_amplitude", "tip_phase"),
             "transverse": ("upsilon_x",),
             "probe": ("tip_angle", "counterbend_ratio"),
             "relaxation": ("tip_angle",),
             "swimmer": ("swimming_speed", "efficiency", "rotation_rate", "power")}
ERROR = "estimated absolute error of the extrapolated {} (error_estimate)"
REGIME = ("how the error of {} was obtained: 'asymptotic' (second order observed), "
          "'pre-asymptotic (observed order p)', ... (counterbend.nonlinear.errorbars)")


def is_text(name):
    """Whether a recorded value is a string (the error estimate's regime flags)."""
    return name.endswith("_regime")


def observables_for(kind, route, error_estimate=False):
    """{name: description} a sweep of this scene kind and route can record (with
    ``error_estimate``: also ``<name>_error`` and ``<name>_regime`` of each extrapolated
    value)."""
    out = _plain_observables(kind, route)
    if error_estimate:
        for name in ESTIMATED.get(kind, ()):
            if name in out:
                out[f"{name}_error"] = ERROR.format(name)
                out[f"{name}_regime"] = REGIME.format(name)
    return out


def _plain_observables(kind, route):
    out = {}
    if kind in ("actuation", "transverse"):
        out.update(DRIVEN)
        if route == "periodic":
            out.update(PERIODIC)
    if route == "simulate":
        out.update(SIMULATED)
    if kind == "probe":
        out.update(PROBE)
    if kind == "swimmer":
        out.update(SWIMMER)
    out.update(STATS)
    return out


def describe(name):
    for table in (DRIVEN, PERIODIC, SIMULATED, PROBE, SWIMMER, STATS):
        if name in table:
            return table[name]
    for suffix, text in (("_error", ERROR), ("_regime", REGIME)):
        if name.endswith(suffix):
            return text.format(name[:-len(suffix)])
    return name


def _deviation(nl, lin):
    if not (math.isfinite(nl) and math.isfinite(lin)) or lin == 0.0:
        return math.nan
    return (nl - lin) / abs(lin)


def _linear(spec, s_tip):
    """(Upsilon_x, tip amplitude, tip phase) of the linear theory for a driven scene."""
    p, sc = spec.params, spec.scene
    if sc.kind == "actuation":
        lin = actuation(p.Sp, p.mu, p.gamma, sc.amplitude)
        s = np.array([s_tip])
        return (float(lin.propulsive_force()), float(np.asarray(lin.amplitude_profile(s))[0]),
                float(np.asarray(lin.phase(s))[0]))
    if getattr(sc, "clamp_angle", 0.0) != 0.0:       # the linear solution is about angle 0
        return math.nan, math.nan, math.nan
    lin = LinearTransverse(p.Sp, p.mu, p.gamma, sc.amplitude, sc.base)
    s = np.array([s_tip])
    return (float(lin.upsilon_x()), float(lin.theta_amplitude(s)[0]), float(lin.theta_phase(s)[0]))


def _periodic_scene(spec):
    """The scene the periodic route shoots on: a driven scene from rest starts from the
    linear solution instead."""
    scene = spec.scene
    if getattr(scene, "start", None) == "rest" and getattr(scene, "clamp_angle", 0.0) == 0.0:
        scene = dataclasses.replace(scene, start="linear")
    return scene


def _tolerance(payload, spec, scene):
    amp = abs(scene.amplitude) or 1.0
    return payload["tol"] if payload["tol"] is not None else max(30.0 * spec.rtol, 1e-9) * amp


def _spec(payload):
    return parse_scene(payload["data"], KeyReader(payload["name"]))


def run_case(payload):
    """Run one case (payload from :meth:`SweepSpec.payload`); returns {observable: value}.
    Raises on failure (the worker records the reason)."""
    spec = _spec(payload)
    traj = payload.get("trajectory")
    N = spec.N
    t0 = time.perf_counter()
    out = {}
    frames = dict(n_frames=spec.n_frames or 101, frame_interval=spec.frame_interval) if traj \
        else dict(n_frames=2)
    obs = spec.observables if traj else ()
    if payload["route"] == "periodic":
        scene = _periodic_scene(spec)
        res, info = find_periodic(spec.params, scene, N=N, rtol=spec.rtol, atol=spec.atol,
                                  method=spec.method, tol=_tolerance(payload, spec, scene),
                                  maxiter=payload["maxiter"], n_frames=2, grid=spec.grid,
                                  grading=spec.grading, error_estimate=spec.error_estimate)
        out.update(converged=float(info["converged"]), map_evaluations=float(info["map_evaluations"]))
        if traj:
            simulate(spec.params, dataclasses.replace(scene, periods=1.0), N=N, rtol=spec.rtol,
                     atol=spec.atol, method=spec.method, initial=res.theta[0], output=traj,
                     overwrite=True, observables=obs, grid=spec.grid, grading=spec.grading,
                     **frames)
    else:
        try:
            res = simulate(spec.params, spec.scene, N=N, rtol=spec.rtol, atol=spec.atol,
                           method=spec.method, observables=obs, output=traj, overwrite=True,
                           grid=spec.grid, grading=spec.grading,
                           error_estimate=spec.error_estimate, **frames)
        except SimulationFailed as exc:
            raise RuntimeError(str(exc)) from None
        out["tip_angle"] = float(res.theta[-1, -1])
    return _values(payload, spec, res, out, time.perf_counter() - t0)


def batch_key(payload):
    """Cases with the same key can run as one batch (:func:`run_cases`); None: alone
    (a trajectory file to write, or a problem no compiled batch covers)."""
    if payload.get("trajectory"):
        return None
    try:
        spec = _spec(payload)
        scene = _periodic_scene(spec) if payload["route"] == "periodic" else spec.scene
        if not batchable(spec.params, scene, spec.N, spec.method, spec.grid, spec.grading):
            return None
    except Exception:                 # the case's own run reports it
        return None
    return (payload["route"], spec.N, spec.rtol, spec.atol, spec.method, spec.grid,
            spec.grading, payload["maxiter"], tuple(payload["observables"]),
            spec.error_estimate)


def run_cases(payloads):
    """Run cases of one :func:`batch_key` as one batch (:mod:`counterbend.nonlinear.batch`);
    returns one {observable: value} or exception per case.  A case that fails in the
    batch is rerun alone, so that its failure reads exactly as :func:`run_case`'s; the
    others are the same numbers as run alone (the same integrator steps)."""
    specs = [_spec(p) for p in payloads]
    first, route = specs[0], payloads[0]["route"]
    t0 = time.perf_counter()
    params = [s.params for s in specs]
    if route == "periodic":
        scenes = [_periodic_scene(s) for s in specs]
        tols = [_tolerance(p, s, sc) for p, s, sc in zip(payloads, specs, scenes)]
        out = find_periodic_batch(params, scenes, N=first.N, rtol=first.rtol, atol=first.atol,
                                  tol=tols, maxiter=payloads[0]["maxiter"], n_frames=2,
                                  method=METHOD, grid=first.grid, grading=first.grading,
                                  error_estimate=first.error_estimate)
    else:
        out = simulate_batch(params, [s.scene for s in specs], N=first.N, rtol=first.rtol,
                             atol=first.atol, n_frames=2, method=METHOD, grid=first.grid,
                             grading=first.grading, error_estimate=first.error_estimate)
    wall = (time.perf_counter() - t0) / len(payloads)
    answers = []
    for k, (p, s, res) in enumerate(zip(payloads, specs, out)):
        try:
            if k in out.failed:
                answers.append(run_case(p))
                continue
            extra = {}
            if route == "periodic":
                info = out.info[k]
                extra = dict(converged=float(info["converged"]),
                             map_evaluations=float(info["map_evaluations"]))
            else:
                extra["tip_angle"] = float(res.theta[-1, -1])
            answers.append(_values(p, s, res, extra, wall))
        except Exception as exc:
            answers.append(exc)
    return answers


def _values(payload, spec, res, out, wall):
    """The recorded values of a finished case (``out``: those the route set)."""
    want = payload["observables"]
    N, kind = spec.N, spec.scene.kind
    st = res.stats
    est = res.error_estimate                 # error_estimate: extrapolated values, errors
    out.update(wall_s=wall, steps=float(st.steps), nfev=float(st.nfev), njev=float(st.njev),
               nlu=float(st.nlu))
    if kind in ("actuation", "transverse"):
        if res.upsilon_x is None:
            raise RuntimeError("less than one beat simulated: no last-beat values "
                               "(set [scene] periods >= 1)")
        s_tip = float(res.s[-1])           # the tip segment's midpoint (any grid)
        tip_a, tip_p = float(res.harmonic_amplitude[-1]), float(res.harmonic_phase[-1])
        if est is not None and "tip_amplitude" in ESTIMATED[kind]:   # extrapolated to s = 1
            s_tip = 1.0
            tip_a = float(res.scene_output["tip_amplitude"])
            tip_p = float(res.scene_output["tip_phase"])
        need_lin = any(k.endswith(("_linear", "_deviation")) for k in want)
        ups_l, a_l, p_l = _linear(spec, s_tip) if need_lin else (math.nan,) * 3
        dphi = (tip_p - p_l + math.pi) % (2 * math.pi) - math.pi if math.isfinite(p_l) else math.nan
        out.update(upsilon_x=float(res.upsilon_x), upsilon_x_linear=ups_l,
                   upsilon_x_deviation=_deviation(float(res.upsilon_x), ups_l),
                   tip_amplitude=tip_a, tip_amplitude_linear=a_l,
                   tip_amplitude_deviation=_deviation(tip_a, a_l),
                   tip_phase=tip_p, tip_phase_linear=p_l, tip_phase_deviation=dphi,
                   periodicity=float(res.periodicity))
    if kind == "probe":
        so = res.scene_output
        for k in PROBE:
            if k in so:
                out[k] = float(so[k])
    if kind == "swimmer":
        so = res.scene_output
        if "swimming_speed" not in so:
            raise RuntimeError("less than one beat simulated: no last-beat values "
                               "(set [scene] periods >= 1)")
        for k in ("swimming_speed", "efficiency", "rotation_rate", "power"):
            out[k] = float(so[k])
        out["swimming_speed_linear"] = float(so.get("linear_swimming_speed", math.nan))
        out["efficiency_linear"] = float(so.get("linear_efficiency", math.nan))
        out["swimming_speed_deviation"] = _deviation(out["swimming_speed"],
                                                     out["swimming_speed_linear"])
    if est is not None:
        if "tip_angle" in est.estimates:   # probe, relaxation: the tip angle extrapolated
            out["tip_angle"] = float(est.estimates["tip_angle"].value)
        for name in ESTIMATED.get(kind, ()):
            e = est.estimates.get(name)
            out[f"{name}_error"] = e.error if e is not None else math.nan
            out[f"{name}_regime"] = e.regime if e is not None else est.status
    return {k: out.get(k, "" if is_text(k) else math.nan) for k in want}
