"""A probe experiment: push a clamped bundle sideways at mid-length and watch the part
beyond the probe bend back (the counterbend).

    python nonlinear/examples/probe_experiment.py [--quick] [--out DIR]

A lab-fixed point force F = (0, 50) E/L^2 at s = 0.5 on a clamped bundle with mu = 100,
run until static. The cross-links turn the free part beyond the probe against the loaded
part; how much depends on the basal compliance gamma: almost fully with a rigid base
(gamma = 0), hardly at all with a freely sliding one (gamma = 1). Writes
probe_experiment.png and prints the counterbend ratio (turning of the unloaded part over
that of the loaded part) for each gamma.
"""
import argparse
import os

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from counterbend.nonlinear import BundleParameters, Probe, simulate  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", default=bool(os.environ.get("COUNTERBEND_QUICK")),
                help="fewer segments (as CI runs it)")
ap.add_argument("--out", default=".", help="directory for the figure (default: here)")
args = ap.parse_args()
N = 40 if args.quick else 80
force, position = (0.0, 50.0), 0.5

fig, (ax, bx) = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
for gamma, colour in zip((0.0, 0.5, 1.0), ("C0", "C1", "C3")):
    res = simulate(BundleParameters(mu=100, gamma=gamma), Probe(force=force, position=position),
                   N=N, rtol=1e-8, atol=1e-10)
    out = res.scene_output
    x, y = np.asarray(out["equilibrium_positions"]).T
    ax.plot(x, y, color=colour, lw=2, label=f"γ = {gamma:g}")
    bx.plot(res.s, out["equilibrium_theta"], color=colour, lw=2, label=f"γ = {gamma:g}")
    print(f"gamma = {gamma:g}: counterbend ratio {out['counterbend_ratio']:.3f}, tip at "
          f"({x[-1]:.3f}, {y[-1]:.3f}) L, static at t = {res.t[-1]:.3g} (N = {N})")
    px, py = out["load_point"]
    ax.annotate("", xy=(px, py), xytext=(px, py - 0.15), arrowprops=dict(arrowstyle="->", color=colour))
ax.set(aspect="equal", xlabel="x / L", ylabel="y / L", title="equilibrium shape (arrow: the probe)")
bx.axvline(position, color="0.6", lw=0.8)
bx.set(xlabel="arclength s", ylabel="tangent angle θ (rad)",
       title="θ(s): beyond the probe it turns back")
ax.legend(fontsize=8)
path = os.path.join(args.out, "probe_experiment.png")
fig.savefig(path, dpi=90)
print(f"wrote {path}")
