"""The whole call, not only the integrator: the targets of issue 22, measured in one run.

    python validation/bench_call.py [--parts a b c d] [--repeats 9] [--quick]
        [--baseline-tree DIR] [--out validation/results/bench_call.md] [--render JSON]

The case is the paper's (actuation, mu = 100, gamma = 0, Sp = 4, A = 0.4362 rad, from the
linear periodic solution, rtol 1e-6, atol 1e-8, method auto = CompiledBDF), called as a
user calls it: ``counterbend.nonlinear.simulate`` with its defaults (101 frames, every
observable) unless said otherwise.  Variants are timed alternately (the machine is shared:
noise hits all alike) and reported as medians; ratios come from the same run.

a. recording: default recording against ``observables=()`` at N = 40 (10 beats) and
   N = 1000 (2 beats); the cost ratio (target <= 1.15).
b. fixed cost per call at N = 40: t(1 beat) / marginal beat, the marginal beat being
   (t(11 beats) - t(1 beat)) / 10 with the same recording (target <= 4 with the defaults);
   the breakdown of a one-beat call into phases (timers wrapped around the driver's
   functions, exclusive times: nested phases are subtracted) and a cProfile of it.
c. ``counterbend run`` of the shipped scene (kernels cached) against
   ``python -c "import numpy, h5py, numba"``: fresh processes, alternating; the ratio
   (target <= 2); and a cProfile of one such process (imports, kernel cache loads, run).
d. the first compile after install: a fresh ``counterbend run`` with an empty
   NUMBA_CACHE_DIR; its CPU time (target <= 12 s) and every kernel specialisation it
   compiles (numba's ``numba:compile`` events, exclusive of nested compiles).

Clocks: in-process times are CPU time of the process (``time.process_time_ns``; the
solver is single-threaded and calls no BLAS) with the wall clock (``perf_counter_ns``)
beside; fresh processes by their CPU time (user + system, ``os.wait4``) with the wall
time beside.  The table is written as Markdown (and the raw numbers as JSON beside it),
stamped with the machine, its load and the date.
"""
from __future__ import annotations

import argparse
import cProfile
import datetime
import io
import json
import os
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

from counterbend.nonlinear import Actuation, BundleParameters, simulate
from counterbend.validation._record import write_results

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_OUT = os.path.join(HERE, "results", "bench_call.md")
PARAMS = dict(mu=100.0, gamma=0.0, Sp=4.0)
AMPLITUDE = 0.4362

TITLE = "The whole call: issue 22's targets"
TARGETS = {"recording_ratio": 1.15, "fixed_beats": 4.0, "run_ratio": 2.0,
           "first_compile_cpu_s": 12.0}


# ---------------------------------------------------------------------------
# clocks
# ---------------------------------------------------------------------------
def timed(fn):
    """(cpu_s, wall_s) of one call of fn()."""
    c0, w0 = time.process_time_ns(), time.perf_counter_ns()
    fn()
    return (time.process_time_ns() - c0) * 1e-9, (time.perf_counter_ns() - w0) * 1e-9


def alternate(variants, repeats):
    """{name: {"cpu": [...], "wall": [...]}}: each variant once per round, the order
    reversed every other round; one untimed warm-up call of each first."""
    for fn in variants.values():
        fn()
    out = {k: {"cpu": [], "wall": []} for k in variants}
    names = list(variants)
    for r in range(repeats):
        for name in (names if r % 2 == 0 else names[::-1]):
            cpu, wall = timed(variants[name])
            out[name]["cpu"].append(cpu)
            out[name]["wall"].append(wall)
    return out


def med(xs):
    return statistics.median(xs) if xs else float("nan")


def call(N, beats, observables=None, **kw):
    scene = Actuation(amplitude=AMPLITUDE, periods=beats, start="linear")
    opts = dict(N=N, **kw)
    if observables is not None:
        opts["observables"] = observables

    def run():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return simulate(BundleParameters(**PARAMS), scene, **opts)
    return run


# ---------------------------------------------------------------------------
# a. recording
# ---------------------------------------------------------------------------
def part_a(repeats):
    rows = []
    for N, beats, reps in ((40, 10, repeats), (1000, 2, repeats)):
        t = alternate({"default": call(N, beats), "none": call(N, beats, ())}, reps)
        d, n = med(t["default"]["cpu"]), med(t["none"]["cpu"])
        rows.append(dict(N=N, beats=beats, repeats=reps, default_cpu_s=d, none_cpu_s=n,
                         default_wall_s=med(t["default"]["wall"]),
                         none_wall_s=med(t["none"]["wall"]), ratio=d / n,
                         per_frame_us=(d - n) / 101 * 1e6))
    return rows


# ---------------------------------------------------------------------------
# b. fixed cost per call: marginal beats, phases, profile
# ---------------------------------------------------------------------------
def fresh(N, beats):
    """The call with mu lowered by 1e-9 relative each time: parameters the linear theory
    has not seen (its linear start solves the linear system anew, nothing kept applies);
    lowered, because above mu = 100 the "auto" grid is graded (another model)."""
    count = [0]
    scene = Actuation(amplitude=AMPLITUDE, periods=beats, start="linear")

    def run():
        count[0] += 1
        params = BundleParameters(**dict(PARAMS, mu=PARAMS["mu"] * (1 - 1e-9 * count[0])))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return simulate(params, scene, N=N)
    return run


