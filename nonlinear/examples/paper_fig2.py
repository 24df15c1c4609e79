"""The paper's Fig. 2: counter-travelling waves of a bundle against a plain filament.

    python nonlinear/examples/paper_fig2.py [--quick] [--out DIR]

Base angle A cos t (A = 0.4362 rad, Sp = 4), pinned base, free tip. Left: a plain
Euler-Bernoulli filament (mu = 0); right: the cross-linked bundle of the paper (mu = 100,
gamma = 0), whose wave travels back from the tip. Coloured: the exact linear theory at
five instants over half a beat; dashed: the simulator's periodic beat at the same
instants. Writes paper_fig2.png and prints the propulsive force of both.
"""
import argparse
import os

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from counterbend.linear import actuation  # noqa: E402
from counterbend.nonlinear import Actuation, BundleParameters, find_periodic  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", default=bool(os.environ.get("COUNTERBEND_QUICK")),
                help="fewer segments (as CI runs it)")
ap.add_argument("--out", default=".", help="directory for the figure (default: here)")
args = ap.parse_args()
N = 40 if args.quick else 80
A, Sp = 0.4362, 4.0
times = np.pi * np.arange(5) / 4                  # t = 0, pi/4, ..., pi
labels = ["t = 0", "t = π/4", "t = π/2", "t = 3π/4", "t = π"]
s = np.linspace(0, 1, 201)
colours = plt.cm.plasma(np.linspace(0, 0.85, times.size))

fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), sharey=True, constrained_layout=True)
for ax, mu in zip(axes, (0.0, 100.0)):
    lin = actuation(Sp=Sp, mu=mu, gamma=0.0, amplitude=A)
    # the simulator's periodic beat, 9 frames: t = 0, pi/4, ..., 2 pi
    beat, info = find_periodic(BundleParameters(mu=mu, gamma=0.0, Sp=Sp),
                               Actuation(amplitude=A, start="linear"), N=N, n_frames=9)
    for k, (t, c) in enumerate(zip(times, colours)):
        ax.plot(s, lin.y(s, t), color=c, lw=2, label=labels[k])
        x, y = beat.positions[k].T
        ax.plot(x, y, "k--", lw=1)
    ax.set(title=f"μ = {mu:g}" + (" (Euler–Bernoulli)" if mu == 0 else ", γ = 0 (bundle)"),
           xlabel="x / L")
    print(f"mu = {mu:g}: Upsilon_x linear {lin.propulsive_force():+.4f}, simulator {beat.upsilon_x:+.4f} "
          f"(N = {N}, A = {A} rad; periodic to {info.residual:.0e} rad)")
axes[0].set_ylabel("y / L")
axes[0].legend(fontsize=7, loc="lower left")
fig.suptitle(f"Sp = {Sp:g}, base angle {A} cos t: linear theory (colour) and simulator (dashed)",
             fontsize=9)
path = os.path.join(args.out, "paper_fig2.png")
fig.savefig(path, dpi=90)
print(f"wrote {path}")
