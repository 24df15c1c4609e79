"""A large-amplitude beat against the linear theory.

    python nonlinear/examples/large_amplitude.py [--quick] [--out DIR]

The paper's bundle (mu = 100, gamma = 0, Sp = 4) driven at base amplitudes from 0.1 to
1.2 rad: the periodic beats, found by the simulator in one batch call, against the linear
theory, which is exact only as A -> 0 (its Upsilon_x grows as A^2, its waveform as A).
Left: the beat at the largest amplitude (simulator) and the linear prediction; right: the
propulsive force Upsilon_x / A^2 and the tip amplitude / A against A. Writes
large_amplitude.png and prints the departure from the linear theory at each A.
"""
import argparse
import os

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from counterbend.linear import actuation  # noqa: E402
from counterbend.nonlinear import Actuation, BundleParameters, find_periodic_batch  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", default=bool(os.environ.get("COUNTERBEND_QUICK")),
                help="fewer amplitudes and segments (as CI runs it)")
ap.add_argument("--out", default=".", help="directory for the figure (default: here)")
args = ap.parse_args()
N = 32 if args.quick else 64
amplitudes = [0.1, 1.2] if args.quick else [0.1, 0.2, 0.4362, 0.7, 1.0, 1.2]
bundle = BundleParameters(mu=100, gamma=0, Sp=4)
beats = find_periodic_batch(bundle, [Actuation(amplitude=A, start="linear") for A in amplitudes],
                            N=N, n_frames=17, observables=("positions",))
unit = actuation(Sp=4, mu=100, gamma=0, amplitude=1.0)    # linear theory at A = 1: scale by A
lin_force = unit.propulsive_force()                      # Upsilon_x / A^2
tip_s = beats[0].s[-1]                                   # the tip segment's midpoint
lin_tip = float(unit.amplitude_profile(tip_s))           # tip amplitude / A

force = beats.values("upsilon_x") / np.square(amplitudes)
tip = np.array([b.harmonic_amplitude[-1] for b in beats]) / amplitudes
for A, f, a in zip(amplitudes, force, tip):
    print(f"A = {A:.4g} rad: Upsilon_x/A^2 = {f:+.4f} (linear {lin_force:+.4f}, "
          f"{100 * (f / lin_force - 1):+.1f} %), tip amplitude/A = {a:.4f} (linear {lin_tip:.4f}, "
          f"{100 * (a / lin_tip - 1):+.1f} %)")

fig, (ax, bx) = plt.subplots(1, 2, figsize=(9.5, 3.6), constrained_layout=True)
A, last = amplitudes[-1], beats[len(amplitudes) - 1]
s = np.linspace(0, 1, 101)
for k in range(0, 16, 2):                                # 8 instants over the beat
    c = plt.cm.plasma(k / 16)
    ax.plot(*last.positions[k].T, color=c, lw=2)
    ax.plot(s, A * unit.y(s, last.t[k]), color=c, lw=0.8, ls="--")
ax.set(aspect="equal", xlabel="x / L", ylabel="y / L",
       title=f"A = {A:g} rad: simulator (solid), linear (dashed)", xlim=(-0.05, 1.05))
bx.plot(amplitudes, force / lin_force, "o-", label="Υx / A², simulator / linear")
bx.plot(amplitudes, tip / lin_tip, "s-", label="tip amplitude / A, simulator / linear")
bx.axhline(1, color="0.5", lw=0.8)
bx.set(xlabel="base amplitude A (rad)", ylabel="simulator / linear theory",
       title=f"μ = 100, γ = 0, Sp = 4, N = {N}")
bx.legend(fontsize=8)
path = os.path.join(args.out, "large_amplitude.png")
fig.savefig(path, dpi=90)
print(f"wrote {path}")
