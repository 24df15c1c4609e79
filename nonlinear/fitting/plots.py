"""Pictures of a fit: data against the fitted model, residuals, parameter correlations.

Agg canvases (no pyplot, no change to matplotlib's global state)."""
from __future__ import annotations

import os
from typing import Union

import numpy as np

from .report import FitResult

__all__ = ['plot_fit']


def _figure(w, h):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _frames_to_show(n, at_most=6):
    if n <= at_most:
        return list(range(n))
    return sorted(set(np.linspace(0, n - 1, at_most).round().astype(int).tolist()))


def plot_fit(result: FitResult, out_dir: Union[str, os.PathLike[str]]) -> list[str]:
    """Write fit_waveforms.png, fit_residuals.png, fit_correlation.png into ``out_dir``;
    returns the paths."""
    from matplotlib import colormaps

    est = result.estimate
    if est is None:
        raise ValueError("plot_fit needs the fit's estimate (a FitResult from a fit function)")
    pb, st = est.problem, est.final
    data = pb.data
    pred = pb.predict(pb.to_p(st.x), st.N, st.model)
    resid = data.theta - pred
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    label = {"relaxation": "t", "beat": "t", "probe": ""}[pb.experiment]

    fig = _figure(7.5, 4.6)
    ax = fig.add_subplot(1, 1, 1)
    show = _frames_to_show(len(data.frames))
    cmap = colormaps["viridis"]
    for j, k in enumerate(show):
        idx = data.frames[k]
        c = cmap(j / max(len(show) - 1, 1))
        tag = f"{label} = {data.times[k]:.4g}" if label else "equilibrium"
        ax.plot(data.s[idx], data.theta[idx], "o", ms=3, color=c, label=f"data {tag}")
        ax.plot(data.s[idx], pred[idx], "-", color=c, lw=1.2)
    ax.set_xlabel("s / L")
    ax.set_ylabel("theta (rad)")
    pars = ", ".join(f"{n} = {p['value']:.4g}" for n, p in result.parameters.items())
    ax.set_title(f"{pb.experiment}: data (dots) and fitted {st.model} model (lines)\n{pars}",
                 fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    paths.append(os.path.join(out_dir, "fit_waveforms.png"))
    fig.savefig(paths[-1])

    fig = _figure(9.0, 3.6)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    sc = ax1.scatter(data.s, resid, c=data.t, s=4, cmap="viridis")
    ax1.axhline(0, color="k", lw=0.6)
    ax1.set_xlabel("s / L")
    ax1.set_ylabel("residual (rad)")
    if label:
        fig.colorbar(sc, ax=ax1, label="t")
        rms_t = [np.sqrt(np.mean(resid[i] ** 2)) for i in data.frames]
        ax2.plot(data.times, rms_t, ".-")
        ax2.set_xlabel("t")
        ax2.set_ylabel("rms residual per frame (rad)")
    else:
        ax2.plot(data.s, np.cumsum(resid), ".-")
        ax2.set_xlabel("s / L")
        ax2.set_ylabel("cumulative residual (rad)")
    ax3.hist(resid, bins=min(40, max(5, resid.size // 10)), color="0.5")
    ax3.set_xlabel("residual (rad)")
    ax3.set_title(f"rms {result.residual_rms:.3g}", fontsize=9)
    paths.append(os.path.join(out_dir, "fit_residuals.png"))
    fig.savefig(paths[-1])

    names = list(pb.free)
    cov = st.cov
    d = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(d, d)
    corr[~np.isfinite(corr)] = np.nan
    keep = list(range(min(len(names), 8)))
    fig = _figure(5.2, 4.4)
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(corr[np.ix_(keep, keep)], vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(len(keep)), [names[i] for i in keep], rotation=45, fontsize=8)
    ax.set_yticks(range(len(keep)), [names[i] for i in keep], fontsize=8)
    for a in range(len(keep)):
        for b in range(len(keep)):
            v = corr[keep[a], keep[b]]
            ax.text(b, a, "n/a" if np.isnan(v) else f"{v:.2f}", ha="center", va="center",
                    fontsize=7)
    fig.colorbar(im, ax=ax, label="correlation")
    ax.set_title("parameter correlations (fit coordinates)", fontsize=9)
    paths.append(os.path.join(out_dir, "fit_correlation.png"))
    fig.savefig(paths[-1])
    return paths
