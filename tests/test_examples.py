"""The gallery (nonlinear/examples/*.py) runs as a user runs it: each script at reduced
size (--quick) in a subprocess from an empty directory, exit status 0, its figure written,
and the facts it prints true to a tolerance (the physics, not the wording)."""
import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

from counterbend.linear import propulsive_force

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(ROOT, "nonlinear", "examples")
SCRIPTS = sorted(f for f in os.listdir(EXAMPLES) if f.endswith(".py"))
TIMEOUT = 600


def _numbers(pattern, text):
    """The float groups of the one match of ``pattern`` in ``text``."""
    found = re.findall(pattern, text)
    assert len(found) == 1, f"{pattern!r}: {len(found)} matches in\n{text}"
    groups = found[0] if isinstance(found[0], tuple) else (found[0],)
    return [float(g) for g in groups]


def check_paper_fig2(out):
    for mu in (0.0, 100.0):
        lin, sim = _numbers(rf"mu = {mu:g}: Upsilon_x linear ([-+.\d]+), simulator ([-+.\d]+)", out)
        assert lin == pytest.approx(propulsive_force(4.0, mu, 0.0, 0.4362), abs=1e-4)
        assert sim == pytest.approx(lin, rel=0.05)            # nonlinear + O(h^2) at N = 40


def check_large_amplitude(out):
    rows = re.findall(r"A = ([.\d]+) rad: Upsilon_x/A\^2 = [-+.\d]+ \(linear [-+.\d]+, ([-+.\d]+) %\), "
                      r"tip amplitude/A = [.\d]+ \(linear [.\d]+, ([-+.\d]+) %\)", out)
    dev = {float(a): (float(f), float(t)) for a, f, t in rows}
    assert min(dev) <= 0.1 and max(dev) >= 1.2, out
    assert abs(dev[min(dev)][0]) < 3 and abs(dev[min(dev)][1]) < 1    # small A: linear theory + O(h^2)
    assert -35 < dev[max(dev)][0] < -10 and abs(dev[max(dev)][1]) < 5  # 1.2 rad: Upsilon_x falls


def check_relaxation_law(out):
    for gamma, law in ((0, 2), (1, 3)):
        sim, lin, off = _numbers(rf"gamma = {gamma}: tau_1 ~ L\^([.\d]+) between .*? \(linear theory "
                                 rf"L\^([.\d]+)\); the simulator's tau_1 is within ([.\d]+) %", out)
        assert sim == pytest.approx(lin, abs=0.05) and abs(lin - law) < 0.15 and off < 5


def check_probe_experiment(out):
    for gamma, expected in ((0, 0.986), (0.5, 0.567), (1, 0.092)):
        ratio, = _numbers(rf"gamma = {gamma:g}: counterbend ratio ([.\d]+)", out)
        assert ratio == pytest.approx(expected, abs=0.01)


def check_free_swimmer(out):
    U, lin = _numbers(r"swimming speed U = ([.\d]+) L omega \(head first\), linear theory ([.\d]+)", out)
    assert U == pytest.approx(0.01116, rel=0.02) and lin == pytest.approx(0.01467, rel=1e-3)
    rate, = _numbers(r"rotation rate ([-+.\de]+) \(zero by symmetry\)", out)
    assert abs(rate) < 1e-6


def check_fit_probe(out):
    for name in ("mu", "gamma"):
        assert re.search(rf"^{name} = [.\d]+, 95 % interval \[[.\d]+, [.\d]+\] \(truth [.\d]+, inside\)",
                         out, re.M), out
    bias, = _numbers(r"linear-theory fit of the same data: mu = [.\d]+ \(([-+\d]+) %\)", out)
    assert bias > 5                                            # the linear theory is biased here


def check_small_atlas(out):
    assert _numbers(r"failed: (\d+)", out) == [0.0]
    A, = _numbers(r"Sp = 4: Upsilon_x departs from the linear theory by 1 % at A = ([.\d]+) rad", out)
    assert 0.1 < A < 0.6


