"""Relaxation of a bent bundle, and the L^2-L^3 law of its relaxation time.

    python nonlinear/examples/relaxation_law.py [--quick] [--out DIR]

A clamped bundle released from a small bend relaxes at the rate lambda_1^4 of its first
mode (time unit zeta_perp L^4 / E). For bundles of one material and growing length L,
mu = mu0 L^2 (mu0 = 100 at the reference length): a plain filament's time grows as L^4,
a bundle's only as L^2 when the base is held by a spring (gamma < 1) and as L^3 when it
slides freely (gamma = 1). The simulator measures the late decay rate of each relaxation;
the lines are counterbend.linear.relaxation_time. Writes relaxation_law.png and prints
the exponents d ln tau / d ln L between the two longest bundles.
"""
import argparse
import os

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from counterbend.linear import relaxation_eigenvalues, relaxation_time  # noqa: E402
from counterbend.nonlinear import BundleParameters, Relaxation, simulate  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", default=bool(os.environ.get("COUNTERBEND_QUICK")),
                help="three lengths and fewer segments (as CI runs it)")
ap.add_argument("--out", default=".", help="directory for the figure (default: here)")
args = ap.parse_args()
N, rtol = (24, 1e-6) if args.quick else (64, 1e-8)
mu0 = 100.0
lengths = np.array([2.0, 5.0]) if args.quick else np.geomspace(1.0, 10.0, 6)
L_fine = np.geomspace(0.3, 12.0, 16 if args.quick else 60)

fig, ax = plt.subplots(figsize=(5.5, 4), constrained_layout=True)
for gamma, colour in ((0.0, "C0"), (1.0, "C3")):
    tau = []
    for L in lengths:
        mu = mu0 * L ** 2
        rate = relaxation_eigenvalues(mu, gamma, 1)[0] ** 4     # linear lambda_1^4: sets the run length
        run = simulate(BundleParameters(mu=mu, gamma=gamma),
                       Relaxation(initial=("mode", 1, 0.01), duration=3.0 / rate), N=N,
                       rtol=rtol, atol=1e-4 * rtol, observables=("energies",))
        late = run.t > 1.5 / rate                                # energy ~ exp(-2 rate t)
        measured = -0.5 * np.polyfit(run.t[late], np.log(run.energy[late]), 1)[0]
        tau.append(L ** 4 / measured)                           # in units zeta_perp L0^4 / E
    tau, lin_tau = np.array(tau), relaxation_time(lengths, mu0, gamma)[0]

    def exponent(t):                                            # d ln tau / d ln L, longest two
        return np.log(t[-1] / t[-2]) / np.log(lengths[-1] / lengths[-2])

    print(f"gamma = {gamma:g}: tau_1 ~ L^{exponent(tau):.2f} between L = {lengths[-2]:.3g} and "
          f"{lengths[-1]:.3g} (linear theory L^{exponent(lin_tau):.2f}); the simulator's tau_1 is "
          f"within {100 * np.abs(tau / lin_tau - 1).max():.2f} % of the linear theory (N = {N})")
    ax.loglog(L_fine, relaxation_time(L_fine, mu0, gamma)[0], color=colour, label=f"linear theory, γ = {gamma:g}")
    ax.loglog(lengths, tau, "o", color=colour, mfc="none", label=f"simulator, γ = {gamma:g}")
ref = relaxation_time(3.0, mu0, 0.0)[0]
ax.loglog(L_fine, ref * (L_fine / 3.0) ** 2, "k:", lw=0.8, label="∝ L², L³, L⁴")
ax.loglog(L_fine, ref * (L_fine / 3.0) ** 3, "k:", lw=0.8)
ax.loglog(L_fine, relaxation_time(0.3, mu0, 0.0)[0] * (L_fine / 0.3) ** 4, "k:", lw=0.8)
ax.set(xlabel="length L / L0", ylabel="relaxation time τ1 (ζ⊥L0⁴/E)", ylim=(1e-4, 30),
       title=f"first-mode relaxation time, μ = {mu0:g} (L/L0)²")
ax.legend(fontsize=8)
path = os.path.join(args.out, "relaxation_law.png")
fig.savefig(path, dpi=90)
print(f"wrote {path}")
