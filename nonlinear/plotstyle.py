"""House style of every counterbend picture (paper figures, trajectory sheets, movies):
one colour map per quantity, figure size and resolution, captions beside the PNGs.

Matplotlib is imported inside the helpers (Agg canvas, no pyplot), so importing this
module does not load it.
"""
from __future__ import annotations

import pathlib
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:          # matplotlib loads only when a picture is drawn
    from matplotlib.axes import Axes
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Colormap, Normalize
    from matplotlib.figure import Figure

__all__ = ["COLORMAPS", "DPI", "colored_line", "colormap", "gamma_colors", "new_figure",
           "pi_label", "save", "time_colors"]

DPI = 150


def pi_label(x: float, denominator: int = 8) -> str:
    """``x`` (a multiple of pi) as ``0``, ``π/4``, ``3π/4``, ``π`` ..."""
    f = Fraction(float(x) / np.pi).limit_denominator(denominator)
    if f == 0:
        return "0"
    num, den = f.numerator, f.denominator
    sign = "−" if num < 0 else ""
    num = abs(num)
    head = "π" if num == 1 else f"{num}π"
    return sign + (head if den == 1 else f"{head}/{den}")


#: one colour map per quantity, in every figure (paper figures, trajectory sheets, movies)
COLORMAPS = {
    "sliding": "cividis",       # Delta/a
    "wave_speed": "viridis",    # v_p = 1/Phi'
    "time": "plasma",           # order of snapshots (line colours)
    "length": "magma",          # bundle length L (line colours)
    "gamma": "cool",            # basal compliance gamma (line colours)
    "signed": "RdBu_r",         # fields centred at 0: theta(s,t), curvature, sign map of Upsilon_x
}


def colormap(quantity: str) -> Colormap:
    """The colour map of a quantity (:data:`COLORMAPS`)."""
    from matplotlib import colormaps
    return colormaps[COLORMAPS[quantity]]


def new_figure(size: tuple[float, float]) -> Figure:
    """A constrained-layout Agg figure of ``size`` (inches) at :data:`DPI` (no pyplot)."""
    from matplotlib.figure import Figure
    return Figure(figsize=size, dpi=DPI, layout="constrained")


def colored_line(ax: Axes, x: ArrayLike, y: ArrayLike, c: ArrayLike, cmap: Colormap | str,
                 norm: Normalize, lw: float = 2.5, **kw: Any) -> LineCollection:
    """A line through ``(x, y)`` coloured by ``c`` (segment midpoints); returns the collection."""
    from matplotlib.collections import LineCollection
    pts = np.column_stack([x, y]).reshape(-1, 1, 2)
    segs = np.concatenate([pts[:-1], pts[1:]], axis=1)
    lc = LineCollection(list(segs), cmap=cmap, norm=norm, linewidths=lw, capstyle="round", **kw)
    lc.set_array(0.5 * (np.asarray(c)[:-1] + np.asarray(c)[1:]))
    ax.add_collection(lc)
    return lc


def save(fig: Figure, out_dir: pathlib.Path, name: str, caption: str) -> list[pathlib.Path]:
    """Write ``out_dir/name.png`` and its caption ``out_dir/name.txt``; returns both paths."""
    png = out_dir / f"{name}.png"
    txt = out_dir / f"{name}.txt"
    fig.savefig(png, dpi=DPI)
    txt.write_text(caption.strip() + "\n", encoding="utf-8")
    return [png, txt]


def gamma_colors(n: int) -> list[tuple[float, float, float, float]]:
    """``n`` colours of the gamma colour map, one per gamma value."""
    return [colormap("gamma")(v) for v in np.linspace(0.0, 0.9, n)]


def time_colors(n: int) -> list[tuple[float, float, float, float]]:
    """``n`` colours of the time colour map, early to late."""
    return [colormap("time")(v) for v in np.linspace(0.0, 0.85, n)]


# the names the figure modules used when these helpers lived in validation/paper_figures
_pi_label, _new_figure, _colored_line, _save = pi_label, new_figure, colored_line, save
_gamma_colors, _time_colors = gamma_colors, time_colors
