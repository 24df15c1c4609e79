"""A small atlas: where the linear theory of the paper's bundle holds.

    python nonlinear/examples/small_atlas.py [--quick] [--out DIR]

The periodic beat of the bundle (mu = 100, gamma = 0) over a grid of sperm numbers Sp and
base amplitudes A, all found in one batch call, against the linear theory: the colour is
the nonlinear part of the relative deviation of Upsilon_x and of the tip amplitude (the
deviation at the smallest A, the discretisation error, is divided out), with the 1 % and
10 % contours. (validation/atlas.py draws the large one: mu, gamma, Sp and A.) Writes
small_atlas.png and prints, per Sp, the amplitude at which Upsilon_x departs by 1 %.
"""
import argparse
import os

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

from counterbend.linear import actuation  # noqa: E402
from counterbend.nonlinear import Actuation, BundleParameters, find_periodic_batch  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", default=bool(os.environ.get("COUNTERBEND_QUICK")),
                help="a 3 x 4 grid (as CI runs it)")
ap.add_argument("--out", default=".", help="directory for the figure (default: here)")
args = ap.parse_args()
N = 64                                            # Sp = 16 needs 4 segments per L/Sp
Sps = np.geomspace(1, 16, 3 if args.quick else 9)
amps = np.geomspace(0.05, 1.2, 4 if args.quick else 9)
mu, gamma = 100.0, 0.0

grid = [(Sp, A) for Sp in Sps for A in amps]
beats = find_periodic_batch([BundleParameters(mu=mu, gamma=gamma, Sp=Sp) for Sp, _ in grid],
                            [Actuation(amplitude=A, start="linear") for _, A in grid], N=N,
                            observables=())           # theta only: the results are scalars
ratio = {"Υx": [], "tip amplitude": []}                  # simulator / linear theory
for (Sp, A), beat in zip(grid, beats):
    lin = actuation(Sp=Sp, mu=mu, gamma=gamma, amplitude=A)
    ratio["Υx"].append(beat.upsilon_x / lin.propulsive_force())
    ratio["tip amplitude"].append(beat.harmonic_amplitude[-1] / lin.amplitude_profile(beat.s[-1]))
deviation = {k: np.abs((r := np.reshape(v, (Sps.size, amps.size))) / r[:, :1] - 1)
             for k, v in ratio.items()}

for Sp, dev in zip(Sps, deviation["Υx"]):
    grows = np.maximum.accumulate(np.maximum(dev[1:], 1e-12))      # interpolate in log-log
    where = (f"A = {np.exp(np.interp(np.log(0.01), np.log(grows), np.log(amps[1:]))):.2f} rad"
             if grows[-1] >= 0.01 else f"nowhere up to A = {amps[-1]:.3g} rad")
    print(f"Sp = {Sp:.3g}: Upsilon_x departs from the linear theory by 1 % at {where} "
          f"(at A = {amps[-1]:.3g}: {100 * dev[-1]:.1f} %)")
print(f"{len(grid)} periodic states, N = {N}, mu = {mu:g}, gamma = {gamma:g}, "
      f"failed: {len(beats.failed)}")

fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True, constrained_layout=True)
for ax, (name, dev) in zip(axes, deviation.items()):
    z = np.clip(dev, 1e-4, 1)
    im = ax.pcolormesh(amps, Sps, z, norm=LogNorm(1e-4, 1), shading="nearest")
    cs = ax.contour(amps, Sps, z, levels=[0.01, 0.1], colors=["white", "red"])
    ax.clabel(cs, fmt={0.01: "1 %", 0.1: "10 %"}, fontsize=7)
    ax.set(xscale="log", yscale="log", xlabel="base amplitude A (rad)", title=name)
axes[0].set_ylabel("sperm number Sp")
fig.colorbar(im, ax=axes, label="|nonlinear / linear − 1|")
fig.suptitle(f"μ = {mu:g}, γ = {gamma:g}, N = {N}: where the linear theory holds", fontsize=9)
path = os.path.join(args.out, "small_atlas.png")
fig.savefig(path, dpi=90)
print(f"wrote {path}")