def part_b(repeats):
    t = alternate({"1 default": call(40, 1), "11 default": call(40, 11),
                   "1 none": call(40, 1, ()), "11 none": call(40, 11, ()),
                   "1 new": fresh(40, 1), "11 new": fresh(40, 11)}, repeats)
    out = {}
    for rec in ("default", "none", "new"):
        t1, t11 = med(t[f"1 {rec}"]["cpu"]), med(t[f"11 {rec}"]["cpu"])
        marginal = (t11 - t1) / 10
        out[rec] = dict(one_beat_cpu_s=t1, eleven_beats_cpu_s=t11, marginal_beat_cpu_s=marginal,
                        fixed_in_beats=t1 / marginal,
                        one_beat_wall_s=med(t[f"1 {rec}"]["wall"]),
                        eleven_beats_wall_s=med(t[f"11 {rec}"]["wall"]))
    # the integrator's steps: the first beat's start transient against a marginal beat
    s1, s11 = (call(40, b)().stats.steps for b in (1, 11))
    out["steps"] = dict(one_beat=s1, eleven_beats=s11, marginal=(s11 - s1) / 10)
    out["phases"] = phases(call(40, 1), max(repeats, 15))
    out["profile"] = profile_text(call(40, 1), 30)
    return out


#: (phase, module, attribute path): the driver's functions timed in part b; a name that
#: does not exist (the code moved on) is listed as absent, not an error
PHASES = [
    ("simulate (the whole call)", "counterbend.nonlinear.simulation", "run_scene"),
    ("validation: options", "counterbend.nonlinear.estimate", "option_groups"),
    ("validation: error_estimate check", "counterbend.nonlinear.estimate", "check_error_estimate"),
    ("validation: check_inputs", "counterbend.nonlinear.simulation", "check_inputs"),
    ("validation: observables", "counterbend.nonlinear.simulation", "_check_observables"),
    ("validation: max_steps", "counterbend.nonlinear.simulation", "check_max_steps"),
    ("validation: parameter warnings", "counterbend.nonlinear.simulation", "warn_parameters"),
    ("set-up: _Run.__init__ rest (RunInfo, trackers' start, buffers)",
     "counterbend.nonlinear.simulation", "_Run.__init__"),
    ("model build: grid", "counterbend.nonlinear.simulation", "scene_grid"),
    ("model build: grid ratio", "counterbend.nonlinear.simulation", "grid_ratio"),
    ("model build and linear start (scene_build: the cached model, the start's copy)",
     "counterbend.nonlinear.simulation", "scene_build"),
    ("model build: method resolution", "counterbend.nonlinear.solvers",
     "StiffIntegrator.resolved_method"),
    ("recording set-up: frame schedule", "counterbend.nonlinear.simulation", "frame_schedule"),
    ("loop: integrate rest (Python loop, progress, checks)", "counterbend.nonlinear.simulation",
     "_Run.integrate"),
    ("solver: set-up (make_solver)", "counterbend.nonlinear.solvers", "StiffIntegrator.make_solver"),
    ("solver: steps (compiled)", "counterbend.nonlinear._executors", "LoopSolver.step"),
    ("solver: dense output object", "counterbend.nonlinear._executors", "LoopSolver.dense_output"),
    ("dense evaluation (frames and analysis samples)", "counterbend.nonlinear._executors",
     "HistoryDense.__call__"),
    ("result: analysis samples (DenseSample rest)", "counterbend.nonlinear.simulation",
     "DenseSample.__call__"),
    ("recording: _Frames.add rest", "counterbend.nonlinear.simulation", "_Frames.add"),
    ("recording: record_block rest (groups, dicts, sliding, energies)",
     "counterbend.nonlinear.simulation", "record_block"),
    ("recording: block plan (once per model)", "counterbend.nonlinear._observables", "_Plan.__init__"),
    ("recording: rates y' of the frames (compiled rhs)", "counterbend.nonlinear._observables",
     "Rows._rates"),
    ("recording: base of the frames (compiled)", "counterbend.nonlinear._observables", "Rows._base"),
    ("recording: positions, rates and fluid load in one pass (compiled)",
     "counterbend.nonlinear._observables", "Rows._kinematic"),
    ("recording: positions (compiled)", "counterbend.nonlinear._observables", "joint_rows"),
    ("recording: fluid force and torque (compiled)", "counterbend.nonlinear._observables",
     "bundle_load_rows"),
    ("recording: blocks to trackers (flush)", "counterbend.nonlinear.simulation", "_Frames.flush"),
    ("result: _Run.finish rest (stats, trackers' finish)", "counterbend.nonlinear.simulation",
     "_Run.finish"),
    ("result: frames concatenated", "counterbend.nonlinear.observers", "FrameRecorder.arrays"),
    ("result: SimulationResult", "counterbend.nonlinear.result", "SimulationResult.__init__"),
    ("result: scene analysis rest (FFT rates, drag, harmonics)",
     "counterbend.nonlinear.scenes.actuation", "Actuation.analyse"),
    ("result: analysis drag forces", "counterbend.nonlinear.model", "Model.total_drag_forces"),
    ("user: BundleParameters (validation)", "counterbend.nonlinear.parameters",
     "BundleParameters.__post_init__"),
]


