"""Pictures of a sweep results file: 1-D slices as lines, 2-D slices as heat maps with
contours, one PNG per observable, faceted over the remaining axes.

Grid axes of one value are dropped; of the rest the two longest are the heat map's axes
(the last one, if only one, the line's abscissa) and every combination of the others
gets its own panel (at most :data:`MAX_PANELS`, named in the caption when cut).
Relative deviations are drawn as log10 |deviation| with the 1 % and 10 % contours.
Zip and sample dimensions are drawn as scatter plots against each of their keys.
Failed cases are blank and marked with a cross.
"""
from __future__ import annotations

import itertools
import os
from typing import Any, Optional, Sequence, Union

import numpy as np

from .observables import describe
from .store import read_results

__all__ = ["plot_sweep", "cell_edges", "MAX_PANELS"]

MAX_PANELS = 16
DEVIATION_LEVELS = (0.01, 0.1)


def cell_edges(values: Sequence[float], log: bool = False) -> np.ndarray:
    """Cell boundaries around grid values (geometric midpoints on a log axis), so that
    heat-map cells are centred on the computed cases."""
    v = np.asarray(values, float)
    if v.size == 1:
        return np.array([v[0] / 1.5, v[0] * 1.5]) if log and v[0] > 0 else v[0] + np.array([-0.5, 0.5])
    if log and np.all(v > 0):
        lv = np.log(v)
        mid = 0.5 * (lv[1:] + lv[:-1])
        return np.exp(np.concatenate([[2 * lv[0] - mid[0]], mid, [2 * lv[-1] - mid[-1]]]))
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _grid(res, dim):
    for name, (dims, vals, attrs) in res.coords.items():
        if name == dim and dims == (dim,):
            return vals, attrs
    return np.arange(res.dims[dim]), {"axis_kind": "index"}


def _label(name, attrs):
    key = attrs.get("sweep_key")
    return f"{name} ({key})" if key and key != name else name


class _Agg:
    """Figures on their own Agg canvas (pyplot's interface for subplots/close), so that
    drawing changes no global matplotlib state (no backend switch, no figure registry)."""

    @staticmethod
    def subplots(nrow: int, ncol: int, figsize: tuple[float, float], squeeze: bool = True,
                 constrained_layout: bool = False) -> tuple[Any, Any]:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        fig = Figure(figsize=figsize, layout="constrained" if constrained_layout else None)
        FigureCanvasAgg(fig)
        return fig, fig.subplots(nrow, ncol, squeeze=squeeze)

    @staticmethod
    def close(fig: Any) -> None:
        """Nothing to release: the figure is not registered anywhere."""


def plot_sweep(path: Union[str, os.PathLike[str]], out_dir: Union[str, os.PathLike[str]],
               observables: Optional[Sequence[str]] = None) -> list[str]:
    """Write one PNG per observable (and a caption .txt beside each); returns the paths."""
    plt = _Agg
    res = read_results(path)
    os.makedirs(out_dir, exist_ok=True)
    numeric = [k for k in res.observables
               if np.issubdtype(np.asarray(res.variables[k]).dtype, np.number)]
    for k in observables or ():
        if k not in numeric:
            import difflib
            close = difflib.get_close_matches(k, numeric, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"{path}: no observable {k!r}{hint} (recorded: {', '.join(numeric)})")
    names = list(observables) if observables else numeric
    dims = list(res.dims)
    grid_dims = [d for d in dims if _grid(res, d)[1].get("axis_kind") == "grid" and res.dims[d] > 1]
    other = [d for d in dims if d not in grid_dims and res.dims[d] > 1
             and _grid(res, d)[1].get("axis_kind") in ("zip", "sample")]
    failed = np.vectorize(lambda s: str(s).startswith("failed"))(res.status) if res.status.size \
        else np.zeros(res.status.shape, bool)
    paths: list[str] = []
    for name in names:
        data = np.asarray(res.variables[name], float)
        fig_path: Optional[str] = os.path.join(out_dir, f"{name}.png")
        if other:
            caption = _scatter(plt, res, name, data, other, fig_path)
        elif not grid_dims:
            caption = f"{name}: a single case, {data.reshape(-1)[0]:.6g}; nothing to plot"
            fig_path = None
        else:
            caption = _slices(plt, res, name, data, dims, grid_dims, failed, fig_path)
        txt = os.path.join(out_dir, f"{name}.txt")
        with open(txt, "w") as fh:
            fh.write(caption + "\n")
        if fig_path:
            paths.append(fig_path)
        paths.append(txt)
    return paths


