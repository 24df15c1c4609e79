"""Pictures of a trajectory: figure sheets (``plot_trajectory``) and a movie (``animate``).

    plot_trajectory("run.h5", "plots")          # -> [run_waveform.png, run_waveform.txt, ...]
    animate("run.h5", "run.mp4", scale=0.02)     # -> (Path("run.gif"), "GIF (no ffmpeg ...)")

``source`` is a trajectory file (read by :func:`counterbend.nonlinear.h5md.load`) or a
:class:`SimulationResult`.  A file that is not a counterbend trajectory raises
:class:`~counterbend.nonlinear.h5md.NotATrajectory` (a ``ValueError``).

Sheets written by :func:`plot_trajectory` (150-dpi PNG, each with a ``.txt`` caption, in
the house style of :mod:`counterbend.nonlinear.plotstyle`, shared with the paper figures):

* ``<stem>_waveform`` - periodic scenes (actuation, transverse): snapshots over the last
  period; relaxation: log-spaced snapshots; probe: the equilibrium with the force arrow.
  The bundle is coloured by the sliding Delta/a (cividis), beside theta(s) and Delta/a(s).
* ``<stem>_kymographs`` - theta(s, t) and the joint curvature (theta_{i+1} - theta_i)/h,
  diverging colour map centred at 0 with zero contours (the sign survives greyscale).
* ``<stem>_timeseries`` - energies, fluid force and torque, tip angle against time;
  observables not saved in the run are listed in the figure instead of drawn.

A frame field declared with ``plot="kymograph"`` or ``plot="timeseries"``
(:class:`~counterbend.nonlinear.fields.FrameField`) gets a panel of its own on that sheet;
what a scene draws differently (snapshot times, the base, a load, a head) its scene says
(the picture attributes of :class:`~counterbend.nonlinear.scenes.Scene`).

Matplotlib is imported inside the functions (Agg canvas, no pyplot), so importing this
module costs nothing.
"""
from __future__ import annotations

import math
import os
import pathlib
from typing import Optional, Union

import numpy as np

from counterbend.linear.checks import number_text

from . import plotstyle
from .fields import frame_fields, frame_groups
from .h5md import NotATrajectory, load
from .result import SimulationResult
from .scenes import Scene, scene_classes
from .units import driven, scales, unit_string

__all__ = ["SHEETS", "animate", "plot_trajectory"]
#: sheet names written by plot_trajectory, in order
SHEETS = ("waveform", "kymographs", "timeseries")

#: default drawn half-spacing of the two filaments in the movie (units of L)
DEFAULT_SCALE = 0.02

_TWO_PI = 2.0 * math.pi
#: snapshots of the approach drawn beside a static equilibrium (Scene.waveform "equilibrium")
APPROACH_FRAMES = 5
#: the base point's marker label
_BASE_LABEL = {"s": "clamped base", "o": "pinned base"}


# ----------------------------------------------------------------------------- input
class _Run:
    """A SimulationResult plus what the pictures need to know about it."""

    def __init__(self, res, stem, kind, unit_text):
        self.res = res
        self.stem = stem
        self.kind = kind                 # the scene's kind ("actuation", ...) or None
        self.unit = unit_text            # "1/ω" or "ζ⊥L⁴/E"
        self.t = np.asarray(res.t, float)
        self.theta = np.asarray(res.theta, float)
        self.N = int(res.N)
        self.h = res.h                   # segment lengths (N,) (graded grids too)
        self.d = 0.5 * (self.h[:-1] + self.h[1:])     # joint spacings: curvature = dtheta/d
        self.reconstructed = res.positions is None
        self.positions = (np.asarray(res.positions, float) if res.positions is not None
                          else self._positions_from_theta())
        self.sliding = None if res.sliding is None else np.asarray(res.sliding, float)
        # the swimmer's head: centre (F, 2), angle (F,), outline size (semi-axes)
        self.head = None if res.head_position is None else np.asarray(res.head_position, float)[:, 0]
        self.head_angle = (None if res.head_orientation is None
                           else np.asarray(res.head_orientation, float)[:, 0])
        sc = res.scene
        self.head_axes = sc.head_axes() if self.head is not None and sc is not None else (0.0, 0.0)
        self.units = None                # physical unit system of the axes (set_units)
        self.scales = None

    def time_text(self, t):
        """A frame time for a legend, in the axes' units."""
        return _fmt_t(t * self.scales["time"]) if self.units else _fmt_t(t)

    def quantity_text(self, value, quantity):
        """A value in simulator units as text in the axes' units (with the unit)."""
        if self.units is None:
            return f"{value:.3g}"
        return f"{value * self.scales[quantity]:.3g} {_unit_text(quantity, self.units)}"

    def time_unit_text(self):
        return "s" if self.units else f"units of {self.unit}"

    def set_units(self, units):
        """Label the axes in a physical unit system ("SI", "um-s-pN"); needs the run's
        dimensional inputs."""
        if units is None:
            return
        if not self.res.params.dimensional:
            raise ValueError(f"units={units!r} needs a run with dimensional inputs "
                             "([bundle.dimensional] or BundleParameters.from_dimensional)")
        self.scales = scales(self.res.params.dimensional, self.unit == "1/ω", units)
        self.units = units

    @property
    def scene(self):
        return self.res.scene

    @property
    def look(self) -> type[Scene]:
        """The scene class whose pictures these are (its class attributes say how to draw
        them; the file's kind when the scene itself could not be restored)."""
        if self.scene is not None:
            return type(self.scene)
        return scene_classes().get(self.kind or "", Scene)

    @property
    def periodic(self):
        return self.look.beats

    def _positions_from_theta(self):
        """Joints r_j = r_0 + sum_{i<j} h_i t_i (exact: the chain is inextensible)."""
        F = self.t.size
        r0 = np.zeros((F, 2))
        sc = self.scene
        if sc is not None:
            r0 = np.asarray(sc.base_path(self.t), float)        # e.g. (0, A sin t)
        tang = np.stack([np.cos(self.theta), np.sin(self.theta)], axis=-1)
        pos = np.concatenate([np.zeros((F, 1, 2)), np.cumsum(self.h[:, None] * tang, axis=1)], axis=1)
        return pos + r0[:, None, :]

    def missing(self):
        """Names of the per-frame observables this run did not save."""
        r = self.res
        return [name for name, group in frame_groups().items() if group.selectable
                and all(getattr(r, f.name) is None for f in group.fields)]

    def title(self):
        p = self.res.params
        needs = getattr(self.scene, "needs", None) or (("mu", "gamma", "Sp", "drag_ratio")
                                                       if self.periodic else ("mu", "gamma", "drag_ratio"))
        parts = [f"μ = {p.mu:g}", f"γ = {p.gamma:g}"]
        if "Sp" in needs:
            parts.append(f"Sp = {p.Sp:g}")
        parts.append(f"ζ∥/ζ⊥ = {p.drag_ratio:g}")
        drive = self.scene.plot_title() if self.scene is not None else ""
        if drive:
            parts.append(drive)
        parts.append(f"N = {self.N}")
        st = str(self.res.status)
        status = "" if st == "complete" else f"  [{st.split(',')[0][:60]}]"
        return f"{self.kind or 'trajectory'}: " + ", ".join(parts) + status

    def tlabel(self):
        return f"time t  (units of {self.unit})"