def check_self_organised_beating(out):
    w, w_lin, tip, d, d_lin = _numbers(
        r"beat frequency ([.\d]+) /T \(linear onset omega\* ([.\d]+) /T\), tip amplitude "
        r"([.\d]+) rad, wave direction ([-+\d]+) \(linear ([-+\d]+);", out)
    assert d == d_lin == -1 and 0.05 < tip < 0.2 and 0.8 < w / w_lin < 1.0   # nonlinear shift
    U, d = _numbers(r"swimming speed U = ([-+.\de]+) L omega \(head first\), wave direction "
                    r"([-+\d]+)", out)
    assert U > 1e-5 and d == 1


def check_paraview_view(out):
    assert out.startswith("skipped: ParaView") or re.search(r"\d+ frames, \d+ segments, coloured by sliding", out)


CHECKS = {name[len("check_"):] + ".py": f for name, f in globals().items() if name.startswith("check_")}


def _run(script, folder):
    """Run one example at reduced size from ``folder``; (returncode, stdout + stderr)."""
    cmd = [sys.executable, os.path.join(EXAMPLES, script), "--quick"]
    if script == "paraview_view.py" and shutil.which("pvpython"):
        subprocess.run([sys.executable, "-c", "import sys; from counterbend.nonlinear.cli import main; "
                        "sys.exit(main(['run', '--quiet']))"], cwd=folder, check=True,
                       capture_output=True, timeout=TIMEOUT)
        cmd = ["pvpython", "--force-offscreen-rendering", os.path.join(EXAMPLES, script),
               "actuation.xdmf", "--quick"]
    env = dict(os.environ, COUNTERBEND_QUICK="1", MPLBACKEND="Agg")
    p = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=TIMEOUT, env=env)
    return p.returncode, p.stdout, p.stderr


#: the examples the default run keeps: one driven beat against the linear theory and the
#: ParaView script; the others (fits, sweeps, relaxation laws, the paper's figure, the
#: free swimmer and user_term.py, which tests/test_swimmer.py and tests/test_user_term.py
#: run from the command line too; a few seconds each) in the slow step
DEFAULT = {"large_amplitude.py", "paraview_view.py"}


@pytest.fixture(scope="module")
def runs(request, tmp_path_factory):
    """Every example this session selected, two at a time (each is one process on one
    core)."""
    chosen = sorted({item.callspec.params["script"] for item in request.session.items
                     if getattr(item, "originalname", None) == "test_example_runs_and_says_what_it_shows"})
    folders = {s: tmp_path_factory.mktemp(s[:-3]) for s in chosen}
    with ThreadPoolExecutor(max_workers=2) as pool:
        done = {s: pool.submit(_run, s, str(folders[s])) for s in chosen}
    return {s: (folders[s], *f.result()) for s, f in done.items()}


def test_every_example_is_checked_or_known():
    """A new example needs its facts here; the core engineer's user_term.py prints its own."""
    assert set(CHECKS) <= set(SCRIPTS), set(CHECKS) - set(SCRIPTS)
    assert DEFAULT <= set(SCRIPTS), DEFAULT - set(SCRIPTS)
    assert len(CHECKS) >= 8


@pytest.mark.parametrize("script", [s if s in DEFAULT else pytest.param(s, marks=pytest.mark.slow)
                                    for s in SCRIPTS])
def test_example_runs_and_says_what_it_shows(runs, script):
    folder, code, out, err = runs[script]
    assert code == 0, out + err[-3000:]
    check = CHECKS.get(script)
    if check is None:
        return                                         # an example without a figure to check
    check(out)
    if not out.startswith("skipped"):
        figure = re.search(r"^wrote (\S+\.png)$", out, re.M)
        assert figure, out
        path = os.path.join(folder, figure.group(1))
        assert os.path.isfile(path) and os.path.getsize(path) > 10_000


def test_examples_are_not_package_modules():
    """The scripts sit beside the shipped scene files but are not imported or installed:
    the package data is the scene files only."""
    import tomllib
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as fh:
        data = tomllib.load(fh)["tool"]["setuptools"]["package-data"]["counterbend.nonlinear"]
    assert all(not p.endswith(".py") for p in data)
    assert not os.path.exists(os.path.join(EXAMPLES, "__init__.py"))
