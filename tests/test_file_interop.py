"""Trajectory files read by libraries other than the h5py that wrote them.

* PyTables (its own HDF5 1.14 build) reads every dataset; Debian's h5dump (HDF5 1.10)
  too where installed.  The HDF5 2.0 inside h5py 3.16 writes layouts 1.10-1.14 cannot
  decode unless the writer limits the format: these tests are what catch that.
* The XDMF sidecar through the vtk wheel's XDMF reader (ParaView's legacy "XDMF Reader")
  and meshio; through ParaView's three XDMF readers where pvpython is installed.
* The PVD + VTP export through vtk's XML poly-data reader (and ParaView where present).
"""
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from counterbend.nonlinear import Actuation, BundleParameters, Relaxation, simulate
from counterbend.nonlinear.cli import main

OBSERVABLE_DATASETS = ["particles/bundle/position/value", "observables/theta/value",
                       "observables/sliding/value", "observables/basal_sliding/value",
                       "observables/energy_bending/value", "observables/fluid_force/value",
                       "observables/fluid_torque/value"]


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory):
    folder = tmp_path_factory.mktemp("interop")
    path = folder / "run.h5"
    res = simulate(BundleParameters(mu=100, gamma=0.5, Sp=4), Actuation(amplitude=0.3, periods=1),
                   N=16, n_frames=9, output=path, rtol=1e-5)
    return path, res


def test_every_dataset_is_read_by_pytables(trajectory):
    tables = pytest.importorskip("tables")
    path, res = trajectory
    with h5py.File(path, "r") as f:
        names = []
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
    assert set(OBSERVABLE_DATASETS) <= set(names)
    with tables.open_file(str(path), "r") as t:
        for name in names + ["particles/bundle/position/time", "observables/theta/time"]:
            node = t.get_node("/" + name)
            data = node.read()
            with h5py.File(path, "r") as f:
                np.testing.assert_array_equal(data, f[name][()])
        np.testing.assert_array_equal(t.get_node("/particles/bundle/position/value").read(),
                                      res.positions)


@pytest.mark.skipif(shutil.which("h5dump") is None, reason="h5dump (HDF5 command-line tools) "
                    "not installed; apt-get install hdf5-tools")
