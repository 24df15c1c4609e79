"""A free swimmer: a head and a flagellum driven by active sliding, nothing held.

    python nonlinear/examples/free_swimmer.py [--quick] [--out DIR]

Dynein-like motors between the two filaments add a sliding force
f_a = A sin(2 pi s - t) (A = 100 E/(a L^2): a beat of about 1 rad); the bundle
(mu = 100, gamma = 0, Sp = 4) carries a prolate head of semi-major axis 0.1 L at its base,
and the whole swimmer is force- and torque-free. Drawn: the last beat in the lab frame and
the path of the head's centre. Writes free_swimmer.png and prints the swimming speed and
the Lighthill efficiency against the small-amplitude (linear) theory.
"""
import argparse
import os

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from counterbend.nonlinear import BundleParameters, Swimmer, simulate  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", default=bool(os.environ.get("COUNTERBEND_QUICK")),
                help="fewer beats and segments (as CI runs it)")
ap.add_argument("--out", default=".", help="directory for the figure (default: here)")
args = ap.parse_args()
N, beats = (40, 2) if args.quick else (80, 4)

res = simulate(BundleParameters(mu=100, gamma=0, Sp=4),
               Swimmer(amplitude=100, head_radius=0.1, head_aspect=2, periods=beats),
               N=N, rtol=1e-7, atol=1e-10, n_frames=24 * beats + 1)
out = res.scene_output
print(f"swimming speed U = {out['swimming_speed']:.5f} L omega (head first), linear theory "
      f"{out['linear_swimming_speed']:.5f} ({100 * (out['swimming_speed'] / out['linear_swimming_speed'] - 1):+.0f} %)")
print(f"Lighthill efficiency {out['efficiency']:.4f}, linear theory {out['linear_efficiency']:.4f}; "
      f"rotation rate {out['rotation_rate']:.1e} (zero by symmetry); N = {N}, {beats} beats")

fig, ax = plt.subplots(figsize=(8, 3.4), constrained_layout=True)
last = np.flatnonzero(res.t >= res.t[-1] - 2 * np.pi)[::3]
for k, i in enumerate(last):
    ax.plot(*res.positions[i].T, color=plt.cm.plasma(k / len(last)), lw=1.5)
ax.plot(*res.path.T, color="red", lw=1, label="head centre")
phi = np.degrees(res.head_orientation[-1, 0])               # the head's axis is the base tangent
ax.add_patch(Ellipse(res.path[-1], 2 * 0.1, 2 * 0.1 / 2, angle=phi, color="0.6", alpha=0.6, zorder=0,
                     label="head (last frame)"))
ax.set(aspect="equal", xlabel="x / L", ylabel="y / L",
       title=f"free swimmer, last beat (colour: time), U = {out['swimming_speed']:.4f} Lω")
ax.legend(fontsize=8, loc="upper right")
path = os.path.join(args.out, "free_swimmer.png")
fig.savefig(path, dpi=90)
print(f"wrote {path}")
