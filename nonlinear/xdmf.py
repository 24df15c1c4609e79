"""XDMF description of a trajectory, for ParaView, VisIt and meshio.

Beside ``run.h5`` the writer keeps ``run.xdmf`` (the XML description) and
``run.xdmf.h5`` (its heavy data: per frame the joint positions, ``(N+1, 2)``, and the
segment angles and sliding as cell data, all float64).  The heavy data is a copy laid out
one plain dataset per frame because every XDMF reader handles that: ParaView's
"Xdmf3 Reader S/T" crash on HyperSlab items (the way to slice frames out of the H5MD
``(F, N+1, 2)`` array), meshio does not read them at all, and the legacy "XDMF Reader"
reads float32 unless ``Precision="8"`` is given.  Both files are derived from the H5MD
trajectory and can be rewritten from it at any time (:func:`write_xdmf`,
``counterbend export run.h5 --xdmf``).
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from ._hdf5 import LIBVER, deferred_interrupt, reserve_space
from .h5md import load
from .observers import OutputError, Tracker

__all__ = ["XDMFWriter", "write_xdmf", "sidecar_paths"]

#: seconds between rewrites of the XML description during a run
XML_INTERVAL = 10.0


def sidecar_paths(trajectory, folder=None):
    """(``stem.xdmf``, ``stem.xdmf.h5``) beside ``trajectory`` (or in ``folder``)."""
    stem = os.path.splitext(os.fspath(trajectory))[0]
    if folder is not None:
        stem = os.path.join(folder, os.path.basename(stem))
    return stem + ".xdmf", stem + ".xdmf.h5"


def _item(dims, path, number="Float"):
    return (f'<DataItem Dimensions="{dims}" NumberType="{number}" Precision="8" '
            f'Format="HDF">{path}</DataItem>')


def xdmf_text(heavy_name, N, times, cell_fields):
    """The XML: a temporal collection of polylines of N two-node cells."""
    topo = (f'<Topology TopologyType="Polyline" NodesPerElement="2" NumberOfElements="{N}">'
            + _item(f"{N} 2", f"{heavy_name}:/topology", "Int") + "</Topology>")
    grids = []
    for i, t in enumerate(times):
        g = f"{heavy_name}:/frames/{i:07d}"
        attrs = "".join(
            f'<Attribute Name="{name}" AttributeType="Scalar" Center="Cell">'
            + _item(f"{N}", f"{g}/{name}") + "</Attribute>" for name in cell_fields)
        grids.append(f'<Grid Name="frame{i}" GridType="Uniform"><Time Value="{t:.17g}"/>'
                     f'{topo}<Geometry GeometryType="XY">{_item(f"{N + 1} 2", g + "/position")}'
                     f'</Geometry>{attrs}</Grid>')
    return ('<?xml version="1.0" ?>\n<Xdmf Version="3.0"><Domain>\n'
            '<Grid Name="bundle" GridType="Collection" CollectionType="Temporal">\n'
            + "\n".join(grids) + "\n</Grid>\n</Domain></Xdmf>\n")


class _Heavy:
    """The per-frame datasets of the sidecar, appended block by block."""

    def __init__(self, path, N, cell_fields):
        self.path, self.N, self.cell_fields = path, N, cell_fields
        self.times = []

    def create(self):
        import h5py
        tmp = self.path + ".part"
        with h5py.File(tmp, "w", libver=LIBVER) as f:
            conn = np.stack([np.arange(self.N), np.arange(1, self.N + 1)], axis=1)
            f.create_dataset("topology", data=conn.astype(np.int64))
            f.create_group("frames")
        os.replace(tmp, self.path)

    def append(self, t, positions, cells):
        import h5py
        F = t.size
        # the block's groups are made in memory first; the sidecar is then open (and marked
        # open in its superblock, which HDF5 readers refuse after a kill) only while HDF5
        # copies them in, a tenth of the time making them there took
        block = h5py.File(f"{self.path}.block{id(self)}", "w", driver="core",
                          backing_store=False, libver=LIBVER)
        try:
            names = []
            for j in range(F):
                names.append(f"{len(self.times) + j:07d}")
                g = block.create_group(names[-1])
                _small_dataset(g, "position", positions[j])
                for name in self.cell_fields:
                    _small_dataset(g, name, cells[name][j])
            reserve_space(self.path, 2 * F * 8 * (2 * (self.N + 1) + len(cells) * self.N) + 65536)
            with deferred_interrupt(), h5py.File(self.path, "r+", libver=LIBVER) as f:
                frames = f["frames"]
                for name in names:
                    block.copy(block[name], frames, name=name)
        finally:
            block.close()
        self.times.extend(float(x) for x in t)


def _small_dataset(group, name, data):
    """``group.create_dataset(name, data=data)`` by h5py's low-level calls: the same bytes
    in the file (contiguous layout, no timestamps) at a third of the time, which matters
    at three datasets per frame."""
    import h5py
    data = np.ascontiguousarray(data)
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_obj_track_times(False)             # as h5py's create_dataset
    ds = h5py.h5d.create(group.id, name.encode(), h5py.h5t.py_create(data.dtype, logical=True),
                         h5py.h5s.create_simple(data.shape), dcpl=dcpl)
    ds.write(h5py.h5s.ALL, h5py.h5s.ALL, data)


def _cell_fields(fields):
    return [k for k in ("theta", "sliding") if k in fields]


def _write_text(path, text):
    tmp = path + ".part"
    with open(tmp, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


class XDMFWriter(Tracker):
    """Keeps ``stem.xdmf`` + ``stem.xdmf.h5`` beside a trajectory during a run.

    Needs the ``positions`` observable (without it the tracker does nothing).
    ``rebuild_frames``: on a restart, the first frames are copied from the trajectory
    file first (the frames the restart keeps).  Existing sidecar files are replaced only
    on a restart or with ``overwrite``.
    """

    def __init__(self, trajectory, rebuild_frames=None, overwrite=False):
        self.trajectory = os.fspath(trajectory)
        self.xml_path, self.heavy_path = sidecar_paths(self.trajectory)
        if rebuild_frames is None and not overwrite:
            for p in (self.xml_path, self.heavy_path):
                if os.path.exists(p):
                    raise ValueError(f"output file {p} exists; choose another name or allow "
                                     "overwriting")
        self.rebuild_frames = rebuild_frames
        self.heavy = None
        self._xml_written = -math.inf

    def start(self, run):
        if "positions" not in run.observables:
            return
        fields = ["theta"] + (["sliding"] if "sliding" in run.observables else [])
        self.heavy = _Heavy(self.heavy_path, run.N, _cell_fields(fields))
        try:
            self.heavy.create()
            if self.rebuild_frames:
                prev = load(self.trajectory)
                n = int(self.rebuild_frames)
                self.heavy.append(prev.t[:n], prev.positions[:n],
                                  {"theta": prev.theta[:n], "sliding": prev.sliding[:n]
                                   if prev.sliding is not None else None})
            self._write_xml(force=True)
        except OSError as exc:
            raise self._failed(exc) from None

    def _failed(self, exc):
        return OutputError(f"cannot write {self.heavy_path}: "
                           f"{getattr(exc, 'strerror', None) or exc}")

    def frames(self, block):
        if self.heavy is None:
            return
        try:
            self.heavy.append(block.t, block.data["positions"], block.data)
            self._write_xml()
        except OSError as exc:
            raise self._failed(exc) from None

    def _write_xml(self, force=False):
        now = time.monotonic()
        if not force and now - self._xml_written < XML_INTERVAL:
            return
        self._xml_written = now
        _write_text(self.xml_path, xdmf_text(os.path.basename(self.heavy_path), self.heavy.N,
                                             self.heavy.times, self.heavy.cell_fields))

    def finish(self, status, result):
        if self.heavy is None:
            return
        try:
            self._write_xml(force=True)
        except OSError as exc:
            raise self._failed(exc) from None


def write_xdmf(trajectory, folder=None):
    """Write ``stem.xdmf`` + ``stem.xdmf.h5`` for a trajectory file (beside it, or in
    ``folder``).  Returns the path of the ``.xdmf`` file."""
    res = load(trajectory)
    if res.positions is None:
        raise ValueError(f"{trajectory}: the run did not record positions "
                         "([output] observables), so there is no geometry to describe")
    xml_path, heavy_path = sidecar_paths(trajectory, folder)
    heavy = _Heavy(heavy_path, res.N, _cell_fields(["theta"] + (["sliding"] if res.sliding
                                                                 is not None else [])))
    try:
        heavy.create()
        heavy.append(res.t, res.positions, {"theta": res.theta, "sliding": res.sliding})
        _write_text(xml_path, xdmf_text(os.path.basename(heavy_path), res.N, heavy.times,
                                        heavy.cell_fields))
    except OSError as exc:
        raise OutputError(f"cannot write {heavy_path}: {getattr(exc, 'strerror', None) or exc}") from None
    return xml_path