class _PhaseTimer:
    """Wraps functions with CPU and wall timers; exclusive times (a phase's time less the
    time of the wrapped phases it calls)."""

    def __init__(self):
        self.cpu, self.wall, self.calls = {}, {}, {}
        self.stack = []
        self.undo = []
        self.absent = []

    def wrap(self, label, module, path):
        import functools
        import importlib
        try:
            owner = importlib.import_module(module)
            *heads, attr = path.split(".")
            for h in heads:
                owner = getattr(owner, h)
            fn = owner.__dict__[attr] if isinstance(owner, type) else getattr(owner, attr)
        except (ImportError, AttributeError, KeyError):
            self.absent.append(f"{module}.{path}")
            return
        timer = self

        @functools.wraps(fn)
        def timed_fn(*args, **kwargs):
            timer.stack.append([0, 0])
            c0, w0 = time.process_time_ns(), time.perf_counter_ns()
            try:
                return fn(*args, **kwargs)
            finally:
                dc, dw = time.process_time_ns() - c0, time.perf_counter_ns() - w0
                child = timer.stack.pop()
                timer.cpu[label] = timer.cpu.get(label, 0) + dc - child[0]
                timer.wall[label] = timer.wall.get(label, 0) + dw - child[1]
                timer.calls[label] = timer.calls.get(label, 0) + 1
                if timer.stack:
                    timer.stack[-1][0] += dc
                    timer.stack[-1][1] += dw

        setattr(owner, attr, timed_fn)
        self.undo.append((owner, attr, fn))

    def restore(self):
        for owner, attr, fn in reversed(self.undo):
            setattr(owner, attr, fn)


def _timer_overhead():
    """CPU µs one timed call adds (a wrapped no-op against the bare one)."""
    import types
    mod = types.ModuleType("_bench_noop")
    mod.f = lambda: None
    sys.modules[mod.__name__] = mod
    n, costs = 20000, []
    try:
        for wrapped in (True, False):
            pt = _PhaseTimer()
            if wrapped:
                pt.wrap("noop", mod.__name__, "f")
            c0 = time.process_time_ns()
            for _ in range(n):
                mod.f()
            costs.append(time.process_time_ns() - c0)
            pt.restore()
    finally:
        del sys.modules[mod.__name__]
    return (costs[0] - costs[1]) / n / 1e3


def phases(fn, repeats):
    """Median exclusive time per phase over ``repeats`` calls (µs), calls per call."""
    fn()
    per = []
    absent = []
    for _ in range(repeats):
        pt = _PhaseTimer()
        for label, module, path in PHASES:
            pt.wrap(label, module, path)
        try:
            c0, w0 = time.process_time_ns(), time.perf_counter_ns()
            fn()
            total = (time.process_time_ns() - c0, time.perf_counter_ns() - w0)
        finally:
            pt.restore()
        absent = pt.absent
        per.append((pt, total))
    rows = []
    for label, _, _ in PHASES:
        if label not in per[0][0].cpu:
            continue
        rows.append(dict(phase=label, cpu_us=med([p.cpu.get(label, 0) for p, _ in per]) / 1e3,
                         wall_us=med([p.wall.get(label, 0) for p, _ in per]) / 1e3,
                         calls=per[0][0].calls.get(label, 0)))
    total_cpu = med([t[0] for _, t in per]) / 1e3
    total_wall = med([t[1] for _, t in per]) / 1e3
    covered = sum(r["cpu_us"] for r in rows)
    rows.append(dict(phase="outside simulate's driver (estimate.simulate, timer overhead)",
                     cpu_us=total_cpu - covered, wall_us=float("nan"), calls=1))
    timed_calls = sum(per[0][0].calls.values())
    return dict(rows=rows, total_cpu_us=total_cpu, total_wall_us=total_wall, absent=absent,
                repeats=repeats, timed_calls=timed_calls, overhead_us=_timer_overhead())


def profile_text(fn, repeats, top=25):
    fn()
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(repeats):
        fn()
    prof.disable()
    s = io.StringIO()
    st = pstats.Stats(prof, stream=s)
    st.sort_stats("tottime").print_stats(top)
    text = s.getvalue()
    return text[text.find("   ncalls"):].rstrip() + f"\n({repeats} calls)"


# ---------------------------------------------------------------------------
# c. the command against the bare imports; d. the first compile
# ---------------------------------------------------------------------------
def _console_script():
    exe = os.path.join(os.path.dirname(sys.executable), "counterbend")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "counterbend.nonlinear.cli"]


def _process(cmd, cwd, env=None):
    """(cpu_s, wall_s, returncode) of a fresh process (user + system time, os.wait4)."""
    w0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    err = p.stderr.read()
    _, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    p.stderr.close()
    if p.returncode != 0:
        raise RuntimeError(f"{cmd} failed ({p.returncode}): {err.decode()[-500:]}")
    return ru.ru_utime + ru.ru_stime, time.perf_counter() - w0, p.returncode


BARE = [sys.executable, "-c", "import numpy, h5py, numba"]

#: the least a process that calls one cached numba kernel costs: the bare imports, numba's
#: target set-up (its first compiled call imports numba.np.arraymath, which imports
#: scipy.linalg for its BLAS check) and one cache load
FLOOR_KERNEL = """import numba

@numba.njit(cache=True)
def one(x):
    return x + 1.0
"""
FLOOR = "import numpy, h5py, numba, sys; sys.path.insert(0, sys.argv[1]); import floor_kernel; floor_kernel.one(1.0)"