def _load(source):
    """(_Run) from a path or a SimulationResult; clear ValueError otherwise."""

    kind_file = unit_file = None
    if isinstance(source, SimulationResult):
        res = source
        info = getattr(res, "file_info", None) or {}
        stem = pathlib.Path(info["path"]).stem if info.get("path") else "trajectory"
    elif isinstance(source, (str, os.PathLike)):
        path = pathlib.Path(source)
        if path.is_dir():
            raise NotATrajectory(f"{path}: is a directory, not a counterbend trajectory file")
        res = load(path)               # raises NotATrajectory for anything else
        stem = path.stem
        try:                           # the scene may be unrestorable (callable field)
            import h5py
            with h5py.File(path, "r", swmr=True) as f:
                kind_file = str(f["parameters"].attrs.get("scene_kind", "")) or None
                unit_file = str(f["counterbend"].attrs.get("time_unit", "")) or None
        except (OSError, KeyError):
            pass
    else:
        raise ValueError(f"source must be a trajectory file path or a SimulationResult, "
                         f"got {type(source).__name__}")
    if res.theta is None or np.asarray(res.theta).ndim != 2 or np.asarray(res.t).size == 0:
        raise NotATrajectory(f"{stem}: the trajectory holds no frames")
    scene = res.scene
    kind = getattr(scene, "kind", None) or kind_file
    if scene is not None:
        periodic_unit = "Sp" in scene.needs
    elif unit_file is not None:
        periodic_unit = unit_file.startswith("1/")
    else:
        cls = scene_classes().get(kind or "")
        periodic_unit = cls is not None and driven(cls)
    unit = "1/ω" if periodic_unit else "ζ⊥L⁴/E"
    return _Run(res, stem, kind, unit)


# ----------------------------------------------------------------------------- helpers
def _style():
    """The house style (shared with the paper figures)."""
    return plotstyle


def _snapshot_frames(run, n=8):
    """Frame indices of the waveform snapshots."""
    t = run.t
    F = t.size
    if F <= n:
        return np.arange(F)
    if run.periodic:
        t_end = t[-1]
        t0 = max(t[0], t_end - _TWO_PI)
        if t_end - t[0] >= _TWO_PI * (1 - 1e-9):
            targets = t0 + _TWO_PI * np.arange(n) / n            # one period, end excluded
        else:
            targets = np.linspace(t[0], t_end, n)
    elif run.look.waveform == "equilibrium":
        targets = np.linspace(t[0], t[-1], min(n, APPROACH_FRAMES))
    else:                                                        # relaxation: log-spaced
        pos = t[t > t[0]]
        if pos.size == 0:
            return np.array([0])
        targets = np.concatenate([[t[0]], np.geomspace(pos[0] - t[0], t[-1] - t[0], n - 1) + t[0]])
    idx = np.unique([int(np.argmin(np.abs(t - x))) for x in targets])
    return idx


def _snapshot_shortfall(run, idx, n=8):
    """Why the waveform shows fewer than ``n`` snapshots (None when it shows them all, or
    when the scene asks for fewer: a static equilibrium draws at most APPROACH_FRAMES frames
    of its approach)."""
    t = run.t
    want = min(n, t.size) if run.look.waveform != "equilibrium" else min(APPROACH_FRAMES, t.size)
    if len(idx) >= want:
        return None
    if t.size <= n:
        return f"only {t.size} frames saved"
    dt = float(np.median(np.diff(t))) if t.size > 1 else math.nan
    if run.periodic:
        need = _TWO_PI / n
        return (f"only {len(idx)} of {n} snapshots: frames {_fmt_t(dt)} apart, coarser than "
                f"period/{n} = {_fmt_t(need)} ({run.unit}); for all {n} save [output] "
                f"interval <= {_fmt_t(need)}")
    return (f"only {len(idx)} of {want} snapshots: the {t.size} saved frames ({_fmt_t(dt)} "
            "apart) do not resolve the snapshot times; save more frames")


def _head_outline(centre, phi, axes, n=48):
    """(n, 2) outline of the head: an ellipse of semi-axes ``axes`` along/across phi."""
    a, b = axes
    u = np.linspace(0.0, 2.0 * math.pi, n)
    c, s = math.cos(phi), math.sin(phi)
    x, y = a * np.cos(u), b * np.sin(u)
    return np.stack([centre[0] + c * x - s * y, centre[1] + s * x + c * y], axis=1)


def _draw_head_and_path(ax, run, frames):
    """The swimmer's head at ``frames`` (filled ellipses) and its path (every frame);
    returns the points drawn (for the axis limits)."""
    ax.plot(run.head[:, 0], run.head[:, 1], color="C3", lw=1.4, zorder=5, label="head path")
    pts = [run.head]
    for i in frames:
        if run.head_axes[0] > 0:
            xy = _head_outline(run.head[i], run.head_angle[i], run.head_axes)
            ax.fill(xy[:, 0], xy[:, 1], fc="0.55", ec="k", lw=0.6, alpha=0.35, zorder=4)
            pts.append(xy)
        else:
            ax.plot(*run.head[i], "o", color="k", ms=3, zorder=4)
    return np.concatenate(pts)


def _sym_norm(values):
    from matplotlib.colors import Normalize
    vmax = float(np.nanmax(np.abs(values))) if np.size(values) else 0.0
    if not (vmax > 0 and math.isfinite(vmax)):
        vmax = 1.0
    return Normalize(-vmax, vmax)


def _fmt_t(x):
    if x == 0:
        return "0"
    if abs(x) < 1e-2 or abs(x) >= 1e4:
        return f"{x:.2e}"
    return f"{x:.3g}"