def _slices(plt, res, name, data, dims, grid_dims, failed, fig_path):
    from matplotlib.colors import LogNorm
    axes = sorted(grid_dims, key=lambda d: (res.dims[d], dims.index(d)))[-2:]
    axes = sorted(axes, key=dims.index)
    facet = [d for d in grid_dims if d not in axes]
    # collapse size-1 dims and order as (facets..., axes...)
    keep = facet + axes
    sel = tuple(slice(None) if d in keep else 0 for d in dims)
    order = [[d for d in dims if d in keep].index(d) for d in keep]
    arr = np.transpose(data[sel], order)
    bad = np.transpose(failed[sel], order)
    combos = list(itertools.product(*[range(res.dims[d]) for d in facet]))
    cut = len(combos) > MAX_PANELS
    combos = combos[:MAX_PANELS]
    deviation = name.endswith("_deviation") and not name.startswith("tip_phase")
    n = len(combos)
    ncol = int(np.ceil(np.sqrt(n))) if len(facet) != 2 else res.dims[facet[-1]]
    ncol = min(ncol, n)
    nrow = int(np.ceil(n / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(3.6 * ncol + 1.2, 3.0 * nrow + 0.6),
                            squeeze=False, constrained_layout=True)
    finite = arr[np.isfinite(arr)]
    if deviation:
        mag = np.abs(finite[finite != 0])
        lo = max(float(mag.min()) if mag.size else 1e-4, 1e-6)
        hi = max(float(mag.max()) if mag.size else 1.0, lo * 10)
        norm = LogNorm(lo, hi)
    else:
        vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    x_vals, x_attrs = _grid(res, axes[-1])
    im = None
    for k, combo in enumerate(combos):
        ax = axs[k // ncol][k % ncol]
        a = arr[combo]
        b = bad[combo]
        title = ", ".join(f"{d} = {_fmt(_grid(res, d)[0][i])}" for d, i in zip(facet, combo))
        if len(axes) == 1:
            ax.plot(x_vals, np.abs(a) if deviation else a, "o-", ms=3)
            if b.any():
                ax.plot(np.asarray(x_vals)[b], np.zeros(b.sum()) if not deviation else
                        np.full(b.sum(), np.nan), "rx")
            if deviation:
                ax.set_yscale("log")
                for lvl in DEVIATION_LEVELS:
                    ax.axhline(lvl, color="grey", ls=":" if lvl < 0.05 else "--", lw=0.8)
            _axis(ax.set_xscale, x_attrs, x_vals)
            ax.set_xlabel(_label(axes[-1], x_attrs))
            ax.set_ylabel(f"|{name}|" if deviation else name)
        else:
            y_vals, y_attrs = _grid(res, axes[0])
            X, Y = np.meshgrid(np.asarray(x_vals, float), np.asarray(y_vals, float))
            XE, YE = np.meshgrid(cell_edges(x_vals, x_attrs.get("spacing") == "log"),
                                 cell_edges(y_vals, y_attrs.get("spacing") == "log"))
            if deviation:
                m = np.ma.masked_invalid(np.where(np.abs(a) > 0, np.abs(a), np.nan))
                im = ax.pcolormesh(XE, YE, m, norm=norm, cmap="viridis")
                if np.isfinite(m.filled(np.nan)).sum() >= 4 and min(a.shape) > 1:
                    cs = ax.contour(X, Y, np.log10(m.filled(np.nan)),
                                    levels=list(np.log10(DEVIATION_LEVELS)),
                                    colors=["white", "red"], linewidths=1.2)
                    ax.clabel(cs, fmt={lv: f"{10 ** lv * 100:g} %" for lv in cs.levels}, fontsize=7)
            else:
                m = np.ma.masked_invalid(a)
                im = ax.pcolormesh(XE, YE, m, vmin=vmin, vmax=vmax, cmap="viridis")
                if np.isfinite(a).sum() >= 4 and vmax > vmin and min(a.shape) > 1:
                    cs = ax.contour(X, Y, a, levels=6, colors="k", linewidths=0.5)
                    ax.clabel(cs, fontsize=6)
            if b.any():
                ax.plot(X[b], Y[b], "rx", ms=5)
            _axis(ax.set_xscale, x_attrs, x_vals)
            _axis(ax.set_yscale, y_attrs, y_vals)
            ax.set_xlabel(_label(axes[-1], x_attrs))
            ax.set_ylabel(_label(axes[0], y_attrs))
        ax.set_title(title, fontsize=8)
    for k in range(n, nrow * ncol):
        axs[k // ncol][k % ncol].set_visible(False)
    if im is not None:
        fig.colorbar(im, ax=axs, shrink=0.8,
                     label=f"|{name}|" if deviation else name)
    fig.suptitle(f"{name}: {res.attrs.get('title', '')}", fontsize=10)
    fig.savefig(fig_path, dpi=110)
    plt.close(fig)
    caption = (f"{name} ({_describe(res, name)}) over {' x '.join(axes)}"
               + (f", one panel per {', '.join(facet)}" if facet else "")
               + (f"; only the first {MAX_PANELS} panels drawn" if cut else "")
               + (f"; log10 |deviation| with the 1 % (white) and 10 % (red) contours" if deviation and len(axes) == 2 else "")
               + f"; {int(bad.sum())} failed cases marked x.")
    return caption


def _scatter(plt, res, name, data, other, fig_path):
    keys = [(c, v) for c, (d, v, a) in res.coords.items() if d == (other[0],) and c != other[0]]
    fig, axs = plt.subplots(1, len(keys), figsize=(4 * len(keys), 3.4), squeeze=False,
                            constrained_layout=True)
    flat = np.moveaxis(data, list(res.dims).index(other[0]), -1).reshape(-1, res.dims[other[0]])
    for ax, (c, v) in zip(axs[0], keys):
        for row in flat:
            ax.plot(v, row, ".", ms=4)
        ax.set_xlabel(c)
        ax.set_ylabel(name)
        _axis(ax.set_xscale, res.coords[c][2])
    fig.savefig(fig_path, dpi=110)
    plt.close(fig)
    return f"{name} ({_describe(res, name)}) against the keys of the {other[0]} dimension."


def _describe(res, name):
    return describe(name)


def _axis(setter, attrs, values=None):
    """Log scale for log-spaced axes; ticks at the computed values when there are few."""
    if attrs.get("spacing") == "log":
        setter("log")
        ax = setter.__self__
        if values is not None and len(values) <= 10:
            from matplotlib.ticker import NullFormatter, NullLocator
            axis = ax.xaxis if setter.__name__ == "set_xscale" else ax.yaxis
            axis.set_major_locator(matplotlib_fixed(values))
            axis.set_major_formatter(matplotlib_labels(values))
            axis.set_minor_locator(NullLocator())
            axis.set_minor_formatter(NullFormatter())


def matplotlib_fixed(values: Sequence[float]) -> Any:
    """A matplotlib FixedLocator: ticks at ``values`` (the swept values of an axis)."""
    from matplotlib.ticker import FixedLocator
    return FixedLocator([float(v) for v in values])


def matplotlib_labels(values: Sequence[float]) -> Any:
    """A matplotlib FixedFormatter: the ticks of :func:`matplotlib_fixed` labelled by ``values``."""
    from matplotlib.ticker import FixedFormatter
    return FixedFormatter([f"{float(v):.3g}" for v in values])


def _fmt(v):
    return f"{v:g}" if isinstance(v, (int, float, np.floating, np.integer)) else str(v)