#: the floor by term: a fresh process's CPU time at each stage of numba's first call,
#: the import numba's BLAS check makes (numba.np.arraymath -> scipy.linalg.cython_blas ->
#: scipy.linalg -> scipy._lib._array_api, whose vendored array_api_compat clones numpy:
#: every lazy numpy submodule, numpy.f2py with charset_normalizer, numpy.testing with
#: unittest, ...) split from the rest of numba's registries (importing them first in the
#: same order costs what the import chain costs, nothing more)
FLOOR_STAGES = r"""
import json, sys, time
t = time.process_time
m = [("interpreter start-up", t())]
import numpy, h5py, numba
m.append(("import numpy, h5py, numba", t()))
import numpy.f2py
m.append(("numba's BLAS check: numpy.f2py (numpy's lazy submodule; charset_normalizer)", t()))
import numpy.testing
m.append(("numba's BLAS check: numpy.testing (unittest)", t()))
import numpy.ma, numpy.ctypeslib, numpy.polynomial, numpy.random, numpy.rec, numpy.char
m.append(("numba's BLAS check: numpy.ma, numpy.ctypeslib and the other lazy submodules", t()))
import scipy.linalg.cython_blas
m.append(("numba's BLAS check: scipy.linalg itself", t()))
from numba.core.registry import cpu_target
cpu_target.target_context.refresh()
m.append(("numba's target set-up, the rest (its registries: numba.np, typed, ...)", t()))
sys.path.insert(0, sys.argv[2])
import floor_kernel
floor_kernel.one(1.0)
m.append(("one cached kernel loaded and called", t()))
steps = [dict(stage=b, cpu_s=y - x) for (_, x), (b, y) in zip(m, m[1:])]
steps[0:0] = [dict(stage=m[0][0], cpu_s=m[0][1])]
json.dump(steps, open(sys.argv[1], "w"))
"""

#: a fresh `counterbend run` with the CPU time read at its stages (no profiler: its
#: overhead would distort the imports), kernel cache loads timed by a wrapper
PHASED_RUN = r"""
import json, sys, time
marks = [("interpreter start-up", time.process_time())]
import numpy, h5py, numba
marks.append(("import numpy, h5py, numba", time.process_time()))
from counterbend.nonlinear import cli, estimate, h5md, xdmf, scenefile, restarting
marks.append(("import counterbend (the modules run uses)", time.process_time()))
from numba.core.registry import cpu_target
cpu_target.target_context.refresh()
marks.append(("numba's target set-up (first compiled call)", time.process_time()))
from numba.core import caching
loads = [0.0, 0]
load = caching.Cache.load_overload

def timed_load(self, *args, **kwargs):
    c = time.process_time()
    try:
        return load(self, *args, **kwargs)
    finally:
        loads[0] += time.process_time() - c
        loads[1] += 1

caching.Cache.load_overload = timed_load
code = cli.main(["run", "--force"])
marks.append(("the run (parse, simulate, write, summary)", time.process_time()))
steps = [dict(stage=b, cpu_s=y - x) for (_, x), (b, y) in zip(marks, marks[1:])]
steps[0:0] = [dict(stage=marks[0][0], cpu_s=marks[0][1])]
json.dump(dict(steps=steps, cache_loads=loads[1], cache_load_s=loads[0], code=code),
          open(sys.argv[1], "w"))
"""


#: (phase, module, attribute path) of a warm in-process `counterbend run` (part c)
RUN_PHASES = [
    ("whole command (cli.main)", "counterbend.nonlinear.cli", "main"),
    ("parser", "counterbend.nonlinear.cli", "build_parser"),
    ("scene file (TOML, checks)", "counterbend.nonlinear.scenefile", "load_scene_text"),
    ("H5MD writer: open, lock, metadata", "counterbend.nonlinear.h5md", "H5MDWriter.__init__"),
    ("H5MD writer: start (file laid out)", "counterbend.nonlinear.h5md", "H5MDWriter.start"),
    ("H5MD writer: frames", "counterbend.nonlinear.h5md", "H5MDWriter.frames"),
    ("H5MD writer: finish", "counterbend.nonlinear.h5md", "H5MDWriter.finish"),
    ("XDMF writer: start", "counterbend.nonlinear.xdmf", "XDMFWriter.start"),
    ("XDMF writer: frames", "counterbend.nonlinear.xdmf", "XDMFWriter.frames"),
    ("XDMF writer: finish", "counterbend.nonlinear.xdmf", "XDMFWriter.finish"),
    ("simulate: set-up (_Run.__init__ rest)", "counterbend.nonlinear.simulation", "_Run.__init__"),
    ("simulate: model build and linear start", "counterbend.nonlinear.simulation",
     "scene_build"),
    ("simulate: integrate rest (loop, steps)", "counterbend.nonlinear.simulation",
     "_Run.integrate"),
    ("simulate: recording (observe)", "counterbend.nonlinear.simulation", "observe"),
    ("simulate: finish rest (result, analysis)", "counterbend.nonlinear.simulation",
     "_Run.finish"),
    ("summary (report.summary_lines, linear theory)", "counterbend.nonlinear.cli", "_summary"),
]


def warm_run_phases(repeats=5):
    """Exclusive CPU per phase of `counterbend run` called in-process after a first
    call (kernels loaded): what is left once the process has started."""
    from counterbend.nonlinear import cli
    with tempfile.TemporaryDirectory() as tmp:
        here = os.getcwd()
        os.chdir(tmp)
        try:
            def once():
                with open(os.devnull, "w") as null:
                    old, sys.stdout, sys.stderr = (sys.stdout, sys.stderr), null, null
                    try:
                        cli.main(["run", "--force"])
                    finally:
                        sys.stdout, sys.stderr = old
            once()
            per = []
            for _ in range(repeats):
                pt = _PhaseTimer()
                for label, module, path in RUN_PHASES:
                    pt.wrap(label, module, path)
                try:
                    once()
                finally:
                    pt.restore()
                per.append(pt)
        finally:
            os.chdir(here)
    rows = [dict(phase=label, cpu_ms=med([p.cpu.get(label, 0) for p in per]) / 1e6,
                 calls=per[0].calls.get(label, 0)) for label, _, _ in RUN_PHASES
            if label in per[0].cpu]
    return dict(rows=rows, absent=per[0].absent, repeats=repeats)


