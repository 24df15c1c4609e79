"""Table of the linear theory's dynein-motor Hopf onsets and Kelvin–Voigt relaxation rates.

Prints (and with ``--write`` writes ``validation/results/linear_hopf.md``, plus its JSON
twin) the first Hopf onset ``(mu_a*, omega*)`` of
the clamped bundle with sliding-controlled motors (``counterbend.linear.hopf``) over
``mu`` and ``gamma`` at the realistic motor parameters and a few others, each checked
against the independent Chebyshev tau discretisation of the full linear system in
``tests/motor_reference.py`` (when the source tree is there), and the slowest Kelvin–Voigt
relaxation rates (``counterbend.linear.relaxation_rates``) for the simulator to compare
with.  Machine, date and the command go into the file.

    python validation/linear_hopf.py [--write [FILE]] [--no-check]
"""
from __future__ import annotations

import argparse
import importlib.util
import pathlib
import time

import numpy as np

from counterbend.linear import hopf, relaxation_rates

from counterbend.validation._record import add_write_option, write_results

__all__ = ["main"]

REAL = dict(duty_ratio=0.1, force_ratio=2.0, binding_time=1e-3, sliding_time=1e-3)
OTHER = [dict(duty_ratio=0.3, force_ratio=3.0, binding_time=1e-2, sliding_time=1e-3),
         dict(duty_ratio=0.05, force_ratio=1.5, binding_time=1e-4, sliding_time=1e-4),
         dict(duty_ratio=0.5, force_ratio=4.0, binding_time=1e-3, sliding_time=1e-2)]
DIRECTION = {1: "base→tip", -1: "tip→base", 0: "none"}


def _reference():
    """tests/motor_reference.py, if the source tree is at hand (independent method)."""
    path = pathlib.Path(__file__).resolve().parents[1] / "tests" / "motor_reference.py"
    if not path.exists():
        return None
    spec = importlib.util.spec_from_file_location("motor_reference", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _row(mu, gamma, motors, bending_only, ref):
    t = time.process_time()
    on = hopf(mu, gamma, bending_only=bending_only, **motors)
    cpu = time.process_time() - t
    check = "—"
    if ref is not None and on.bending:
        N = 48 if on.frequency < 1e6 else 96
        a, w = ref.onset(mu, gamma, (on.activity * (1 - 1e-4), on.activity * (1 + 1e-4)),
                         motors["duty_ratio"], motors["force_ratio"], motors["binding_time"],
                         motors["sliding_time"], N=N, bending_only=bending_only)
        check = f"{a / on.activity - 1:+.1e}, {w / on.frequency - 1:+.1e}"
    elif ref is not None:
        check = "closed form"
    m = motors
    return (f"| {mu:g} | {gamma:g} | {m['duty_ratio']:g}, {m['force_ratio']:g}, {m['binding_time']:g}, "
            f"{m['sliding_time']:g} | {'yes' if bending_only else 'no'} | {on.activity:.10g} | "
            f"{on.frequency:.10g} | {DIRECTION[on.direction]} | {'yes' if on.bending else 'no'} | "
            f"{'yes' if on.stable_below else 'no'} | {on.lower_bound:.6g} | {check} | {cpu:.2f} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_write_option(p, "linear_hopf")
    p.add_argument("--no-check", action="store_true", help="skip the independent tau reference")
    args = p.parse_args(argv)
    ref = None if args.no_check else _reference()
    lines = [
             "## Hopf onset of the quiescent bundle with dynein motors (linear/PHYSICS.md §12)", "",
             "Clamped, pinned base; time unit T = ζ⊥L⁴/E.  `mu_a*`, `omega*` from Newton on the exact "
             "exponential-mode determinant (`counterbend.linear.hopf`); *check*: relative difference "
             "(μ_a, ω) of the independent Chebyshev tau discretisation of the full system "
             "(`tests/motor_reference.py`, degree 48); *lower bound*: the strict bound "
             "(μ + p) τ / (2 n0 c (K − b)) of any onset; CPU seconds of `hopf`.", "",
             "| μ | γ | η, f*, τ, c | bending only | μ_a* | ω* (1/T) | wave | bends | stable below | "
             "lower bound | check (μ_a, ω) | CPU s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for mu in (0.0, 10.0, 100.0, 1000.0, 1e4):
        for gamma in (0.0, 0.5, 0.9, 1.0):
            lines.append(_row(mu, gamma, REAL, False, ref))
            if gamma == 1.0 and mu > 0:
                lines.append(_row(mu, gamma, REAL, True, ref))
    for motors in OTHER:
        for mu, gamma in ((100.0, 0.0), (100.0, 0.7)):
            lines.append(_row(mu, gamma, motors, False, ref))
    lines += ["", "## Kelvin–Voigt relaxation rates (linear/PHYSICS.md §11)", "",
              "`relaxation_rates(mu, gamma, sliding_friction=xi, n_modes=4)`: θ ∝ e^{σt}, σ in units "
              "E/(ζ⊥L⁴), slowest first; (u) marks the uniform sliding mode (θ = 0) of a bundle without "
              "basal spring.", "",
              "| μ | γ | ξ | σ₁ | σ₂ | σ₃ | σ₄ |", "|---|---|---|---|---|---|---|"]
    for mu in (10.0, 100.0, 1000.0):
        for gamma in (0.0, 0.5, 1.0):
            for xi in (0.0, 0.1, 1.0):
                rates = relaxation_rates(mu, gamma, sliding_friction=xi, n_modes=4)
                bend = relaxation_rates(mu, gamma, sliding_friction=xi, n_modes=4, bending_only=True)
                cells = [f"{r:.10g}" + ("" if r in bend else " (u)") for r in rates]
                lines.append(f"| {mu:g} | {gamma:g} | {xi:g} | " + " | ".join(cells) + " |")
    body = "\n".join(lines)
    print(body)
    if args.write:
        write_results(args.write, "Linear theory: dynein-motor Hopf onsets and Kelvin–Voigt "
                      "relaxation rates", body, script=__file__, argv=argv, data={"table": lines})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
