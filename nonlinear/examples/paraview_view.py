"""Open a run in ParaView, colour the bundle by its sliding, save a picture (pvpython).

    counterbend run                                      # writes actuation.h5 + actuation.xdmf
    pvpython --force-offscreen-rendering nonlinear/examples/paraview_view.py actuation.xdmf [--out DIR]

Every `counterbend run` writes an XDMF description beside its trajectory (`run.xdmf`,
`run.xdmf.h5`); ParaView opens it with its "Xdmf3 Reader S": every frame is a polyline of
N segments with the cell data `theta` and `sliding`. This script does what you would do
by hand (File > Open, pick the reader, colour by `sliding`, go to the last frame) and
saves paraview_view.png. Run by a Python without ParaView, it says so in one line and
exits 0. (From ParaView's GUI: View > Python Shell > Run Script.)
"""
import argparse
import os
import sys

try:
    from paraview import simple as pv
except ImportError:
    print("skipped: ParaView is not available to this Python; run the script with pvpython")
    sys.exit(0)

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("xdmf", nargs="?", default="actuation.xdmf", help="the run's .xdmf file")
ap.add_argument("--quick", action="store_true", help="a smaller picture")
ap.add_argument("--out", default=".", help="directory for the picture (default: here)")
args = ap.parse_args()
if not os.path.isfile(args.xdmf):
    sys.exit(f"{args.xdmf}: no such file; make one with `counterbend run` first")

# ParaView 5.11's Xdmf3 readers misjoin a bare relative file name: give it an absolute one
reader = pv.Xdmf3ReaderS(FileName=[os.path.abspath(args.xdmf)])
reader.UpdatePipelineInformation()
times = reader.TimestepValues
view = pv.GetActiveViewOrCreate("RenderView")
view.ViewTime = times[-1]
shown = pv.Show(reader, view)
shown.LineWidth = 4.0
pv.ColorBy(shown, ("CELLS", "sliding"))
shown.RescaleTransferFunctionToDataRange(True, False)
shown.SetScalarBarVisibility(view, True)
view.InteractionMode = "2D"
view.ResetCamera()
path = os.path.join(args.out, "paraview_view.png")
pv.SaveScreenshot(path, view, ImageResolution=[600, 300] if args.quick else [1200, 600])
info = reader.GetDataInformation()
print(f"{os.path.basename(args.xdmf)}: {len(times)} frames, {info.GetNumberOfCells()} segments, "
      f"coloured by sliding at t = {times[-1]:.4g}")
print(f"wrote {path}")