def _bytecode_env(tmp):
    """The environment with Python's bytecode cached (in ``tmp``), as after an install:
    pip writes .pyc files, while this session's PYTHONDONTWRITEBYTECODE=1 would make every
    process recompile counterbend's sources."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = os.path.join(tmp, "pycache")
    return env


def part_c(repeats, baseline=None):
    """``baseline``: a folder holding another tree as ``counterbend/linear`` and
    ``counterbend/nonlinear`` (e.g. ``git archive COMMIT linear nonlinear`` unpacked in
    ``DIR/counterbend``), run from PYTHONPATH beside this tree's command."""
    with tempfile.TemporaryDirectory() as tmp:
        env = _bytecode_env(tmp)
        nobc = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
        with open(os.path.join(tmp, "floor_kernel.py"), "w") as fh:
            fh.write(FLOOR_KERNEL)
        run = _console_script() + ["run", "--force"]
        kinds = {"run": (run, env), "bare": (BARE, env),
                 "floor": ([sys.executable, "-c", FLOOR, tmp], env),
                 "run, no bytecode cache": (run, nobc)}
        if baseline:
            kinds["run, baseline tree"] = ([sys.executable, "-m", "counterbend.nonlinear.cli",
                                            "run", "--force"],
                                           dict(env, PYTHONPATH=os.path.abspath(baseline)))
        for cmd, e in kinds.values():              # kernels and bytecode cached, file there
            _process(cmd, tmp, e)
        times = {k: [] for k in kinds}
        names = list(kinds)
        for r in range(repeats):
            for name in (names if r % 2 == 0 else names[::-1]):
                cpu, wall, _ = _process(*kinds[name][:1], tmp, kinds[name][1])
                times[name].append((cpu, wall))
        stages, floor = [], []
        for _ in range(3):
            out = os.path.join(tmp, "stages.json")
            _process([sys.executable, "-c", PHASED_RUN, out], tmp, env)
            with open(out) as fh:
                stages.append(json.load(fh))
            _process([sys.executable, "-c", FLOOR_STAGES, out, tmp], tmp, env)
            with open(out) as fh:
                floor.append(json.load(fh))
    cpu = {k: med([c for c, _ in v]) for k, v in times.items()}
    wall = {k: med([w for _, w in v]) for k, v in times.items()}
    steps = [dict(stage=st["stage"], cpu_s=med([s["steps"][i]["cpu_s"] for s in stages]))
             for i, st in enumerate(stages[0]["steps"])]
    floor_steps = [dict(stage=st["stage"], cpu_s=med([f[i]["cpu_s"] for f in floor]))
                   for i, st in enumerate(floor[0])]
    warm = warm_run_phases()
    return dict(repeats=repeats, cpu_s=cpu, wall_s=wall, ratio_cpu=cpu["run"] / cpu["bare"],
                warm=warm,
                ratio_wall=wall["run"] / wall["bare"], floor_ratio=cpu["floor"] / cpu["bare"],
                command="counterbend run --force", stages=steps, baseline=baseline,
                floor_stages=floor_steps,
                cache_loads=stages[0]["cache_loads"],
                cache_load_s=med([s["cache_load_s"] for s in stages]))


#: the first compile: the shipped scene in a fresh process with an empty kernel cache,
#: every numba:compile event recorded (CPU and wall, exclusive of nested compiles)
FIRST_COMPILE = r"""
import json, sys, time
from numba.core import event

records, stack = [], []

def name(ev):
    d = ev.data["dispatcher"]
    return f"{d.py_func.__module__}.{d.py_func.__qualname__}"

class Compiles(event.Listener):
    def on_start(self, ev):
        stack.append([time.process_time(), time.perf_counter(), 0.0, 0.0, name(ev)])

    def on_end(self, ev):
        c0, w0, cc, cw, kernel = stack.pop()
        dc, dw = time.process_time() - c0, time.perf_counter() - w0
        records.append(dict(kernel=kernel, signature=str(ev.data["args"]), cpu_s=dc - cc,
                            wall_s=dw - cw, cpu_incl_s=dc, depth=len(stack),
                            parent=stack[-1][4] if stack else None))
        if stack:
            stack[-1][2] += dc
            stack[-1][3] += dw

event.register("numba:compile", Compiles())
from counterbend.nonlinear.cli import main
code = main(["run", "--force", "--quiet"])
import numba
from numba.core.registry import CPUDispatcher
kernels = {}
for name, mod in list(sys.modules.items()):
    if name.startswith("counterbend") and mod is not None:
        for obj in vars(mod).values():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                kernels[f"{name}.{obj.py_func.__qualname__}"] = len(obj.overloads)
json.dump(dict(records=records, kernels=kernels, code=code), open(sys.argv[1], "w"))
"""


