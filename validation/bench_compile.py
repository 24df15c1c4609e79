"""The first compile after install: what a fresh process pays before its first step.

    python validation/bench_compile.py [--cases run actuation swimmer run+probe ...]
        [--top 25] [--no-warm] [--write [FILE]]

Each case runs in a fresh process whose numba cache (``NUMBA_CACHE_DIR``, set for that
subprocess only) is an empty temporary folder, so every kernel it needs is compiled:

* ``run``: ``counterbend run`` of the shipped scene in an empty folder (the first command a
  user types after ``pip install``);
* one case per scene kind: ``simulate`` of the first shipped example scene of that kind
  (``counterbend scenes``), with the file's own settings;
* ``all kinds``: every kind's example in one process, one after the other (what a session
  or the test suite pays at most: kernels shared by the kinds compile once);
* ``A+B`` (e.g. ``run+probe``, ``run+swimmer``): the *marginal* cost of a second program.
  A runs first in its own process with the empty cache, then B in a fresh process with
  the cache A filled; the row is B's. What the test suite pays for each further program
  (another term set, or other features) once the first has been compiled.

Measured per case: the CPU time of the process (user + system, ``os.wait4``) and its wall
time, then the same command again with the cache now filled (``warm``: imports, cache
loads and the run itself); the difference is the compile. Inside the cold process every
numba compile is recorded through numba's event API (``numba:compile``, CPU time,
exclusive of the compiles it triggers, and the part of it spent in LLVM: ``numba:llvm_lock``
events), so the table lists the specialisations that cost the most and how many there are.
Python's bytecode is cached in the temporary folder as after an install.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from counterbend.validation import _record

TARGET_CPU_S = 12.0

#: the child: records every compile, runs the case, writes what it saw as JSON
CHILD = r"""
import json, sys, time
from numba.core import event

records, stack = [], []


class Llvm(event.Listener):
    def on_start(self, ev):
        self.t0 = time.process_time()

    def on_end(self, ev):
        if stack:
            stack[-1][3] += time.process_time() - self.t0


class Compiles(event.Listener):
    def on_start(self, ev):
        d = ev.data["dispatcher"]
        stack.append([time.process_time(), 0.0, f"{d.py_func.__module__}.{d.py_func.__qualname__}",
                      0.0])

    def on_end(self, ev):
        c0, nested, kernel, llvm = stack.pop()
        cpu = time.process_time() - c0
        records.append(dict(kernel=kernel, cpu_s=cpu - nested, llvm_s=llvm,
                            parent=stack[-1][2] if stack else None))
        if stack:
            stack[-1][1] += cpu


event.register("numba:compile", Compiles())
event.register("numba:llvm_lock", Llvm())
out, case = sys.argv[1], sys.argv[2]
import warnings
warnings.simplefilter("ignore")
if case == "run":
    from counterbend.nonlinear.cli import main
    code = main(["run", "--force", "--quiet"])
    assert code == 0, code
else:
    from counterbend.nonlinear import simulate
    from counterbend.nonlinear.scenefile import examples, load_scene_text
    ex = examples()
    for name in case.split(","):
        spec = load_scene_text(ex[name][1], name)
        simulate(spec.params, spec.scene, **spec.simulate_kwargs())
json.dump(dict(records=records), open(out, "w"))
"""


def scene_cases():
    """{kind: example name}: the first shipped example scene of each kind."""
    from counterbend.nonlinear.scenefile import examples, load_scene_text
    kinds: dict = {}
    for name, (_, text) in examples().items():
        kinds.setdefault(load_scene_text(text, name).scene.kind, name)
    return kinds


def environment(tmp):
    """This process's environment with an empty kernel cache and Python's bytecode cached
    in ``tmp`` (as after an install)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = os.path.join(tmp, "pycache")
    env["NUMBA_CACHE_DIR"] = os.path.join(tmp, "numba")
    return env


def process(cmd, cwd, env):
    """(cpu_s, wall_s) of a fresh process (user + system, os.wait4)."""
    w0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    err = p.stderr.read()
    _, status, ru = os.wait4(p.pid, 0)
    p.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{cmd} failed: {err.decode()[-800:]}")
    return ru.ru_utime + ru.ru_stime, time.perf_counter() - w0


