"""`counterbend run` imports only what the command needs (start-up time of every run):
not the plotting, fitting or sweep packages, nor the libraries only they use, and no
scipy module beyond those numba itself imports for its first compiled call."""
import json
import subprocess
import sys

#: modules a `counterbend run` of an actuation scene must not import: the other
#: subcommands' machinery and the heavy libraries only they (or an optional extra) need
HEAVY = ("matplotlib", "scipy.optimize", "scipy.interpolate", "scipy.integrate", "xarray",
         "h5netcdf", "netCDF4", "dask", "distributed", "emcee", "pandas", "tables", "vtk",
         "meshio", "counterbend.nonlinear.plotting", "counterbend.nonlinear.fitting.fit",
         "counterbend.nonlinear.fitting.estimator", "counterbend.nonlinear.fitting.models",
         "counterbend.nonlinear.sweep.run", "counterbend.nonlinear.sweep.store",
         "counterbend.validation")

SCENE = """
[bundle]
mu = 100.0
gamma = 0.0
Sp = 4.0

[scene]
kind = "actuation"
amplitude = 0.2
periods = 1
start = "linear"

[numerics]
N = 16

[output]
frames = 3
"""

# the command in a fresh interpreter, as the console script runs it; then the heavy
# modules it left in sys.modules
WRAPPER = """
import json, sys
from counterbend.nonlinear.cli import main
code = main(sys.argv[1:])
heavy = %r
print(json.dumps(sorted(m for m in sys.modules if m.startswith("scipy"))))
print(json.dumps(sorted(m for m in sys.modules if any(m == h or m.startswith(h + ".")
                                                   for h in heavy))))
sys.exit(code)
"""

# numba's own floor: the scipy modules its import and its first compiled call load
# (numba.np.arraymath imports scipy.linalg.cython_blas for its BLAS check)
FLOOR = """
import json, sys
import numpy, h5py, numba
numba.njit(lambda x: x + 1.0)(1.0)
print(json.dumps(sorted(m for m in sys.modules if m.startswith("scipy"))))
"""


def test_run_imports_no_plotting_fitting_or_sweep(tmp_path):
    scene = tmp_path / "small.toml"
    scene.write_text(SCENE)
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", WRAPPER % (HEAVY,), "run",
                          str(scene), "-o", str(tmp_path / "small.h5")],
                         capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "Upsilon_x" in out.stdout               # the summary ran too
    *_, scipy_modules, heavy = out.stdout.strip().splitlines()
    assert json.loads(heavy) == []
    floor = subprocess.run([sys.executable, "-c", FLOOR], capture_output=True, text=True,
                           cwd=tmp_path)
    assert floor.returncode == 0, floor.stderr
    extra = set(json.loads(scipy_modules)) - set(json.loads(floor.stdout.strip().splitlines()[-1]))
    assert not extra, f"counterbend run imports scipy modules numba does not: {sorted(extra)}"
