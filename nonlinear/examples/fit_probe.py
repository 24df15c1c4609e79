"""A fit to synthetic data: the cross-link stiffness and the basal compliance from one
probe experiment, with 95 % intervals.

    python nonlinear/examples/fit_probe.py [--quick] [--out DIR]

"Measured" data: the static shape of a bundle (mu = 30, gamma = 0.5) pushed by
F = (0, 10) E/L^2 at s = 0.7 (it turns by about 0.4 rad, far from small amplitude),
simulated finely and sampled at 31 points with 2e-3 rad of noise. fit_probe recovers mu
and gamma with profile-likelihood intervals that include the model's own discretisation
error; the linear theory, fitted to the same data, is biased. Writes fit_probe.png and
prints the estimates and their intervals beside the truth.
"""
import argparse
import os

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from counterbend.nonlinear import BundleParameters, Probe, simulate  # noqa: E402
from counterbend.nonlinear.fitting import fit_probe, shape_data  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", default=bool(os.environ.get("COUNTERBEND_QUICK")),
                help="a coarser fit (as CI runs it)")
ap.add_argument("--out", default=".", help="directory for the figure (default: here)")
args = ap.parse_args()
truth = dict(mu=30.0, gamma=0.5)
force, position = (0.0, 10.0), 0.7


def shape(mu, gamma, N):
    """Arclength and tangent angle of the static shape."""
    res = simulate(BundleParameters(mu=mu, gamma=gamma), Probe(force=force, position=position),
                   N=N, rtol=1e-9, atol=1e-11)
    return res.s, res.scene_output["equilibrium_theta"]


s_fine, theta_fine = shape(**truth, N=200)
rng = np.random.default_rng(1)
s = np.linspace(0.0, 1.0, 31)
theta = np.interp(s, s_fine, theta_fine) + 2e-3 * rng.standard_normal(s.size)

fit = fit_probe(shape_data(s, theta), force=force, position=position,
                **(dict(N=16, N_max=32) if args.quick else {}))
for name, true in truth.items():
    lo, hi = fit.ci95(name)
    print(f"{name} = {fit.value(name):.4g}, 95 % interval [{lo:.4g}, {hi:.4g}] (truth {true:g}, "
          f"{'inside' if lo <= true <= hi else 'OUTSIDE'})")
linear = fit.info.get("linear_fit")
if linear:
    print("linear-theory fit of the same data: " + ", ".join(
        f"{k} = {v['value']:.4g} ({100 * v['relative_bias']:+.0f} %)"
        for k, v in linear["parameters"].items() if v.get("relative_bias") is not None))
print(f"{fit.model} model, N = {fit.N}, residual rms {fit.residual_rms:.2g} rad")

fig, ax = plt.subplots(figsize=(5.5, 3.6), constrained_layout=True)
ax.plot(s, theta, "k.", label="data (noise 2e-3 rad)")
ax.plot(*shape(fit.value("mu"), fit.value("gamma"), N=80), "C0", lw=2,
        label=f"fit: μ = {fit.value('mu'):.3g}, γ = {fit.value('gamma'):.3g}")
ax.axvline(position, color="0.6", lw=0.8)
ax.set(xlabel="arclength s", ylabel="tangent angle θ (rad)",
       title=f"probe F = {force[1]:g} E/L² at s = {position}: truth μ = 30, γ = 0.5")
ax.legend(fontsize=8)
path = os.path.join(args.out, "fit_probe.png")
fig.savefig(path, dpi=90)
print(f"wrote {path}")