def measure(case, warm=True):
    """One case: cold and warm process times and the cold process's compiles (``A+B``: of
    B, run after A has filled the cache; ``first_cpu_s`` A's CPU)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = environment(tmp)
        out = os.path.join(tmp, "compiles.json")
        *before, last = case.split("+")
        first = [process([sys.executable, "-c", CHILD, out, c], tmp, env)[0] for c in before]
        cmd = [sys.executable, "-c", CHILD, out, last]
        cpu, wall = process(cmd, tmp, env)
        with open(out) as fh:
            records = json.load(fh)["records"]
        cpu_w = wall_w = float("nan")
        if warm:
            cpu_w, wall_w = process(cmd, tmp, env)
    own = [r for r in records if r["kernel"].startswith("counterbend")]
    return dict(case=case, cpu_s=cpu, wall_s=wall, warm_cpu_s=cpu_w, warm_wall_s=wall_w,
                first_cpu_s=sum(first),
                compile_cpu_s=sum(r["cpu_s"] for r in records),
                llvm_cpu_s=sum(r["llvm_s"] for r in records),
                own_cpu_s=sum(r["cpu_s"] for r in own),
                specialisations=len(records), own_specialisations=len(own),
                records=records, load_after=os.getloadavg()[0])


def by_kernel(records):
    out: dict = {}
    for r in records:
        name = r["kernel"].replace("counterbend.nonlinear.", "")
        k = out.setdefault(name, dict(kernel=name, n=0, cpu_s=0.0, llvm_s=0.0, parents=set()))
        k["n"] += 1
        k["cpu_s"] += r["cpu_s"]
        k["llvm_s"] += r["llvm_s"]
        if r["parent"]:
            k["parents"].add(r["parent"].replace("counterbend.nonlinear.", ""))
    return sorted(out.values(), key=lambda k: -k["cpu_s"])


def markdown(rows, top, label):
    lines = ["| case | first process CPU s | wall s | warm rerun CPU s | compile (events) CPU s "
             "| of it LLVM s | specialisations (counterbend's) | load after |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {label[r['case']]} | **{r['cpu_s']:.1f}** | {r['wall_s']:.1f} | "
                     f"{r['warm_cpu_s']:.2f} | {r['compile_cpu_s']:.1f} | {r['llvm_cpu_s']:.1f} | "
                     f"{r['specialisations']} ({r['own_specialisations']}) | "
                     f"{r['load_after']:.1f} |")
    first = rows[0]
    for r in rows:
        if "+" in r["case"]:
            lines += ["", f"{label[r['case']]}: {r['first_cpu_s']:.1f} s CPU for the first "
                      f"process(es), then **{r['cpu_s']:.1f} s** for this one, of it "
                      f"{r['compile_cpu_s']:.1f} s compiling ({r['specialisations']} "
                      f"specialisations)."]
    lines += ["", f"Target (issue 22): the first `counterbend run` at most {TARGET_CPU_S:g} s of "
              f"CPU: **{'met' if first['cpu_s'] <= TARGET_CPU_S else 'missed'}** "
              f"({first['cpu_s']:.1f} s).", "",
              f"The {top} costliest specialisations of {label[first['case']]} (exclusive CPU "
              f"of each compile, LLVM's part beside; `n` specialisations of one function):", ""]
    lines += _top(first, top)
    for r in rows[1:]:
        if "+" in r["case"]:
            lines += ["", f"The {top} costliest specialisations of {label[r['case']]}:", ""]
            lines += _top(r, top)
    return "\n".join(lines)


def _top(row, top):
    lines = ["| kernel | n | CPU s | LLVM s | compiled for |", "|---|---|---|---|---|"]
    for k in by_kernel(row["records"])[:top]:
        parents = sorted(k["parents"])
        more = f" (+{len(parents) - 2})" if len(parents) > 2 else ""
        lines.append(f"| `{k['kernel']}` | {k['n']} | {k['cpu_s']:.2f} | {k['llvm_s']:.2f} | "
                     f"{', '.join(f'`{p}`' for p in parents[:2])}{more} |")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="*", default=None,
                    help="run, a scene kind, or 'all' (default: run, every kind, all)")
    ap.add_argument("--top", type=int, default=25, help="kernels listed for the first case")
    ap.add_argument("--no-warm", action="store_true", help="skip the warm reruns")
    _record.add_write_option(ap, "bench_compile")
    args = ap.parse_args(argv)
    kinds = scene_cases()
    wanted = args.cases or ["run", *kinds, "all"]
    cases, label = [], {}

    def one(c):
        if c == "run":
            return "run", "`counterbend run` (shipped scene)"
        if c == "all":
            return ",".join(kinds.values()), "all kinds in one process"
        if c in kinds:
            return kinds[c], f"simulate {c} (`{kinds[c]}`)"
        ap.error(f"unknown case {c!r}: run, all, one of {', '.join(kinds)}, or A+B of them")

    for c in wanted:
        parts = [one(x) for x in c.split("+")]
        case = "+".join(k for k, _ in parts)
        text = parts[-1][1]
        if len(parts) > 1:
            text = f"then {text}, after {' and '.join(t for _, t in parts[:-1])} (marginal)"
        cases.append(case)
        label[case] = text
    rows = []
    for case in cases:
        r = measure(case, warm=not args.no_warm)
        rows.append(r)
        print(f"{label[case]}: {r['cpu_s']:.1f} s CPU ({r['wall_s']:.1f} s wall), warm "
              f"{r['warm_cpu_s']:.2f} s; compiles {r['compile_cpu_s']:.1f} s "
              f"(LLVM {r['llvm_cpu_s']:.1f}), {r['specialisations']} specialisations", flush=True)
    body = markdown(rows, args.top, label)
    print(body)
    if args.write:
        settings = ("Each case in a fresh process with an empty NUMBA_CACHE_DIR (a temporary "
                    "folder), then again with that cache filled (warm). CPU = user + system "
                    "time of the process; compile = the sum of numba's compile events "
                    "(exclusive CPU). Load average of the machine after each case beside it.")
        data = [{k: v for k, v in r.items() if k != "records"} | dict(
            top=[{k: (sorted(v) if isinstance(v, set) else v) for k, v in kk.items()}
                 for kk in by_kernel(r["records"])[:args.top]]) for r in rows]
        _record.write_results(args.write, "The first compile after install", body,
                              script=__file__, argv=argv, settings=settings, data=data)


if __name__ == "__main__":
    main()
