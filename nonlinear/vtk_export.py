"""VTK export of a trajectory: a ParaView data file (``.pvd``) indexing one VTK XML
polyline file (``.vtp``) per frame.

ParaView, VisIt and pyvista read this pair natively.  Each frame holds the N + 1 joints
(z = 0) joined by N line cells, one per segment, with the segment angle ``theta``, the
sliding ``sliding`` (Delta/a) and, in a run with motors, their bound fractions ``n_plus``,
``n_minus`` and ``n_difference`` as cell data, and the arclength ``s`` as point data.
Values are written as ASCII in full double precision, so no reader can misread a byte
order, a header size or a precision.
"""
from __future__ import annotations

import os
from xml.sax.saxutils import quoteattr
from typing import Union

import numpy as np

from .h5md import load
from .observers import OutputError

__all__ = ["CELL_FIELDS", "export_vtk"]

#: per-segment frame fields written as cell data when the run recorded them: the angles,
#: the sliding (Delta/a) and the motors' bound fractions n+, n- and n+ - n-
CELL_FIELDS = ("theta", "sliding", "n_plus", "n_minus", "n_difference")


def _numbers(a, fmt="%.17g"):
    return " ".join(fmt % x for x in np.ravel(a))


def _vtp(positions, cell_data, point_data):
    n_points = positions.shape[0]
    n_cells = n_points - 1
    pts = np.column_stack([positions, np.zeros(n_points)])
    conn = np.column_stack([np.arange(n_cells), np.arange(1, n_points)])
    arrays = lambda data: "".join(
        f'<DataArray type="Float64" Name={quoteattr(k)} format="ascii">{_numbers(v)}</DataArray>'
        for k, v in data.items())
    return ('<?xml version="1.0"?>\n'
            '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
            'header_type="UInt64">\n<PolyData>\n'
            f'<Piece NumberOfPoints="{n_points}" NumberOfVerts="0" NumberOfLines="{n_cells}" '
            'NumberOfStrips="0" NumberOfPolys="0">\n'
            f'<PointData>{arrays(point_data)}</PointData>\n'
            f'<CellData Scalars="theta">{arrays(cell_data)}</CellData>\n'
            '<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">'
            f'{_numbers(pts)}</DataArray></Points>\n'
            '<Lines><DataArray type="Int64" Name="connectivity" format="ascii">'
            f'{_numbers(conn, "%d")}</DataArray>'
            '<DataArray type="Int64" Name="offsets" format="ascii">'
            f'{_numbers(2 * np.arange(1, n_cells + 1), "%d")}</DataArray></Lines>\n'
            '</Piece>\n</PolyData>\n</VTKFile>\n')


def export_vtk(trajectory: Union[str, os.PathLike[str]],
               folder: Union[str, os.PathLike[str]]) -> str:
    """Write ``folder/<stem>.pvd`` and ``folder/<stem>_<frame>.vtp``; returns the .pvd path."""
    res = load(trajectory)
    if res.positions is None:
        raise ValueError(f"{trajectory}: the run did not record positions "
                         "([output] observables), so there is no geometry to export")
    if res.t.size == 0:
        raise ValueError(f"{trajectory}: the trajectory holds no frames")
    stem = os.path.splitext(os.path.basename(os.fspath(trajectory)))[0]
    s = res.s_joints                     # joint arclengths (graded grids too)
    fields = {k: v for k in CELL_FIELDS if (v := getattr(res, k, None)) is not None}
    entries = []
    try:
        os.makedirs(folder, exist_ok=True)
        for i, t in enumerate(res.t):
            cells = {k: v[i] for k, v in fields.items()}
            name = f"{stem}_{i:06d}.vtp"
            with open(os.path.join(folder, name), "w") as fh:
                fh.write(_vtp(res.positions[i], cells, {"s": s}))
            entries.append(f'<DataSet timestep="{t:.17g}" group="" part="0" file={quoteattr(name)}/>')
        pvd = os.path.join(folder, f"{stem}.pvd")
        tmp = pvd + ".part"
        with open(tmp, "w") as fh:
            fh.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="1.0" '
                     'byte_order="LittleEndian">\n<Collection>\n' + "\n".join(entries)
                     + "\n</Collection>\n</VTKFile>\n")
        os.replace(tmp, pvd)
    except OSError as exc:
        raise OutputError(f"cannot write into {folder}: {exc.strerror or exc}") from None
    return pvd