def part_d():
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(_bytecode_env(tmp), NUMBA_CACHE_DIR=os.path.join(tmp, "numba-cache"))
        out = os.path.join(tmp, "compiles.json")
        cpu, wall, _ = _process([sys.executable, "-c", FIRST_COMPILE, out], tmp, env)
        with open(out) as fh:
            data = json.load(fh)
        # the same process, cache now warm: what the rest (imports, run) costs
        cpu_warm, wall_warm, _ = _process([sys.executable, "-c", FIRST_COMPILE, out], tmp, env)
    recs = data["records"]
    by_kernel = {}
    for r in recs:
        k = by_kernel.setdefault(r["kernel"], dict(kernel=r["kernel"], specialisations=0,
                                                   cpu_s=0.0, wall_s=0.0))
        k["specialisations"] += 1
        k["cpu_s"] += r["cpu_s"]
        k["wall_s"] += r["wall_s"]
    for r in recs:                  # the counterbend kernel whose compile pulled r in
        k, parent = r, r["parent"]
        while parent is not None and not k["kernel"].startswith("counterbend"):
            k = next((q for q in recs if q["kernel"] == parent), None)
            parent = k["parent"] if k else None
        r["for"] = k["kernel"] if k and k["kernel"].startswith("counterbend") else None
    for k in by_kernel.values():
        k["pulled_in_by"] = sorted({r["for"] for r in recs if r["kernel"] == k["kernel"]
                                    and r["for"] and r["for"] != k["kernel"]})
    kernels = sorted(by_kernel.values(), key=lambda k: -k["cpu_s"])
    own = [r for r in recs if r["kernel"].startswith("counterbend")]
    lib = [r for r in recs if not r["kernel"].startswith("counterbend")]
    return dict(cpu_s=cpu, wall_s=wall, cpu_warm_s=cpu_warm, wall_warm_s=wall_warm,
                own_cpu_s=sum(r["cpu_s"] for r in own), own_specialisations=len(own),
                own_kernels=len({r["kernel"] for r in own}),
                own_layout_twins=len(own) - len({r["kernel"] for r in own}),
                lib_cpu_s=sum(r["cpu_s"] for r in lib), lib_specialisations=len(lib),
                compile_cpu_s=sum(r["cpu_s"] for r in recs),
                specialisations=len(recs), kernels_compiled=len(kernels),
                kernels_defined=len(data["kernels"]),
                specialisations_total=sum(data["kernels"].values()), kernels=kernels,
                specialisation_list=sorted(recs, key=lambda r: -r["cpu_s"]))