#: axis labels in simulator units -> (quantity, label in physical units with {u} for the unit)
_PHYSICAL_LABELS = {
    "x  (units of L)": ("length", "x  ({u})"),
    "y  (units of L)": ("length", "y  ({u})"),
    "s  (units of L)": ("length", "s  ({u})"),
    "curvature  (rad/L)": ("curvature", "curvature  (rad {u})"),
    "elastic energy  (units of E/L)": ("energy", "elastic energy  ({u})"),
    "fluid force on bundle  (units of E/L²)": ("force", "fluid force on bundle  ({u})"),
    "fluid torque about the base  (units of E/L)": ("torque", "fluid torque about the base  ({u})"),
    "sliding Δ/a  (dimensionless)": ("sliding", "sliding Δ  ({u})"),
}


def _unit_text(quantity, units):
    q = "length" if quantity == "sliding" else quantity
    return unit_string(q, units).replace("um", "µm")


def _physical_axes(fig, run):
    """Relabel every axis in simulator units into ``run.units`` (ticks at round physical
    values; the data stay in simulator units, so every panel converts the same way)."""
    from matplotlib.ticker import FuncFormatter, Locator, MaxNLocator

    class _Scaled(Locator):
        def __init__(self, scale):
            self.scale, self.inner = scale, MaxNLocator(nbins="auto", steps=[1, 2, 2.5, 5, 10])

        def __call__(self):
            lo, hi = self.axis.get_view_interval()
            return self.tick_values(lo, hi)

        def tick_values(self, vmin, vmax):
            return np.asarray(self.inner.tick_values(vmin * self.scale, vmax * self.scale)) / self.scale

    tlabel = run.tlabel()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            label = axis.get_label().get_text()
            if label == tlabel:
                q, new = "time", "time t  ({u})"
            elif label in _PHYSICAL_LABELS:
                q, new = _PHYSICAL_LABELS[label]
            else:
                continue
            sc = run.scales[q]
            if q == "curvature":
                new = new.replace("rad {u}", "rad/" + _unit_text("length", run.units))
            else:
                new = new.replace("{u}", _unit_text(q, run.units))
            axis.set_label_text(new)
            if axis.get_scale() == "linear":
                axis.set_major_locator(_Scaled(sc))
            axis.set_major_formatter(FuncFormatter(lambda v, pos, sc=sc: f"{v * sc:.4g}"))


def _title(fig, run, note=None):
    """Suptitle with the parameters, and a smaller second line for notes (and, with
    physical units, the axes relabelled: the last step before a sheet is saved)."""
    if run.units is not None:
        _physical_axes(fig, run)
        extra = (f"axes in {run.units}: L = {run.scales['length']:.4g} "
                 f"{_unit_text('length', run.units)}, time unit = {run.scales['time']:.4g} s")
        note = f"{note}; {extra}" if note else extra
    text = run.title()
    if note:
        text += "\n" + note
    fig.suptitle(text, fontsize=11 if not note else 10)


def _legend_top(ax, ncol=2, room=0.28, log=False):
    """Legend in a band of head room added above the curves (so it covers none)."""
    lo, hi = ax.get_ylim()
    if log:
        ax.set_ylim(lo, hi * (hi / lo) ** room)
    else:
        ax.set_ylim(lo, hi + room * (hi - lo))
    ax.legend(fontsize=8, loc="upper center", ncol=ncol, framealpha=0.9)


def _segment_line(ax, xy, values, cmap, norm, lw=2.5, **kw):
    """The chain through the joints ``xy`` (N+1, 2), segment i coloured by ``values[i]``."""
    from matplotlib.collections import LineCollection
    lc = LineCollection(_segments(np.asarray(xy, float)), cmap=cmap, norm=norm, linewidths=lw,
                        capstyle="round", **kw)
    lc.set_array(np.asarray(values, float))
    ax.add_collection(lc)
    return lc


def _equal_limits(ax, xy, pad=0.06):
    """Equal aspect, data limits covering ``xy`` (..., 2) with a margin."""
    x, y = np.asarray(xy)[..., 0], np.asarray(xy)[..., 1]
    xmin, xmax, ymin, ymax = np.nanmin(x), np.nanmax(x), np.nanmin(y), np.nanmax(y)
    span = max(xmax - xmin, ymax - ymin, 0.1)
    ax.set_aspect("equal", adjustable="datalim")
    ax.update_datalim([(xmin - pad * span, ymin - pad * span), (xmax + pad * span, ymax + pad * span)])
    ax.margins(0)
    ax.autoscale_view()