def test_h5dump_reads_every_dataset(trajectory):
    path, _ = trajectory
    p = subprocess.run(["h5dump", str(path)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "bad version number" not in p.stderr and "error" not in p.stderr.lower()
    for name in OBSERVABLE_DATASETS:
        assert f'DATASET "{name.rsplit("/", 1)[1]}"' in p.stdout


def _vtk_xdmf_frames(xdmf):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as S
    from vtkmodules.vtkIOXdmf2 import vtkXdmfReader

    r = vtkXdmfReader()
    r.SetFileName(str(xdmf))
    r.UpdateInformation()
    times = r.GetOutputInformation(0).Get(S.TIME_STEPS())
    frames = []
    for t in times:
        r.UpdateTimeStep(t)
        out = r.GetOutputDataObject(0)
        frames.append((out.GetNumberOfPoints(), out.GetNumberOfCells(),
                       vtk_to_numpy(out.GetPoints().GetData()).copy(),
                       vtk_to_numpy(out.GetCellData().GetArray("theta")).copy(),
                       vtk_to_numpy(out.GetCellData().GetArray("sliding")).copy()))
    return np.asarray(times), frames


def test_xdmf_sidecar_through_vtk_reader(trajectory):
    pytest.importorskip("vtkmodules.vtkIOXdmf2")
    path, res = trajectory
    times, frames = _vtk_xdmf_frames(path.with_suffix(".xdmf"))
    np.testing.assert_allclose(times, res.t, rtol=0, atol=1e-15)
    for i, (npts, ncells, pts, theta, sliding) in enumerate(frames):
        assert (npts, ncells) == (res.N + 1, res.N)
        assert pts.dtype == np.float64                 # Precision="8": not float32
        np.testing.assert_array_equal(pts[:, :2], res.positions[i])
        np.testing.assert_array_equal(pts[:, 2], 0.0)
        np.testing.assert_array_equal(theta, res.theta[i])
        np.testing.assert_array_equal(sliding, res.sliding[i])


def test_xdmf_sidecar_through_meshio(trajectory):
    meshio = pytest.importorskip("meshio")
    path, res = trajectory
    with meshio.xdmf.TimeSeriesReader(str(path.with_suffix(".xdmf"))) as reader:
        points, cells = reader.read_points_cells()
        np.testing.assert_array_equal(points, res.positions[0])
        assert cells[0].type == "line" and cells[0].data.shape == (res.N, 2)
        for k in range(res.t.size):
            t, _, cell_data = reader.read_data(k)
            assert t == res.t[k]
            np.testing.assert_array_equal(cell_data["theta"][0], res.theta[k])
            np.testing.assert_array_equal(cell_data["sliding"][0], res.sliding[k])


def test_xdmf_sidecar_is_whole_whenever_a_run_stops(tmp_path, monkeypatch):
    """No sidecar file is changed in place: a run whose sidecar write fails half-way (as
    a kill would leave it) keeps a description whose every frame the vtk reader and
    meshio read, in parts; a finished run merges its parts into one heavy file."""
    pytest.importorskip("vtkmodules.vtkIOXdmf2")
    meshio = pytest.importorskip("meshio")
    from counterbend.nonlinear import xdmf
    from counterbend.nonlinear.simulation import OutputFailed
    monkeypatch.setattr(xdmf, "XML_INTERVAL", 0.0)          # a part per block of frames
    P, scene = BundleParameters(mu=100, gamma=0.5, Sp=4), Actuation(amplitude=0.3, periods=1)
    whole = simulate(P, scene, N=8, n_frames=25, block_size=4, output=tmp_path / "whole.h5")
    assert sorted(p.name for p in tmp_path.iterdir() if "xdmf" in p.name) == [
        "whole.xdmf", "whole.xdmf.h5"]                       # parts merged
    times, frames = _vtk_xdmf_frames(tmp_path / "whole.xdmf")
    np.testing.assert_array_equal(times, whole.t)
    parts, write, small = [], xdmf._Heavy.write, xdmf._small_dataset

    def fails_in_the_fourth_write(heavy, t, *args, **kw):
        parts.append(t.size)
        if len(parts) == 4:     # (the start's, then two with frames) half-way through a part
            monkeypatch.setattr(xdmf, "_small_dataset", lambda g, name, data: (
                small(g, name, data) if len(g) < 2 else exec("raise OSError(28, 'No space')")))
        return write(heavy, t, *args, **kw)
    monkeypatch.setattr(xdmf._Heavy, "write", fails_in_the_fourth_write)
    with pytest.raises(OutputFailed, match="cannot write"):
        simulate(P, scene, N=8, n_frames=25, block_size=4, output=tmp_path / "cut.h5")
    assert not list(tmp_path.glob("cut.xdmf*.part"))
    times, frames = _vtk_xdmf_frames(tmp_path / "cut.xdmf")
    assert len(parts) >= 4 and times.size == sum(parts[:3]) > 0   # the writes before it
    for k, (npts, ncells, pts, theta, sliding) in enumerate(frames):
        np.testing.assert_array_equal(pts[:, :2], whole.positions[k])
        np.testing.assert_array_equal(theta, whole.theta[k])
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "cut.xdmf")) as reader:
        reader.read_points_cells()
        assert reader.num_steps == times.size
        k = times.size - 1
        t, _, cell_data = reader.read_data(k)
        assert t == whole.t[k] and np.array_equal(cell_data["sliding"][0], whole.sliding[k])
    # the export writes it whole again, the parts gone
    monkeypatch.undo()
    assert main(["export", str(tmp_path / "cut.h5"), "--xdmf"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("cut.xdmf")) == [
        "cut.xdmf", "cut.xdmf.h5"]


def test_vtk_export_through_vtk_xml_reader(trajectory, tmp_path, capsys):
    pytest.importorskip("vtkmodules.vtkIOXML")
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    path, res = trajectory
    assert main(["export", str(path), "--vtk", "-o", str(tmp_path / "vtk")]) == 0
    pvd = tmp_path / "vtk" / "run.pvd"
    assert str(pvd) in capsys.readouterr().out
    entries = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    assert len(entries) == res.t.size
    for i, e in enumerate(entries):
        assert float(e.get("timestep")) == res.t[i]
        r = vtkXMLPolyDataReader()
        r.SetFileName(str(tmp_path / "vtk" / e.get("file")))
        r.Update()
        out = r.GetOutput()
        assert out.GetNumberOfPoints() == res.N + 1 and out.GetNumberOfLines() == res.N
        pts = vtk_to_numpy(out.GetPoints().GetData())
        np.testing.assert_array_equal(pts[:, :2], res.positions[i])
        np.testing.assert_array_equal(vtk_to_numpy(out.GetCellData().GetArray("theta")),
                                      res.theta[i])
        np.testing.assert_array_equal(vtk_to_numpy(out.GetCellData().GetArray("sliding")),
                                      res.sliding[i])
        np.testing.assert_allclose(vtk_to_numpy(out.GetPointData().GetArray("s")),
                                   np.arange(res.N + 1) / res.N)


def test_export_xdmf_rewrites_the_sidecar(trajectory, tmp_path, capsys):
    path, res = trajectory
    assert main(["export", str(path), "--xdmf", "-o", str(tmp_path)]) == 0
    xdmf = tmp_path / "run.xdmf"
    assert xdmf.exists() and (tmp_path / "run.xdmf.h5").exists()
    pytest.importorskip("vtkmodules.vtkIOXdmf2")
    times, frames = _vtk_xdmf_frames(xdmf)
    assert times.size == res.t.size
    np.testing.assert_array_equal(frames[-1][2][:, :2], res.positions[-1])


def test_export_needs_a_format_and_positions(tmp_path, capsys):
    path = tmp_path / "nopos.h5"
    simulate(BundleParameters(mu=1, gamma=0), Relaxation(duration=1e-3), N=6, n_frames=3,
             observables=("energies",), output=path)
    assert not path.with_suffix(".xdmf").exists()        # no geometry, no sidecar
    assert main(["export", str(path)]) == 2
    assert "--vtk and/or --xdmf" in capsys.readouterr().err
    assert main(["export", str(path), "--vtk", "-o", str(tmp_path / "v")]) == 2
    err = capsys.readouterr().err
    assert "nopos.h5" in err and "positions" in err and len(err.strip().splitlines()) == 1


PV_CHECK = """
import sys
from paraview.simple import Xdmf3ReaderS, Xdmf3ReaderT, XDMFReader, PVDReader
xdmf, pvd = sys.argv[1], sys.argv[2]
for name, make in (("Xdmf3ReaderS", lambda: Xdmf3ReaderS(FileName=[xdmf])),
                   ("Xdmf3ReaderT", lambda: Xdmf3ReaderT(FileName=[xdmf])),
                   ("XDMFReader", lambda: XDMFReader(FileNames=[xdmf])),
                   ("PVDReader", lambda: PVDReader(FileName=pvd))):
    r = make()
    r.UpdatePipelineInformation()
    ts = r.TimestepValues
    r.UpdatePipeline(ts[-1])
    d = r.GetDataInformation()
    print(name, len(ts), d.GetNumberOfPoints(), d.GetNumberOfCells(), *d.GetBounds())
"""


@pytest.mark.skipif(shutil.which("pvpython") is None,
                    reason="ParaView's pvpython not installed (Debian: apt-get install paraview)")
def test_paraview_readers_open_sidecar_and_export(trajectory, tmp_path):
    path, res = trajectory
    assert main(["export", str(path), "--vtk", "-o", str(tmp_path / "vtk")]) == 0
    script = tmp_path / "pv.py"
    script.write_text(PV_CHECK)
    p = subprocess.run(["pvpython", str(script), str(path.with_suffix(".xdmf").resolve()),
                        str((tmp_path / "vtk" / "run.pvd").resolve())],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-3000:]
    rows = [line.split() for line in p.stdout.splitlines()
            if line.split() and line.split()[0].endswith("Reader") or line.startswith("Xdmf3")]
    assert {r[0] for r in rows} == {"Xdmf3ReaderS", "Xdmf3ReaderT", "XDMFReader", "PVDReader"}
    x = res.positions[-1]
    for r in rows:
        assert int(r[1]) == res.t.size and int(r[2]) == res.N + 1 and int(r[3]) == res.N
        xmin, xmax, ymin, ymax = map(float, r[4:8])
        assert abs(xmin - x[:, 0].min()) < 1e-12 and abs(ymax - x[:, 1].max()) < 1e-12