# ---------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------
def run_info():
    """What this report adds to _record's stamp: the usable cores, h5py, the load, the time."""
    import h5py
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return dict(usable_cores=usable, h5py=h5py.__version__, load_start=_load(),
                date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"))


def _load():
    return list(os.getloadavg()) if hasattr(os, "getloadavg") else None


def _mark(value, target):
    return "meets" if value <= target else "misses"


def settings_text(res):
    """The results file's settings paragraph: the case, the clocks, the loads."""
    m = res["run"]
    loads = "load average " + ", then ".join(
        f"{', '.join(f'{x:.2f}' for x in m[k])} at the {w}"
        for k, w in (("load_start", "start"), ("load_end", "end")) if m.get(k))
    return (f"Run at {m['date']} ({m['usable_cores']} usable cores; {loads}; h5py {m['h5py']}). "
            "Case: actuation, mu = 100, gamma = 0, Sp = 4, A = 0.4362 rad, start linear, "
            "rtol 1e-6, atol 1e-8, method auto (CompiledBDF); medians of alternating repeats; "
            "CPU time (process_time, or user + system of a child process) unless marked wall.")


def markdown(res):
    """The results file's body (the tables) from the numbers of a run."""
    L = []
    summary = []
    if "a" in res:
        for r in res["a"]:
            summary.append((f"default recording / observables=() (N = {r['N']})",
                            f"x{r['ratio']:.2f}", f"<= x{TARGETS['recording_ratio']}",
                            _mark(r["ratio"], TARGETS["recording_ratio"])))
    if "b" in res:
        b = res["b"]["default"]
        summary.append(("one-beat call at N = 40, in marginal beats", f"{b['fixed_in_beats']:.1f}",
                        f"<= {TARGETS['fixed_beats']:g}",
                        _mark(b["fixed_in_beats"], TARGETS["fixed_beats"])))
    if "c" in res:
        c = res["c"]
        summary.append(("`counterbend run` (shipped scene) / bare imports", f"x{c['ratio_cpu']:.2f}"
                        f" (wall x{c['ratio_wall']:.2f}; numba's floor x{c['floor_ratio']:.2f})",
                        f"<= x{TARGETS['run_ratio']:g}",
                        _mark(c["ratio_cpu"], TARGETS["run_ratio"])))
    if "d" in res:
        d = res["d"]
        summary.append(("first compile after install (CPU s)", f"{d['cpu_s']:.1f}",
                        f"<= {TARGETS['first_compile_cpu_s']:g}",
                        _mark(d["cpu_s"], TARGETS["first_compile_cpu_s"])))
    L += ["## Targets", "", "| measure | now | target | |", "|---|---|---|---|"]
    L += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in summary]
    L.append("")
    if "a" in res:
        L += ["## a. Recording cost", "",
              "| N | beats | default CPU s | observables=() CPU s | ratio | per frame (µs) "
              "| default wall s | () wall s |", "|---|---|---|---|---|---|---|---|"]
        for r in res["a"]:
            L.append(f"| {r['N']} | {r['beats']} | {r['default_cpu_s']:.4f} | "
                     f"{r['none_cpu_s']:.4f} | {r['ratio']:.3f} | {r['per_frame_us']:.0f} | "
                     f"{r['default_wall_s']:.4f} | {r['none_wall_s']:.4f} |")
        L += ["", f"({res['a'][0]['repeats']} / {res['a'][1]['repeats']} repeats; per frame: "
                  "(default - ()) / 101 frames.)", ""]
    if "b" in res:
        b = res["b"]
        L += ["## b. Fixed cost per call (N = 40)", "",
              "| recording | 1 beat (ms) | 11 beats (ms) | marginal beat (ms) | 1 beat in "
              "marginal beats | 1 beat wall (ms) |", "|---|---|---|---|---|---|"]
        names = {"default": "default (101 frames, all)", "none": "observables=()",
                 "new": "default, mu new each call (the linear start solved anew)"}
        for rec in [k for k in names if k in b]:
            r = b[rec]
            L.append(f"| {names[rec]}"
                     f" | {r['one_beat_cpu_s'] * 1e3:.2f} | {r['eleven_beats_cpu_s'] * 1e3:.2f} |"
                     f" {r['marginal_beat_cpu_s'] * 1e3:.3f} | {r['fixed_in_beats']:.1f} |"
                     f" {r['one_beat_wall_s'] * 1e3:.2f} |")
        ph = b["phases"]
        if "steps" in b:
            st = b["steps"]
            L += ["", f"Integrator steps (defaults): {st['one_beat']} in a one-beat call, "
                      f"{st['eleven_beats']} in 11 beats, {st['marginal']:.1f} per marginal "
                      f"beat: the first beat's start transient from the linear start is "
                      f"{st['one_beat'] - st['marginal']:.0f} steps."]
        L += ["", f"Phases of one one-beat call with the defaults (exclusive times, medians of "
                  f"{ph['repeats']} calls; whole call {ph['total_cpu_us'] / 1e3:.2f} ms CPU, "
                  f"{ph['total_wall_us'] / 1e3:.2f} ms wall with the timers: "
                  f"{ph['timed_calls']} timed calls at ~{ph['overhead_us']:.1f} µs each, "
                  "spread over their callers' rows):", "",
              "| phase | CPU µs | wall µs | calls |", "|---|---|---|---|"]
        for r in sorted(ph["rows"], key=lambda r: -r["cpu_us"]):
            wall = "" if r["wall_us"] is None or r["wall_us"] != r["wall_us"] else f"{r['wall_us']:.0f}"
            L.append(f"| {r['phase']} | {r['cpu_us']:.0f} | {wall} | {r['calls']} |")
        if ph["absent"]:
            L += ["", "Not found (moved or renamed): " + ", ".join(ph["absent"])]
        L += ["", "cProfile of one-beat calls (defaults), by own time:", "", "```",
              _short_paths(b["profile"]), "```", ""]
    if "c" in res:
        c = res["c"]
        label = {"run": f"`{c['command']}` (shipped actuation scene, kernels cached)",
                 "bare": '`python -c "import numpy, h5py, numba"`',
                 "floor": "the same imports + one cached `@numba.njit` call (numba's floor)",
                 "run, no bytecode cache": f"`{c['command']}` with PYTHONDONTWRITEBYTECODE=1 "
                                           "(every process recompiles counterbend's sources)",
                 "run, baseline tree": f"`{c['command']}` of the baseline tree "
                                       f"{c.get('baseline')}"}
        L += ["## c. `counterbend run` against the bare imports", "",
              "| process | CPU s | wall s | CPU / bare |", "|---|---|---|---|"]
        for k in [k for k in label if k in c["cpu_s"]]:
            L.append(f"| {label[k]} | {c['cpu_s'][k]:.3f} | {c['wall_s'][k]:.3f} | "
                     f"{c['cpu_s'][k] / c['cpu_s']['bare']:.2f} |")
        L += ["", f"({c['repeats']} fresh processes of each kind, alternating; Python's bytecode "
                  "cached as after an install unless said.) A fresh run's CPU time by stage "
                  "(medians of 3 processes):", "", "| stage | CPU ms |", "|---|---|"]
        for st in c["stages"]:
            L.append(f"| {st['stage']} | {st['cpu_s'] * 1e3:.0f} |")
        L += [f"| (in the run: {c['cache_loads']} kernel specialisations loaded from the cache) "
              f"| {c['cache_load_s'] * 1e3:.0f} |", ""]
        if c.get("floor_stages"):
            fl = c["floor_stages"]
            bare = sum(f["cpu_s"] for f in fl[:2])
            L += ["numba's floor by term (a fresh process importing numpy, h5py, numba and "
                  "calling one cached kernel, CPU at each stage, medians of 3; numba's "
                  "target set-up runs at the first cached or compiled call of any kernel, "
                  "and imports numba.np.arraymath, whose BLAS check imports "
                  "scipy.linalg.cython_blas, hence scipy.linalg and, through scipy's "
                  "vendored array_api_compat cloning numpy, every lazy numpy submodule):",
                  "", "| stage | CPU ms | cumulative / bare |", "|---|---|---|"]
            acc = 0.0
            for f in fl:
                acc += f["cpu_s"]
                L.append(f"| {f['stage']} | {f['cpu_s'] * 1e3:.0f} | {acc / bare:.2f} |")
            L.append("")
        L += [f"The same command called again in one process (kernels loaded), exclusive CPU "
              f"per phase, medians of {c['warm']['repeats']}:", "",
              "| phase | CPU ms | calls |", "|---|---|---|"]
        for r in sorted(c["warm"]["rows"], key=lambda r: -r["cpu_ms"]):
            L.append(f"| {r['phase']} | {r['cpu_ms']:.1f} | {r['calls']} |")
        if c["warm"]["absent"]:
            L += ["", "Not found (moved or renamed): " + ", ".join(c["warm"]["absent"])]
        L.append("")
    if "d" in res:
        d = res["d"]
        L += ["## d. First compile after install", "",
              f"A fresh `counterbend run --quiet` of the shipped scene with an empty "
              f"NUMBA_CACHE_DIR: **{d['cpu_s']:.1f} s CPU** ({d['wall_s']:.1f} s wall); the same "
              f"with the cache then warm: {d['cpu_warm_s']:.2f} s CPU. Compiling (numba:compile "
              f"events, exclusive): {d['compile_cpu_s']:.1f} s CPU for {d['specialisations']} "
              f"specialisations of {d['kernels_compiled']} functions (counterbend's kernels and "
              f"the numba overloads they use; the modules the run imports define "
              f"{d['kernels_defined']} kernels at module level, besides the generated chain "
              f"kernels).", "",
              f"Of the compile time, counterbend's own kernels take {d['own_cpu_s']:.1f} s "
              f"({d['own_specialisations']} specialisations of {d['own_kernels']} kernels; "
              f"{d['own_layout_twins']} of them are second specialisations that differ only in "
              f"an array's layout, 'A' against 'C', or a literal bool), numba's library code "
              f"compiled for them (overloads: array allocation, string formatting of error "
              f"messages, ...) {d['lib_cpu_s']:.1f} s ({d['lib_specialisations']} "
              f"specialisations).", "",
              "| kernel | specialisations | CPU s | wall s | compiled for |", "|---|---|---|---|---|"]
        for k in d["kernels"]:
            users = ", ".join(u.replace("counterbend.nonlinear.", "") for u in k["pulled_in_by"][:3])
            more = len(k["pulled_in_by"]) - 3
            L.append(f"| `{k['kernel'].replace('counterbend.nonlinear.', '')}` | "
                     f"{k['specialisations']} | {k['cpu_s']:.2f} | {k['wall_s']:.2f} | "
                     f"{users}{f' (+{more})' if more > 0 else ''} |")
        multi = [r for r in d["specialisation_list"]
                 if by_count(d["specialisation_list"], r["kernel"]) > 1]
        if multi:
            L += ["", "Kernels with more than one specialisation (argument types):", ""]
            for r in sorted(multi, key=lambda r: r["kernel"]):
                L.append(f"* `{r['kernel'].replace('counterbend.nonlinear.', '')}` "
                         f"{r['signature']}: {r['cpu_s']:.2f} s")
        L.append("")
    return "\n".join(L) + "\n"


