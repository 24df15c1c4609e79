"""Linear theory of the free swimmer: swimming speed and efficiency against mu and gamma.

    python validation/swimmer_linear_study.py [-o figures/swimmer_linear.png] [--Sp 4]
        [--wavenumber 6.283] [--head-radius 0.05] [--head-aspect 1.67] [--write [FILE]]

At a fixed active force (``amplitude = 1`` in units ``E/(a L^2)``; U and the efficiency
scale as amplitude^2) over mu in [0, 1000] and gamma in {0, 0.5, 1}: prints a table and
draws U(mu) and the Lighthill efficiency(mu).  This is the yardstick for the simulator's
swimmer study (``counterbend.linear.swimming``, linear/PHYSICS.md section 10).
"""
import argparse
import sys

import numpy as np

from counterbend.linear import swimming
from counterbend.validation._record import add_write_option, write_results

GAMMAS = (0.0, 0.5, 1.0)


def study(Sp, k, head_radius, head_aspect, mu):
    """``{gamma: (U, efficiency)}`` arrays over ``mu``."""
    out = {}
    for g in GAMMAS:
        sols = [swimming(Sp, m, g, 1.0, k, head_radius=head_radius, head_aspect=head_aspect) for m in mu]
        out[g] = (np.array([s.swimming_speed for s in sols]), np.array([s.efficiency for s in sols]))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--output", default=None, help="PNG to write (default: print only)")
    ap.add_argument("--Sp", type=float, default=4.0)
    ap.add_argument("--wavenumber", type=float, default=2 * np.pi)
    ap.add_argument("--head-radius", type=float, default=0.05)
    ap.add_argument("--head-aspect", type=float, default=1.67)
    add_write_option(ap, "swimmer_linear_study")
    args = ap.parse_args(argv)
    mu = np.concatenate([[0.0], np.logspace(-1, 3, 41)])
    res = study(args.Sp, args.wavenumber, args.head_radius, args.head_aspect, mu)
    print(f"free swimmer, linear theory: Sp = {args.Sp:g}, k = {args.wavenumber:g}, head_radius = "
          f"{args.head_radius:g}, aspect = {args.head_aspect:g}, amplitude = 1 (U, efficiency ~ amplitude^2)")
    print("      mu  " + "  ".join(f"U(g={g:g})     eff(g={g:g})  " for g in GAMMAS))
    for i in range(0, mu.size, 5):
        print(f"{mu[i]:8.3g}  " + "  ".join(f"{res[g][0][i]:.4e}  {res[g][1][i]:.4e}" for g in GAMMAS))
    if args.output:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
        x = np.where(mu > 0, mu, 0.03)                      # mu = 0 drawn at the left edge
        for g in GAMMAS:
            axes[0].semilogx(x, res[g][0], label=f"γ = {g:g}")
            axes[1].semilogx(x, res[g][1], label=f"γ = {g:g}")
        axes[0].set(xlabel="μ (μ = 0 at the left edge)", ylabel="U / amplitude²  (Lω)", title="swimming speed")
        axes[1].set(xlabel="μ", ylabel="Lighthill efficiency / amplitude²", title="efficiency")
        for ax in axes:
            ax.axhline(0, color="0.6", lw=0.8)
            ax.legend()
        fig.suptitle(f"free swimmer, linear theory (Sp = {args.Sp:g}, k = {args.wavenumber:.3g}, "
                     f"head {args.head_radius:g} L, aspect {args.head_aspect:g})", fontsize=10)
        fig.savefig(args.output, dpi=120)
        print(f"wrote {args.output}")
    if args.write:
        peak = {g: float(mu[np.argmax(res[g][1])]) for g in GAMMAS}
        write_results(
            args.write, "Free swimmer, linear theory: speed and efficiency against mu", script=__file__,
            argv=argv, data=dict(mu=mu, **{f"gamma={g:g}": dict(U=res[g][0], efficiency=res[g][1])
                                            for g in GAMMAS}, efficiency_peak_mu=peak),
            settings=f"counterbend.linear.swimming at Sp = {args.Sp:g}, k = {args.wavenumber:.4g}, head "
                     f"{args.head_radius:g} L of aspect {args.head_aspect:g}, amplitude 1 (U and the "
                     "efficiency scale as amplitude^2)" + (f"; figure: {args.output}" if args.output else "") + ".",
            body="| μ | " + " | ".join(f"U (γ = {g:g}) | efficiency (γ = {g:g})" for g in GAMMAS) + " |\n"
                 + "|---|" + "---|---|" * len(GAMMAS) + "\n"
                 + "\n".join(f"| {mu[i]:.3g} | " + " | ".join(f"{res[g][0][i]:.4e} | {res[g][1][i]:.4e}"
                                                          for g in GAMMAS) + " |"
                              for i in range(0, mu.size, 5))
                 + "\n\nEfficiency peaks at μ ≈ " + ", ".join(f"{v:.3g} (γ = {g:g})" for g, v in peak.items())
                 + " on this grid.")


if __name__ == "__main__":
    main(sys.argv[1:])
