"""XDMF description of a trajectory, for ParaView, VisIt and meshio.

Beside ``run.h5`` the writer keeps ``run.xdmf`` (the XML description) and
``run.xdmf.h5`` (its heavy data: per frame the joint positions, ``(N+1, 2)``, and the
segment angles and sliding as cell data, all float64).  The heavy data is a copy laid out
one plain dataset per frame (and, with motors, their net bound fraction n+ - n- as
cell data too) because every XDMF reader handles that: ParaView's
"Xdmf3 Reader S/T" crash on HyperSlab items (the way to slice frames out of the H5MD
``(F, N+1, 2)`` array), meshio does not read them at all, and the legacy "XDMF Reader"
reads float32 unless ``Precision="8"`` is given.  Both files are derived from the H5MD
trajectory and can be rewritten from it at any time (:func:`write_xdmf`,
``counterbend export run.h5 --xdmf``).

A kill at any moment leaves files every reader opens: no sidecar file is ever changed in
place.  During a run the frames gathered since the last description go, every
``XML_INTERVAL`` seconds, into a new part ``run.xdmf.K.h5`` (K = 1, 2, ...), made in
memory and moved into place whole, and only then does the description (written to a
temporary name and moved, too) refer to it.  When the run ends the parts are merged into
``run.xdmf.h5`` the same way and removed.
"""
from __future__ import annotations

import glob
import math
import os
import re
import time

import numpy as np

from ._hdf5 import LIBVER, check_free_space, reserve_space
from .fields import frame_field
from .h5md import load
from .observers import OutputError, Tracker

__all__ = ["XDMFWriter", "write_xdmf", "sidecar_paths", "sidecar_files"]

#: seconds between rewrites of the XML description (and new parts of the heavy data)
XML_INTERVAL = 10.0


def sidecar_paths(trajectory, folder=None):
    """(``stem.xdmf``, ``stem.xdmf.h5``) beside ``trajectory`` (or in ``folder``)."""
    stem = os.path.splitext(os.fspath(trajectory))[0]
    if folder is not None:
        stem = os.path.join(folder, os.path.basename(stem))
    return stem + ".xdmf", stem + ".xdmf.h5"


def _part_path(heavy, k):
    """Part ``k`` of the heavy data: ``stem.xdmf.h5`` for 0, ``stem.xdmf.K.h5`` after."""
    return heavy if k == 0 else f"{heavy[:-3]}.{k}.h5"


def _parts_on_disk(heavy):
    """The parts ``stem.xdmf.K.h5`` (K >= 1) that exist, in order."""
    found = [(int(m.group(1)), p) for p in glob.glob(glob.escape(heavy[:-3]) + ".*.h5")
             if (m := re.fullmatch(re.escape(heavy[:-3]) + r"\.(\d+)\.h5", p))]
    return [p for _, p in sorted(found)]


def _leftovers(heavy):
    """What a killed writer of ``heavy`` may have left: its parts and temporary files."""
    stem = heavy[:-3]                      # stem.xdmf
    temps = [p for p in glob.glob(glob.escape(stem) + "*.part")
             if p in (stem + ".part", heavy + ".part")
             or re.fullmatch(re.escape(stem) + r"\.\d+\.h5\.part", p)]
    return _parts_on_disk(heavy) + sorted(temps)


def sidecar_files(trajectory, folder=None):
    """Every sidecar file of ``trajectory`` that a writer may create, replace or remove:
    the description, the heavy data and what a killed run left (parts, temporary files)."""
    xml_path, heavy_path = sidecar_paths(trajectory, folder)
    return [xml_path, heavy_path, *_leftovers(heavy_path)]


def _item(dims, path, number="Float"):
    return (f'<DataItem Dimensions="{dims}" NumberType="{number}" Precision="8" '
            f'Format="HDF">{path}</DataItem>')


