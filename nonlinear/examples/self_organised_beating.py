"""Self-organised beating: dynein motors beat a held bundle, and a sperm swims by itself.

    python nonlinear/examples/self_organised_beating.py [--quick] [--out DIR]

Two antagonistic motor populations between the filaments (mu = 100, duty ratio 0.1,
f* = 2, tau = c = 1e-3 T) and nothing else: no drive. Above the Hopf onset mu_a* of
``counterbend.linear.hopf`` the quiescent state is unstable; a small seeded perturbation
grows into a beat that saturates on a limit cycle. Drawn: the held bundle (gamma = 0.5,
1.1 mu_a*) as kymographs of theta, the sliding and n+ - n- from rest to the beat, its tip
angle, and a free swimmer with a head (gamma = 0, 1.3 mu_a*) over its last beats with the head's path.
Writes self_organised_beating.png and prints the beat's frequency and wave direction
against the linear onset's, and the swimmer's speed.
"""
import argparse
import os

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from counterbend.linear import hopf  # noqa: E402
from counterbend.nonlinear import (Beating, BundleParameters, MotorParameters,  # noqa: E402
                                   Swimmer, simulate)

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", default=bool(os.environ.get("COUNTERBEND_QUICK")),
                help="fewer segments (as CI runs it)")
ap.add_argument("--out", default=".", help="directory for the figure (default: here)")
args = ap.parse_args()
N = 16 if args.quick else 40

# the held bundle: clamped base, base point fixed, a compliant basal spring
held = hopf(100.0, 0.5)
beat = simulate(BundleParameters(mu=100, gamma=0.5),
                Beating(MotorParameters(1.1 * held.activity), duration=0.05,
                        perturbation=0.01), N=N, n_frames=401)
b = beat.scene_output
print(f"held bundle (gamma = 0.5), mu_a = 1.1 mu_a* = {1.1 * held.activity:.0f}: beat "
      f"frequency {b['beat_frequency']:.0f} /T (linear onset omega* {held.frequency:.0f} /T), "
      f"tip amplitude {b['tip_amplitude']:.3f} rad, wave direction {b['direction']:+d} "
      f"(linear {held.direction:+d}; -1: tip to base), N = {N}")

# the sperm: a free bundle with a head; its time unit 1/omega at the held onset frequency
free = hopf(100.0, 0.0)
sperm = simulate(BundleParameters(mu=100, gamma=0, Sp=free.frequency ** 0.25),
                 Swimmer(drive="motors", motors=MotorParameters(1.3 * free.activity),
                         start="perturbation", perturbation=0.05, periods=20),
                 N=max(N, 36), n_frames=801)
s = sperm.scene_output
print(f"sperm (gamma = 0), mu_a = 1.3 mu_a* = {1.3 * free.activity:.0f}: swimming speed "
      f"U = {s['swimming_speed']:.3e} L omega ({'head first' if s['swimming_speed'] > 0 else 'tail first'}), "
      f"wave direction {s['direction']:+d} (+1: base to tip) over {s['beats']} beats")

fig = plt.figure(figsize=(9, 8), constrained_layout=True)
axs = fig.subplot_mosaic([["theta", "theta"], ["sliding", "sliding"], ["motors", "motors"],
                          ["tip", "swim"]], height_ratios=[1, 1, 1, 1.1])
t_ms = beat.t
for key, values, label in (("theta", beat.theta, "θ (rad)"),
                           ("sliding", beat.sliding, "sliding Δ/a"),
                           ("motors", beat.n_difference, "n₊ − n₋")):
    v = float(np.max(np.abs(values)))
    m = axs[key].pcolormesh(t_ms, beat.s, values.T, cmap="RdBu_r", vmin=-v, vmax=v,
                            shading="nearest", rasterized=True)
    fig.colorbar(m, ax=axs[key], label=label, pad=0.01)
    axs[key].set(ylabel="s / L")
axs["theta"].set_title(f"held bundle, μ = 100, γ = 0.5, motors at 1.1 μ_a*: from rest to "
                       f"the beat (ω = {b['beat_frequency']:.0f}/T, wave tip to base)",
                       loc="left", fontsize=10)
axs["motors"].set(xlabel="t  (units of ζ⊥L⁴/E)")
axs["tip"].plot(beat.t, beat.theta[:, -1], lw=0.8)
axs["tip"].set(xlabel="t  (units of ζ⊥L⁴/E)", ylabel="tip angle θ_N (rad)",
               title="the perturbation grows onto a limit cycle")
last = np.flatnonzero(sperm.t >= sperm.t[-1] - 2 * np.pi / s["beat_frequency"])[::4]
for k, i in enumerate(last):
    axs["swim"].plot(*sperm.positions[i].T, color=plt.cm.plasma(k / len(last)), lw=1.2)
axs["swim"].plot(*sperm.path.T, color="red", lw=1, label="head centre")
axs["swim"].set(xlabel="x / L", ylabel="y / L  (stretched)",
                title=f"a sperm driven by its motors, last beat: U = {s['swimming_speed']:.2e} Lω")
axs["swim"].legend(fontsize=8, loc="upper right")
path = os.path.join(args.out, "self_organised_beating.png")
fig.savefig(path, dpi=80)
print(f"wrote {path}")