# ----------------------------------------------------------------------------- sheet 1
def _sheet_waveform(run, out_dir):
    pf = _style()
    probe = run.look.waveform == "equilibrium"     # the static state, not snapshots
    load = run.scene.point_load() if run.scene is not None else None
    idx = _snapshot_frames(run)
    shortfall = _snapshot_shortfall(run, idx)
    t = run.t
    pos = run.positions[idx]
    th = run.theta[idx]
    sl = run.sliding[idx] if run.sliding is not None else None
    s = run.res.s
    sj = run.res.s_joints
    eq = {}
    if probe:
        so = run.res.scene_output
        if "equilibrium_positions" in so:
            eq["pos"] = np.asarray(so["equilibrium_positions"], float)
            eq["theta"] = np.asarray(so["equilibrium_theta"], float)
            eq["sliding"] = np.asarray(so["equilibrium_sliding"], float)
            eq["kappa"] = np.asarray(so["curvature"], float)
            eq["flips"] = np.atleast_1d(np.asarray(so.get("curvature_sign_changes", []), float))
            eq["load"] = np.asarray(so["load_point"], float) if "load_point" in so else None
        else:                      # no analysis (e.g. killed run): use the last frame
            eq = {"pos": run.positions[-1], "theta": run.theta[-1],
                  "sliding": run.sliding[-1] if run.sliding is not None else None,
                  "kappa": np.diff(run.theta[-1]) / run.d, "flips": np.array([]), "load": None}

    fig = pf._new_figure((11.0, 8.6))
    axs = fig.subplot_mosaic([["a", "a"], ["b", "c"]], height_ratios=[1.45, 1.0])
    cmap = _style().colormap("sliding")
    tcols = pf._time_colors(len(idx))
    notes = [shortfall] if shortfall else []

    # (a) the bundle in the plane
    ax = axs["a"]
    lc = None
    if probe:
        for k in range(len(idx)):
            ax.plot(pos[k, :, 0], pos[k, :, 1], color="0.75", lw=1.0, ls="--", zorder=1,
                    label="frames of the approach" if k == 0 else None)
        p_eq, sl_eq = eq["pos"], eq["sliding"]
        if sl_eq is not None:
            norm = _sym_norm(sl_eq)
            ax.plot(p_eq[:, 0], p_eq[:, 1], color="k", lw=4.4, solid_capstyle="round", zorder=2)
            lc = _segment_line(ax, p_eq, sl_eq, cmap, norm, lw=3.0, zorder=3)
        else:
            ax.plot(p_eq[:, 0], p_eq[:, 1], color="k", lw=2.5, zorder=3)
        load_pt = eq.get("load")
        if load_pt is None and load is not None:
            load_pt = np.array([np.interp(load[1], sj, p_eq[:, 0]),
                                np.interp(load[1], sj, p_eq[:, 1])])
        if load is not None and load_pt is not None and math.hypot(*load[0]) > 0:
            f = np.asarray(load[0], float)
            d = 0.25 * f / np.hypot(*f)
            ax.annotate("", xy=load_pt + d, xytext=load_pt, zorder=4,
                        arrowprops=dict(arrowstyle="-|>", color="C3", lw=2.0, mutation_scale=16))
            ax.plot(*load_pt, "o", color="C3", ms=5, zorder=5)
            ftxt = f"F = ({f[0]:g}, {f[1]:g}) E/L²\nat s_p = {load[1]:g}"
            if run.units is not None:
                ftxt = (f"F = ({run.quantity_text(f[0], 'force')}, {run.quantity_text(f[1], 'force')})"
                        f"\nat s_p = {run.quantity_text(load[1], 'length')}")
            ax.annotate(ftxt,
                        load_pt + d, xytext=(8, -4), textcoords="offset points", fontsize=8,
                        color="C3", va="top")
            allpts = np.concatenate([pos.reshape(-1, 2), p_eq, (load_pt + d)[None]])
        else:
            allpts = np.concatenate([pos.reshape(-1, 2), p_eq])
        marker = run.look.base_marker
        ax.plot([0], [0], marker, color="k", ms=6, zorder=5, label=_BASE_LABEL.get(marker, "base"))
        ax.legend(fontsize=8, loc="best")
        _equal_limits(ax, allpts)
        ax.set_title("(a) static equilibrium" + (", colour Δ/a" if sl_eq is not None else ""),
                     loc="left", fontsize=10)
    else:
        norm = _sym_norm(sl) if sl is not None else None
        for k in range(len(idx)):
            x, y = pos[k, :, 0], pos[k, :, 1]
            if sl is not None:
                ax.plot(x, y, color="k", lw=3.6, solid_capstyle="round", zorder=1)
                lc = _segment_line(ax, pos[k], sl[k], cmap, norm, lw=2.4, zorder=2)
            else:
                ax.plot(x, y, color=tcols[k], lw=2.0, zorder=2)
        # tip labels, skipping those that would sit on top of a previous one
        span = max(np.ptp(pos[..., 0]), np.ptp(pos[..., 1]), 0.1)
        placed = []
        for k in range(len(idx)):
            tip = pos[k, -1]
            if all(np.hypot(*(tip - q)) > 0.03 * span for q in placed):
                ax.annotate(f"{k + 1}", tip, xytext=(5, 0), textcoords="offset points",
                            va="center", fontsize=8)
                placed.append(tip)
        limit_pts = pos
        if run.look.moving_base:
            ax.plot(run.positions[:, 0, 0], run.positions[:, 0, 1], color="C3", lw=1.2,
                    zorder=3, label="base path")
            ax.legend(fontsize=8, loc="best")
        elif run.head is not None:
            limit_pts = np.concatenate([pos.reshape(-1, 2), _draw_head_and_path(ax, run, idx)])
            ax.legend(fontsize=8, loc="best")
            U = run.res.scene_output.get("swimming_speed")
            if U is not None:
                notes.append(f"swimming speed along the mean heading over the last beat U = "
                             f"{U:.4g} L ω (> 0: head first)")
        else:
            ax.plot([0], [0], run.look.base_marker, color="k", ms=5, zorder=4)
        _equal_limits(ax, limit_pts)
        what = run.look.snapshot_caption
        ax.set_title(f"(a) snapshots 1–{len(idx)} {what}"
                     + (", colour Δ/a" if sl is not None else ", colour time (sliding not saved)"),
                     loc="left", fontsize=10)
    if lc is not None:
        cb = fig.colorbar(lc, ax=ax, shrink=0.9, pad=0.01)
        cb.set_label("sliding Δ/a  (dimensionless)")
    ax.set_xlabel("x  (units of L)")
    ax.set_ylabel("y  (units of L)")
    ax.grid(color="0.92", lw=0.6)
    ax.set_axisbelow(True)
    if run.reconstructed:
        notes.append("positions were not saved: joints reconstructed from θ (r₀ + h Σ tᵢ)")

    # (b) theta(s); (c) sliding or curvature
    ax_b, ax_c = axs["b"], axs["c"]
    if probe:
        ax_b.plot(s, eq["theta"], color="k", lw=2.0, label="equilibrium")
        if len(idx) > 1:
            for k in range(len(idx) - 1):
                ax_b.plot(s, th[k], color="0.7", lw=1.0, ls="--",
                          label="approach frames" if k == 0 else None)
        ax_b.set_title("(b) tangent angle θ(s)", loc="left", fontsize=10)
        ax_c.plot(sj[1:-1], eq["kappa"], color="k", lw=2.0)
        ax_c.axhline(0, color="0.6", lw=0.7)
        if load is not None:
            for a_ in (ax_b, ax_c):
                a_.axvline(load[1], color="C3", lw=1.0, ls=":", label="s_p")
        for j, sf in enumerate(eq["flips"]):
            ax_c.axvline(sf, color="C0", lw=1.0, ls="--",
                         label="curvature sign change" if j == 0 else None)
        so = run.res.scene_output
        cbtxt = ""
        if "counterbend" in so:
            cbtxt = (f": counterbend {'yes' if so['counterbend'] else 'no'}"
                     f" (ratio {so.get('counterbend_ratio', float('nan')):.3g})")
        ax_c.set_title("(c) curvature (θᵢ₊₁ − θᵢ)/h" + cbtxt, loc="left", fontsize=10)
        ax_c.set_ylabel("curvature  (rad/L)")
        ax_c.legend(fontsize=8, loc="best")
        ax_b.legend(fontsize=8, loc="best")
    else:
        for k in range(len(idx)):
            ax_b.plot(s, th[k], color=tcols[k], lw=1.6, label=f"{k + 1}: t = {run.time_text(t[idx[k]])}")
        ax_b.set_title("(b) tangent angle θ(s) at the snapshots", loc="left", fontsize=10)
        if sl is not None:
            for k in range(len(idx)):
                ax_c.plot(s, sl[k], color=tcols[k], lw=1.6)
            ax_c.set_title("(c) sliding Δ/a(s) at the snapshots", loc="left", fontsize=10)
            ax_c.set_ylabel("sliding Δ/a  (dimensionless)")
        else:
            kap = np.diff(th, axis=1) / run.d
            for k in range(len(idx)):
                ax_c.plot(sj[1:-1], kap[k], color=tcols[k], lw=1.6)
            ax_c.set_title("(c) curvature (θᵢ₊₁ − θᵢ)/h (sliding not saved)", loc="left", fontsize=10)
            ax_c.set_ylabel("curvature  (rad/L)")
            notes.append("sliding was not saved")
        fig.legend(*ax_b.get_legend_handles_labels(), loc="outside lower center", fontsize=8,
                   ncol=min(len(idx), 5), title=f"snapshot k: time t ({run.time_unit_text()})",
                   title_fontsize=8)
        ax_c.axhline(0, color="0.8", lw=0.6, zorder=0)
    ax_b.set_ylabel("tangent angle θ  (rad)")
    for a_ in (ax_b, ax_c):
        a_.set_xlabel("s  (units of L)")
        a_.set_xlim(0, 1)
        a_.grid(color="0.92", lw=0.6)
        a_.set_axisbelow(True)
    _title(fig, run, "; ".join(notes))

    times = ", ".join(f"{k + 1}: {_fmt_t(t[i])}" for k, i in enumerate(idx))
    if probe:
        body = ("(a) The static equilibrium (polished by Newton's method when the run says so) drawn in the\n"
                "plane, coloured by the sliding Delta/a, with the lab-fixed force F drawn at the load point\n"
                "(arrow length fixed at 0.25 L, direction of F); dashed grey: the saved frames of the approach.\n"
                "(b) theta(s); (c) joint curvature with the probe position and the curvature sign changes.\n")
    else:
        body = (f"(a) The bundle at the snapshot times {times} (units of {run.unit}),\n"
                "coloured by the sliding Delta/a (basal part included); numbers at the tips name the snapshots.\n"
                "(b) tangent angle theta(s) and (c) " + ("sliding Delta/a(s)" if sl is not None else
                                                         "joint curvature") + " at the same times.\n")
    caption = (f"Waveform of {run.stem}. {run.title()}\n" + body +
               "Lengths in units of L, theta in rad, Delta/a dimensionless.\n" +
               ("Note: " + "; ".join(notes) + ".\n" if notes else ""))
    return pf._save(fig, out_dir, f"{run.stem}_waveform", caption)