def xdmf_text(heavy_name, N, times, cell_fields, files=None):
    """The XML: a temporal collection of polylines of N two-node cells (frame i's data in
    ``files[i]``, default all in ``heavy_name``, which holds the topology)."""
    topo = (f'<Topology TopologyType="Polyline" NodesPerElement="2" NumberOfElements="{N}">'
            + _item(f"{N} 2", f"{heavy_name}:/topology", "Int") + "</Topology>")
    grids = []
    for i, t in enumerate(times):
        g = f"{heavy_name if files is None else files[i]}:/frames/{i:07d}"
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
    """The per-frame datasets of the sidecar, in whole files: part 0 (``stem.xdmf.h5``,
    with the topology) and the parts added during a run."""

    def __init__(self, path, N, cell_fields):
        self.path, self.N, self.cell_fields = path, N, cell_fields
        self.times = []                # the frames on disk
        self.files = []                # the file (base name) of each
        self.parts = 1                 # parts written: part 0, then 1 .. parts - 1

    def _frame_bytes(self):
        return 8 * (2 * (self.N + 1) + len(self.cell_fields) * self.N) + 512

    def write(self, t, positions, cells, new_part=True):
        """Store frames: in a new part, or (``new_part=False``) as part 0 with the frames
        already in it dropped (the first write, or all frames at once)."""
        import h5py
        k = self.parts if new_part else 0
        path = _part_path(self.path, k)
        first = len(self.times) if new_part else 0
        tmp = path + ".part"
        try:
            open(tmp, "wb").close()    # an unwritable folder says so before the disk's room
            check_free_space(tmp, 2 * t.size * self._frame_bytes() + 65536)
            # made in memory, written out whole at close: never half a file on the disk
            with h5py.File(tmp, "w", driver="core", backing_store=True, libver=LIBVER) as f:
                if k == 0:
                    conn = np.stack([np.arange(self.N), np.arange(1, self.N + 1)], axis=1)
                    f.create_dataset("topology", data=conn.astype(np.int64))
                frames = f.create_group("frames")
                for j in range(t.size):
                    g = frames.create_group(f"{first + j:07d}")
                    _small_dataset(g, "position", positions[j])
                    for name in self.cell_fields:
                        _small_dataset(g, name, cells[name][j])
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        del self.times[first:], self.files[first:]
        self.times.extend(float(x) for x in t)
        self.files.extend([os.path.basename(path)] * t.size)
        self.parts = k + 1 if new_part else max(self.parts, 1)

    def merge(self):
        """Every part into part 0 (a new file moved into place); returns the parts now
        unused (to remove once the description no longer names them)."""
        import h5py
        if self.parts == 1:
            return []
        paths = [_part_path(self.path, k) for k in range(self.parts)]
        tmp = self.path + ".part"
        need = 2 * sum(os.path.getsize(p) for p in paths) + 65536
        try:
            open(tmp, "wb").close()
            check_free_space(tmp, need)
            # on the disk (the whole run's frames need not fit in memory), its room
            # claimed first: HDF5 never meets a full disk half-way
            with h5py.File(tmp, "w", libver=LIBVER) as f:
                reserve_space(tmp, need)
                frames = f.create_group("frames")
                for p in paths:
                    with h5py.File(p, "r") as src:
                        if "topology" in src:
                            src.copy(src["topology"], f, name="topology")
                        for name in src["frames"]:
                            src.copy(src["frames"][name], frames, name=name)
            os.replace(tmp, self.path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        self.files = [os.path.basename(self.path)] * len(self.times)
        self.parts = 1
        return paths[1:]

    def xml(self):
        return xdmf_text(os.path.basename(self.path), self.N, self.times, self.cell_fields,
                         self.files)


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


#: per-segment frame fields written as cell data (when the run records them): the angles,
#: the sliding and the motors' net bound fraction n+ - n-
CELL_FIELDS = ("theta", "sliding", "n_difference")


def _cell_fields(fields):
    return [k for k in CELL_FIELDS if k in fields]


def _write_text(path, text):
    tmp = path + ".part"
    with open(tmp, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def _remove(paths):
    for p in paths:
        try:
            os.remove(p)
        except FileNotFoundError:
            pass


class XDMFWriter(Tracker):
    """Keeps ``stem.xdmf`` + ``stem.xdmf.h5`` beside a trajectory during a run (see the
    module docstring for how a kill leaves them readable).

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
        self.pending = []              # frame blocks not yet in a part
        self._xml_written = -math.inf

    def start(self, run):
        if "positions" not in run.observables:
            return
        fields = [k for k in CELL_FIELDS if frame_field(k).group in ("theta", *run.observables)]
        self.heavy = _Heavy(self.heavy_path, run.N, _cell_fields(fields))
        stale = _leftovers(self.heavy_path)            # a killed run's (restart, overwrite)
        try:
            n = int(self.rebuild_frames or 0)
            prev = load(self.trajectory) if n else None
            self.heavy.write(prev.t[:n] if n else np.zeros(0),
                             prev.positions[:n] if n else None,
                             {k: getattr(prev, k)[:n] for k in self.heavy.cell_fields}
                             if n else {},
                             new_part=False)
            self._write_xml()
            _remove(stale)
        except OSError as exc:
            raise self._failed(exc) from None

    def _failed(self, exc):
        return OutputError(f"cannot write {self.heavy_path}: "
                           f"{getattr(exc, 'strerror', None) or exc}")

    def frames(self, block):
        if self.heavy is None:
            return
        self.pending.append((block.t, block.data["positions"],
                             {k: block.data[k] for k in self.heavy.cell_fields}))
        if time.monotonic() - self._xml_written >= XML_INTERVAL:
            try:
                self._store_pending()
            except OSError as exc:
                raise self._failed(exc) from None

    def _store_pending(self):
        """The frames gathered since the last description into a part, then the
        description naming it."""
        if self.pending:
            t = np.concatenate([p[0] for p in self.pending])
            positions = np.concatenate([p[1] for p in self.pending])
            cells = {k: np.concatenate([p[2][k] for p in self.pending])
                     for k in self.heavy.cell_fields}
            # the first frames of a run may rewrite part 0 (it holds the topology only)
            self.heavy.write(t, positions, cells, new_part=bool(self.heavy.times))
            self.pending = []
        self._write_xml()

    def _write_xml(self):
        self._xml_written = time.monotonic()
        _write_text(self.xml_path, self.heavy.xml())

    def finish(self, status, result):
        if self.heavy is None:
            return
        try:
            self._store_pending()
            unused = self.heavy.merge()
            if unused:
                self._write_xml()
                _remove(unused)
        except OSError as exc:
            raise self._failed(exc) from None


def write_xdmf(trajectory, folder=None):
    """Write ``stem.xdmf`` + ``stem.xdmf.h5`` for a trajectory file (beside it, or in
    ``folder``), removing parts a killed run left there.  Returns the path of the
    ``.xdmf`` file."""
    res = load(trajectory)
    if res.positions is None:
        raise ValueError(f"{trajectory}: the run did not record positions "
                         "([output] observables), so there is no geometry to describe")
    xml_path, heavy_path = sidecar_paths(trajectory, folder)
    heavy = _Heavy(heavy_path, res.N, _cell_fields([k for k in CELL_FIELDS
                                                    if getattr(res, k, None) is not None]))
    stale = _leftovers(heavy_path)
    try:
        heavy.write(res.t, res.positions, {k: getattr(res, k) for k in heavy.cell_fields},
                    new_part=False)
        _write_text(xml_path, heavy.xml())
        _remove(stale)
    except OSError as exc:
        raise OutputError(f"cannot write {heavy_path}: {getattr(exc, 'strerror', None) or exc}") from None
    return xml_path