def _short_paths(text):
    """Profile lines with the tree's and the interpreter's folders left out."""
    import numpy
    for folder in (os.path.dirname(HERE), os.path.dirname(os.path.dirname(numpy.__file__))):
        text = text.replace(folder + os.sep, "")
    return text


def by_count(recs, kernel):
    return sum(1 for r in recs if r["kernel"] == kernel)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=["a", "b", "c", "d"], choices="abcd")
    ap.add_argument("--repeats", type=int, default=9,
                    help="alternating repeats of the in-process calls (default 9)")
    ap.add_argument("--process-repeats", type=int, default=7,
                    help="fresh processes of each kind in part c (default 7)")
    ap.add_argument("--quick", action="store_true", help="3 repeats, 3 processes")
    ap.add_argument("--baseline-tree", metavar="DIR",
                    help="part c also runs the tree in DIR/counterbend/{linear,nonlinear} "
                         "(from PYTHONPATH), e.g. an earlier commit's git archive")
    ap.add_argument("--out", default=DEFAULT_OUT, help="Markdown report (JSON beside it)")
    ap.add_argument("--write", action="store_true",
                    help="accepted as by the other scripts: the report is always written")
    ap.add_argument("--render", metavar="JSON",
                    help="only write the Markdown report of an earlier run's JSON")
    args = ap.parse_args(argv)
    if args.render:
        # the stamp (command, machine, date) stays the earlier run's
        with open(args.render) as fh:
            twin = json.load(fh)
        write_results(args.out, TITLE, markdown(twin["data"]), script=__file__,
                      settings=settings_text(twin["data"]), data=twin["data"],
                      info=twin["machine"], command=twin["command"])
        return 0
    if args.quick:
        args.repeats, args.process_repeats = 3, 3
    res = {"run": run_info()}
    if "a" in args.parts:
        res["a"] = part_a(args.repeats)
        print("a", json.dumps(res["a"]), flush=True)
    if "b" in args.parts:
        res["b"] = part_b(args.repeats)
        print("b", json.dumps({k: v for k, v in res["b"].items() if k in ("default", "none")}),
              flush=True)
    if "c" in args.parts:
        res["c"] = part_c(args.process_repeats, args.baseline_tree)
        print("c", json.dumps(res["c"]), flush=True)
    if "d" in args.parts:
        res["d"] = part_d()
        print("d", json.dumps({k: v for k, v in res["d"].items()
                               if k not in ("kernels", "specialisation_list")}), flush=True)
    res["run"]["load_end"] = _load()
    write_results(args.out, TITLE, markdown(res), script=__file__, argv=argv,
                  settings=settings_text(res), data=res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