# ----------------------------------------------------------------------------- sheet 2
def _edges(c):
    c = np.asarray(c, float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def _kymo(fig, ax, t, s, values, label, title, tlabel, logt=False):
    norm = _sym_norm(values)
    if logt:
        te = np.exp(_edges(np.log(t)))
        te[-1] = t[-1]
    else:
        te = _edges(t)
        if t.size > 1:
            te[0], te[-1] = t[0], t[-1]    # frames at the ends of the run: no overhang
    se = _edges(s)
    se[0], se[-1] = max(se[0], 0.0), min(se[-1], 1.0)
    m = ax.pcolormesh(te, se, values.T, cmap=_style().colormap("signed"), norm=norm, shading="flat",
                      rasterized=True)
    if t.size > 1 and s.size > 1 and np.nanmax(np.abs(values)) > 0:
        v = norm.vmax
        levels = [-0.5 * v, 0.0, 0.5 * v]
        ax.contour(t, s, values.T, levels=levels, colors="k", linewidths=[0.6, 0.9, 0.6],
                   linestyles=["dashed", "solid", "solid"])
    cb = fig.colorbar(m, ax=ax, pad=0.01)
    cb.set_label(label)
    cb.ax.axhline(0.0, color="k", lw=0.9)
    if logt:
        ax.set_xscale("log")
    ax.set_xlabel(tlabel)
    ax.set_ylabel("s  (units of L)")
    ax.set_title(title, loc="left", fontsize=10)
    return m


def _extra_fields(run, plot):
    """The recorded frame fields that ask for a panel of kind ``plot`` (their declaration's
    ``plot``, :mod:`.fields`, in declaration order; for kymographs also those the scene
    names, ``Scene.kymographs``, first)."""
    own = tuple(run.look.kymographs) if plot == "kymograph" else ()
    named = [f for f in frame_fields() if f.name in own and f.name in run.res.frames]
    return sorted(named, key=lambda f: own.index(f.name)) + [
        f for f in frame_fields() if f.plot == plot and f.name in run.res.frames
        and f.name not in own]


def _field_label(run, f):
    return f"{f.description}  ({f.unit(run.unit == '1/ω')})"


def _sheet_kymographs(run, out_dir):
    pf = _style()
    extra = _extra_fields(run, "kymograph")
    fig = pf._new_figure((11.0, 7.6 + 3.8 * len(extra)))
    axs = fig.subplot_mosaic([["a"], ["b"]] + [[f.name] for f in extra])
    t, s, theta = run.t, run.res.s, run.theta
    # relaxation: the decay is exponential, so a log time axis (frames at t > t0 only)
    logt = run.look.decays and np.count_nonzero(t > 0) >= 3 and t[0] >= 0
    note = ""
    if logt:
        keep = t > 0
        note = f"; log time axis: the frame at t = {_fmt_t(t[0])} is not drawn" if not keep.all() else ""
        t, theta = t[keep], theta[keep]
    if run.t.size < 10:
        note += f"; only {run.t.size} frames saved"
    sj = run.res.s_joints[1:-1]
    kap = np.diff(theta, axis=1) / run.d
    _kymo(fig, axs["a"], t, s, theta, "tangent angle θ  (rad)",
          "(a) tangent angle θ(s, t)", run.tlabel(), logt)
    _kymo(fig, axs["b"], t, sj, kap, "curvature  (rad/L)",
          "(b) curvature (θᵢ₊₁ − θᵢ)/h at the joints s = ih", run.tlabel(), logt)
    more = ""
    for k, f in enumerate(extra):            # the fields declared with plot="kymograph"
        values = np.asarray(run.res.frames[f.name], float)
        if logt:
            values = values[keep]
        at = s if f.dims == ("s",) else run.res.s_joints
        letter = "cdefghijklmnopqrstuvwxyz"[k]
        _kymo(fig, axs[f.name], t, at, values, _field_label(run, f), f"({letter}) {f.description}",
              run.tlabel(), logt)
        more += f"({letter}) {f.name}: {f.description}, {f.unit(run.unit == '1/ω')}.\n"
    if run.periodic and t[-1] - t[0] > _TWO_PI * (1 + 1e-9):
        for key in ["a", "b"] + [f.name for f in extra]:
            axs[key].axvline(t[-1] - _TWO_PI, color="k", lw=1.2, ls=":")
        axs["a"].annotate("last period", (t[-1] - _TWO_PI, 1.0), xytext=(4, -4),
                          textcoords="offset points", va="top", fontsize=8)
    _title(fig, run, "black contours at 0 (solid) and at ±½ of the colour range (negative dashed)" + note)
    caption = (f"Kymographs of {run.stem}. {run.title()}\n"
               f"(a) theta(s, t), rad, at the segment midpoints s_i; (b) the joint curvature\n"
               f"(theta_(i+1) - theta_i)/d_i at the joints s_i, i = 1..N-1 (uniform grid: d_i = h,\n"
               f"s_i = i h), rad/L. Time in units of {run.unit}\n"
               f"({run.t.size} frames). Diverging colour map centred at 0 (red > 0, blue < 0);\n"
               "black contours at 0 (solid) and at +-half the colour range (negative dashed).\n"
               + more
               + ("Dotted line: start of the last period.\n" if run.periodic else "")
               + (f"Log time axis{note}.\n" if logt else ""))
    return pf._save(fig, out_dir, f"{run.stem}_kymographs", caption)


# ----------------------------------------------------------------------------- sheet 3
def _sheet_timeseries(run, out_dir):
    pf = _style()
    r = run.res
    t = run.t
    have_e = r.energy_bending is not None
    have_f = r.fluid_force is not None
    panels = (["e"] if have_e else []) + (["f", "m"] if have_f else []) + ["a"]
    layout = {1: [["a"]], 2: [panels], 3: [["f", "m"], ["a", "a"]],
              4: [["e", "f"], ["m", "a"]]}[len(panels)]
    extra = _extra_fields(run, "timeseries")      # one full-width row each, at the bottom
    layout = layout + [[f.name] * len(layout[0]) for f in extra]
    width, height = (11.0, 7.6) if len(panels) > 2 else (11.0, 4.4)
    fig = pf._new_figure((width, height + 3.0 * len(extra)))
    axs = fig.subplot_mosaic(layout)
    notes = []
    letters = iter("abcdefghijklmnopqrstuvwxyz")
    relax = run.look.decays
    styles = ["-", "--", ":", "-."]
    mk = dict(marker="o", ms=3) if t.size < 30 else {}      # few frames: show the samples

    if have_e:
        ax = axs["e"]
        series = [("bending", np.asarray(r.energy_bending, float)),
                  ("sliding (cross-linkers)", np.asarray(r.energy_sliding, float)),
                  ("basal spring", np.asarray(r.energy_basal, float))]
        series.append(("total", sum(v for _, v in series)))
        zero = []
        for k, (name, v) in enumerate(series):
            if relax and not np.any(v > 0):
                zero.append(name)
                ax.plot([], [], ls="none", label=f"{name}: identically 0 (not drawn)")
                continue
            ax.plot(t, np.where(v > 0, v, np.nan) if relax else v, ls=styles[k],
                    color=["C0", "C1", "C2", "k"][k], lw=1.6 if name != "total" else 2.0, label=name, **mk)
        if relax:
            ax.set_yscale("log")
        _legend_top(ax, ncol=2, room=0.2 if relax else 0.28, log=relax)
        ax.set_ylabel("elastic energy  (units of E/L)")
        ax.set_title(f"({next(letters)}) elastic energies" + (" (log scale)" if relax else ""),
                     loc="left", fontsize=10)
    else:
        notes.append("energies not saved")

    if have_f:
        ax = axs["f"]
        ff = np.asarray(r.fluid_force, float)
        ax.plot(t, ff[:, 0], color="C0", lw=1.6, label="Fx", **mk)
        ax.plot(t, ff[:, 1], color="C1", lw=1.6, ls="--", label="Fy", **mk)
        ax.axhline(0, color="0.7", lw=0.6)
        ax.set_ylabel("fluid force on bundle  (units of E/L²)")
        mean = r.mean_fluid_force
        if run.periodic and mean is not None and np.all(np.isfinite(mean)):
            ax.axhline(float(mean[0]), color="C0", lw=1.0, ls=":",
                       label=f"mean Fx, last period = {run.quantity_text(float(mean[0]), 'force')}")
        _legend_top(ax, ncol=3)
        ttl = f"({next(letters)}) fluid force on the bundle"
        if run.periodic and r.upsilon_x is not None and np.isfinite(r.upsilon_x):
            ttl += f": Υx = {r.upsilon_x:.4g}"
            if run.units is not None and mean is not None:
                ttl += f" (mean Fx = {run.quantity_text(float(mean[0]), 'force')})"
        ax.set_title(ttl, loc="left", fontsize=10)
        ax2 = axs["m"]
        ax2.plot(t, np.asarray(r.fluid_torque, float), color="C4", lw=1.6, **mk)
        ax2.axhline(0, color="0.7", lw=0.6)
        ax2.set_ylabel("fluid torque about the base  (units of E/L)")
        ax2.set_title(f"({next(letters)}) fluid torque on the bundle", loc="left", fontsize=10)
    else:
        notes.append("fluid force/torque not saved")

    ax = axs["a"]
    ax.plot(t, run.theta[:, -1], color="k", lw=1.8, label=f"tip segment θ_N (s = {r.s[-1]:.3g})", **mk)
    ax.plot(t, run.theta[:, 0], color="0.55", lw=1.4, ls="--", label=f"first segment θ₁ (s = {r.s[0]:.3g})",
            **mk)
    ax.axhline(0, color="0.8", lw=0.6)
    ax.set_ylabel("tangent angle θ  (rad)")
    _legend_top(ax, ncol=2)
    ax.set_title(f"({next(letters)}) end angles", loc="left", fontsize=10)

    more = ""
    for f in extra:                          # the fields declared with plot="timeseries"
        ax = axs[f.name]
        v = np.asarray(r.frames[f.name], float)
        if f.dims == ("xy",):
            ax.plot(t, v[:, 0], color="C0", lw=1.6, label="x", **mk)
            ax.plot(t, v[:, 1], color="C1", lw=1.6, ls="--", label="y", **mk)
            _legend_top(ax, ncol=2)
        else:
            ax.plot(t, v, color="C2", lw=1.6, **mk)
        ax.set_ylabel(_field_label(run, f))
        letter = next(letters, "")
        ax.set_title(f"({letter}) {f.description}", loc="left", fontsize=10)
        more += f"\n({letter}) {f.name}: {f.description}, {f.unit(run.unit == '1/ω')}."

    for a_ in axs.values():
        a_.set_xlabel(run.tlabel())
        a_.grid(color="0.92", lw=0.6)
        a_.set_axisbelow(True)
        if run.periodic and t[-1] - t[0] > _TWO_PI * (1 + 1e-9):
            a_.axvspan(t[-1] - _TWO_PI, t[-1], color="0.93", zorder=0, lw=0)
    obs = (getattr(r, "file_info", None) or {}).get("observables")
    extra = f" (the run saved observables = {tuple(obs)})" if obs is not None else ""
    _title(fig, run, "; ".join(notes) + extra if notes else None)
    caption = (f"Time series of {run.stem}. {run.title()}\n"
               f"Time in units of {run.unit}; energies in E/L, force in E/L^2, torque in E/L (fluid on the\n"
               "bundle, torque about the base point); end angles in rad."
               + (" Grey band: the last period (the period averages use it)." if run.periodic else "")
               + more
               + ("\nEnergies on a log scale." if relax and have_e else "")
               + ("\nNot drawn: " + "; ".join(notes) + "." if notes else "") + "\n")
    return pf._save(fig, out_dir, f"{run.stem}_timeseries", caption)


def plot_trajectory(source: Union[str, os.PathLike[str], SimulationResult],
                    out_dir: Union[str, os.PathLike[str]],
                    units: Optional[str] = None) -> list[pathlib.Path]:
    """Write the figure sheets of a trajectory into ``out_dir`` (created if needed).

    source : a trajectory file path or a SimulationResult.
    units : None (simulator units L, E, 1/omega or zeta_perp L^4/E), "SI" or "um-s-pN":
        axes in physical units (needs the run's dimensional inputs).
    Returns the paths written: for each sheet ``<stem>_<sheet>.png`` and its caption
    ``<stem>_<sheet>.txt`` (stem: the file's name, or "trajectory" for an unsaved result).
    Raises ValueError (NotATrajectory) if the file is not a counterbend trajectory.
    """
    run = _load(source)
    run.set_units(units)
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for sheet in (_sheet_waveform, _sheet_kymographs, _sheet_timeseries):
        paths += sheet(run, out)
    if run.units is not None:                # the captions name the simulator units: add the scales
        sc = run.scales
        note = (f"Axes in {run.units} units (the text above names the simulator units): "
                f"L = {sc['length']:.4g} {_unit_text('length', run.units)}, time unit = "
                f"{sc['time']:.4g} s, E/L^2 = {sc['force']:.4g} {_unit_text('force', run.units)}, "
                f"E/L = {sc['energy']:.4g} {_unit_text('energy', run.units)}, "
                f"a = {sc['sliding']:.4g} {_unit_text('length', run.units)}.\n")
        for p in paths:
            if p.suffix == ".txt":
                with open(p, "a", encoding="utf-8") as fh:
                    fh.write(note)
    return paths


# ----------------------------------------------------------------------------- movie
def _ffmpeg_writer():
    """A matplotlib FFMpegWriter class if an ffmpeg binary can be found, else None."""
    from matplotlib import animation, rcParams
    if animation.writers.is_available("ffmpeg"):
        return animation.FFMpegWriter, None
    try:
        import imageio_ffmpeg
        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except Exception:                     # not installed, or no binary for this platform
        return None, None
    old = rcParams["animation.ffmpeg_path"]
    rcParams["animation.ffmpeg_path"] = exe
    if animation.writers.is_available("ffmpeg"):
        return animation.FFMpegWriter, exe
    rcParams["animation.ffmpeg_path"] = old
    return None, None


def _double_line(pos, scale):
    """The two filaments at +-scale along the joint normals: (upper, lower), each (N+1, 2)."""
    seg = np.diff(pos, axis=0)
    seg /= np.maximum(np.hypot(seg[:, 0], seg[:, 1]), 1e-300)[:, None]
    tang = np.empty_like(pos)
    tang[0], tang[-1] = seg[0], seg[-1]
    tang[1:-1] = seg[1:] + seg[:-1]
    tang /= np.maximum(np.hypot(tang[:, 0], tang[:, 1]), 1e-300)[:, None]
    nrm = np.column_stack([-tang[:, 1], tang[:, 0]])
    return pos + scale * nrm, pos - scale * nrm


def _segments(xy):
    pts = xy.reshape(-1, 1, 2)
    return np.concatenate([pts[:-1], pts[1:]], axis=1)


def animate(source: Union[str, os.PathLike[str], SimulationResult],
            out_path: Union[str, os.PathLike[str]], scale: Optional[float] = None,
            fps: float = 20, max_frames: int = 300,
            units: Optional[str] = None) -> tuple[pathlib.Path, str]:
    """Write a movie of the bundle: two filaments drawn ``scale`` (units of L) either side
    of the centreline, coloured by the sliding Delta/a.

    source : a trajectory file path or a SimulationResult.
    out_path : ``*.mp4`` (needs an ffmpeg writer: matplotlib's, or the imageio-ffmpeg
        package's binary; without one a ``.gif`` is written beside it), ``*.gif``, a name
        without suffix (best available format), or an existing directory
        (``<stem>.mp4``/``.gif`` in it).
    scale : drawn half-spacing a/2 in units of L (the spacing a is not in the
        dimensionless data), default 0.02; must be >= 0.
    fps : frames per second; max_frames : the frames are subsampled evenly to at most this.
    units : None (simulator units), "SI" or "um-s-pN": axes and clock in physical units
        (needs the run's dimensional inputs).
    Returns (path written, description of the format and why).
    """
    from matplotlib.animation import PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    if scale is None:
        scale = DEFAULT_SCALE
    try:
        scale = float(scale)
    except (TypeError, ValueError):
        raise ValueError(f"scale must be a number >= 0 (units of L), got {scale!r}") from None
    if not (math.isfinite(scale) and scale >= 0):
        raise ValueError(f"scale must be a finite number >= 0 (units of L), got {number_text(scale, 0)}")
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise ValueError(f"fps must be a positive number, got {fps!r}") from None
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {number_text(fps, 0)}")
    try:
        bad = int(max_frames) != max_frames or max_frames < 1
    except (TypeError, ValueError):
        bad = True
    if bad:
        raise ValueError(f"max_frames must be an integer >= 1, got {max_frames!r}")

    run = _load(source)
    run.set_units(units)
    out = pathlib.Path(out_path)
    if out.is_dir():
        out = out / run.stem
    suffix = out.suffix.lower()
    if suffix not in ("", ".mp4", ".gif"):
        raise ValueError(f"movie file must end in .mp4 or .gif, got {out.name!r}")
    writer_cls, exe = (None, None) if suffix == ".gif" else _ffmpeg_writer()
    if suffix == ".gif":
        target, fmt = out, "GIF (requested)"
    elif writer_cls is not None:
        target = out.with_suffix(".mp4")
        fmt = "MP4 (ffmpeg" + (f" from imageio-ffmpeg: {exe})" if exe else ")")
    else:
        target = out.with_suffix(".gif")
        fmt = ("GIF (no ffmpeg writer available; wrote " + target.name + " instead of the requested "
               + out.name + ")" if suffix == ".mp4" else "GIF (no ffmpeg writer available)")
    target.parent.mkdir(parents=True, exist_ok=True)

    F = run.t.size
    frames = np.unique(np.round(np.linspace(0, F - 1, min(F, int(max_frames)))).astype(int))
    pos = run.positions
    sl = run.sliding
    cmap = _style().colormap("sliding")
    norm = _sym_norm(sl) if sl is not None else None

    fig = Figure(figsize=(6.4, 4.8), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    allpts = pos[frames].reshape(-1, 2)
    if run.head is not None:
        allpts = np.concatenate([allpts, run.head[frames] + run.head_axes[0],
                                 run.head[frames] - run.head_axes[0]])
    _equal_limits(ax, np.concatenate([allpts, allpts + scale, allpts - scale]), pad=0.08)
    ax.set_xlabel("x  (units of L)")
    ax.set_ylabel("y  (units of L)")
    ax.grid(color="0.92", lw=0.6)
    ax.set_axisbelow(True)
    head_patch = None
    if run.head is not None:           # the swimmer: its head moves, its path stays
        ax.plot(run.head[:, 0], run.head[:, 1], color="C3", lw=1.0, zorder=1)
        (head_patch,) = ax.fill(*_head_outline(run.head[0], run.head_angle[0],
                                               (max(run.head_axes[0], 0.01),
                                                max(run.head_axes[1], 0.01))).T,
                                fc="0.55", ec="k", lw=0.8, zorder=4)
    else:
        ax.plot([0], [0], run.look.base_marker, color="k", ms=5,
                zorder=4)
    if run.look.moving_base:
        ax.plot(pos[:, 0, 0], pos[:, 0, 1], color="C3", lw=1.0, zorder=1)
    lines = []
    for _ in range(2):
        if sl is not None:
            lc = LineCollection(np.zeros((run.N, 2, 2)), cmap=cmap, norm=norm,  # type: ignore[arg-type]
                                linewidths=2.2, capstyle="round", zorder=3)
        else:
            lc = LineCollection(np.zeros((run.N, 2, 2)), colors="k",  # type: ignore[arg-type]
                                linewidths=2.2, capstyle="round", zorder=3)
        ax.add_collection(lc)
        lines.append(lc)
    if sl is not None:
        cb = fig.colorbar(lines[0], ax=ax, shrink=0.9, pad=0.01)
        cb.set_label("sliding Δ/a  (dimensionless)")
    load = run.scene.point_load() if run.scene is not None else None
    if load is not None and math.hypot(*load[0]) > 0:
        f = np.asarray(load[0], float)
        d = 0.2 * f / np.hypot(*f)
        arrow = ax.annotate("", xy=(0, 0), xytext=(0, 0), zorder=5,
                            arrowprops=dict(arrowstyle="-|>", color="C3", lw=1.8))
    else:
        arrow = None
    sj = run.res.s_joints
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", ha="left", fontsize=9,
                    bbox=dict(boxstyle="round", fc="white", ec="0.8", alpha=0.85))
    p = run.res.params
    ttl = f"{run.kind or 'trajectory'}: μ = {p.mu:g}, γ = {p.gamma:g}"
    if run.unit == "1/ω":
        ttl += f", Sp = {p.Sp:g}"
    fig.suptitle(ttl + f"\nfilaments drawn ±{scale:g} L from the centreline (a/2, illustrative:"
                 " a is not in the data)", fontsize=9)
    if sl is None:
        ax.set_title("sliding not saved: filaments drawn black", fontsize=8, color="0.3")

    def draw(i):
        up, lo = _double_line(pos[i], scale)
        for lc, xy in zip(lines, (up, lo)):
            lc.set_segments(_segments(xy))
            if sl is not None:
                lc.set_array(sl[i])
        if arrow is not None:
            lp = np.array([np.interp(load[1], sj, pos[i, :, 0]),
                           np.interp(load[1], sj, pos[i, :, 1])])
            arrow.xy = tuple(lp + d)
            arrow.set_position(tuple(lp))
        if head_patch is not None:
            head_patch.set_xy(_head_outline(run.head[i], run.head_angle[i],
                                            (max(run.head_axes[0], 0.01),
                                             max(run.head_axes[1], 0.01))))
        clock.set_text(f"t = {run.time_text(run.t[i])}  ({run.time_unit_text()})")

    if writer_cls is not None:
        writer = writer_cls(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = PillowWriter(fps=fps)          # type: ignore[arg-type]  # a float works
    if run.units is not None:
        _physical_axes(fig, run)
    draw(frames[0])
    fig.canvas.draw()                    # lay out once, then freeze the layout
    fig.set_layout_engine("none")
    # Render everything that does not move once, into a background image, and draw only
    # the moving artists per frame (the writers save whole figures; ~5x faster).
    moving = (lines + [clock] + ([arrow] if arrow is not None else [])
              + ([head_patch] if head_patch is not None else []))
    for a_ in moving:
        a_.set_visible(False)
    fig.canvas.draw()
    background = np.asarray(fig.canvas.buffer_rgba()).copy()   # type: ignore[attr-defined]  # Agg
    for a_ in moving:
        a_.set_visible(True)
    for child in fig.get_children():
        if child is not fig.patch:
            child.set_visible(False)
    ax.set_visible(True)
    for child in ax.get_children():
        if child not in moving:
            child.set_visible(False)
    fig.patch.set_visible(False)
    fig.figimage(background, xo=0, yo=0, origin="upper", zorder=-10)
    with writer.saving(fig, os.fspath(target), dpi=100):
        for i in frames:
            draw(i)
            writer.grab_frame()
    return target, fmt + f", {frames.size} frames at {fps:g} fps"
