"""Old against new: each tree's own validation/bench_nonlinear.py, run alternately in its own
environment in the same session.

    python validation/bench_compare.py (--old PYTHON | --old-commit COMMIT | --old-tree DIR)
        [--new PYTHON] [--N 20 80 320 1000] [--rounds 3] [--repeats 3] [--clock cpu|wall]
        [--json PATH] [--write [FILE]]

The old side is an environment with its own counterbend (``--old PYTHON``: the script is the
one that environment imports as ``counterbend.validation``), or a commit of this repository
(``--old-commit``: unpacked once with ``git archive`` into a folder kept between runs, so its
numba kernels are compiled once) or a source tree with ``linear/``, ``nonlinear/`` and
``validation/`` (``--old-tree``); the last two run under ``--old-python`` (default: this
Python) with the tree first on PYTHONPATH. The new side is this tree's script under ``--new``.
Each side thus runs the benchmark its own tree ships, so an old tree need not have the new
tree's helpers (``validation/_record.py``).

Each round runs the benchmark once per side (the order alternating between rounds), so
machine noise hits both alike; the load average is read before every run. Per case the
report gives the median time per beat over the rounds (CPU time by default:
``bench_nonlinear.py --clock cpu``, the whole one-beat ``simulate`` call), the ratio
new/old (< 1: new is faster), both relative errors (they must agree) and whether both sides
did the same work (steps, nfev, njev, nlu).

``--whole-call`` times what a user calls instead (issue 22's bar: six beats with the
default recording): in each side's process, ``simulate(BundleParameters(mu=100, gamma=0,
Sp=4), Actuation(amplitude=0.4362, periods=6, start=...), N=N)`` with every default (101
frames, every observable), after one untimed call: from rest (the scene's default start)
and from the linear periodic solution, each call the same (what the package may keep
between calls applies), and from the linear solution with mu lowered by 1e-9 relative at
each call ("new mu": nothing kept applies, the linear start is solved anew). The snippet
uses only the public API both trees share. The report gives the median CPU time per call
of each side and old / new, the speed-up.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

from counterbend.validation._record import add_write_option, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
TREE = os.path.dirname(HERE)
BENCH = os.path.join(HERE, "bench_nonlinear.py")


def _load():
    return list(os.getloadavg()) if hasattr(os, "getloadavg") else None


def installed_script(python):
    """The bench_nonlinear.py of the counterbend that ``python`` imports."""
    out = subprocess.run([python, "-c", "import os, counterbend.validation as v; "
                          "print(os.path.dirname(os.path.abspath(v.__file__)))"],
                         capture_output=True, text=True, check=True).stdout.strip()
    return os.path.join(out, "bench_nonlinear.py")


def tree_side(tree, python):
    """(python, script, env) running the source tree ``tree`` from PYTHONPATH: a folder
    ``counterbend`` of links to the tree's packages, so the tree's modules are imported
    before any installed counterbend."""
    shim = os.path.join(tree, ".bench_compare_path")
    pkg = os.path.join(shim, "counterbend")
    os.makedirs(pkg, exist_ok=True)
    for name in ("linear", "nonlinear", "validation"):
        link = os.path.join(pkg, name)
        if not os.path.lexists(link):
            os.symlink(os.path.join(os.path.abspath(tree), name), link)
    env = dict(os.environ)
    env["PYTHONPATH"] = shim + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return python, os.path.join(tree, "validation", "bench_nonlinear.py"), env


def commit_tree(commit):
    """This repository's ``commit`` unpacked (linear/, nonlinear/, validation/) into a folder
    kept between runs (its numba cache is per source path)."""
    sha = subprocess.run(["git", "rev-parse", commit], cwd=TREE, capture_output=True,
                         text=True, check=True).stdout.strip()
    tree = os.path.join(tempfile.gettempdir(), "counterbend-bench-compare", sha)
    if not os.path.isdir(os.path.join(tree, "nonlinear")):
        os.makedirs(tree, exist_ok=True)
        archive = subprocess.run(["git", "archive", sha, "linear", "nonlinear", "validation"],
                                 cwd=TREE, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tree], input=archive, check=True)
    return tree


def run(side, args):
    python, script, env = side
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "r.json")
        subprocess.run([python, script, "--json", out, *args], check=True,
                       stdout=subprocess.DEVNULL, cwd=tmp, env=env)
        with open(out) as fh:
            return json.load(fh)


#: the calls timed: the scene's start, and whether mu changes at every call
VARIANTS = ("rest", "linear", "linear, new mu")
#: run in each side's environment: argv = N beats repeats; prints one JSON line
WHOLE_CALL = """
import json, sys, time, warnings
from counterbend.nonlinear import Actuation, BundleParameters, simulate
N, beats, repeats = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
warnings.simplefilter("ignore")
out = {}
for variant in VARIANTS:
    start, new_mu = variant.split(", ")[0], variant.endswith("new mu")
    scene = Actuation(amplitude=0.4362, periods=beats, start=start)
    times = []
    for k in range(repeats + 1):
        mu = 100.0 * (1 - 1e-9 * (k + 1)) if new_mu else 100.0
        params = BundleParameters(mu=mu, gamma=0.0, Sp=4.0)
        c0 = time.process_time()
        res = simulate(params, scene, N=N)
        if k:
            times.append(time.process_time() - c0)
    out[variant] = times
print(json.dumps(out))
"""


def run_whole_call(side, N, beats, repeats):
    python, _, env = side
    with tempfile.TemporaryDirectory() as tmp:
        code = f"VARIANTS = {VARIANTS!r}\n" + WHOLE_CALL
        out = subprocess.run([python, "-c", code, str(N), str(beats), str(repeats)],
                             capture_output=True, text=True, check=True, cwd=tmp, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def compare_whole_call(sides, Ns, beats, repeats, rounds):
    """Median CPU time per call for each side, N and variant over alternating rounds."""
    times = {}
    loads = []
    for k in range(rounds):
        for name in (("old", "new") if k % 2 == 0 else ("new", "old")):
            loads.append(dict(round=k, side=name, load=_load()))
            for N in Ns:
                r = run_whole_call(sides[name], N, beats, repeats)
                for variant in VARIANTS:
                    times.setdefault((N, variant), {}).setdefault(name, []).extend(r[variant])
        print(f"round {k + 1}/{rounds} done, load {_load()}", flush=True)
    rows = []
    for (N, variant), t in sorted(times.items()):
        to, tn = statistics.median(t["old"]), statistics.median(t["new"])
        rows.append(dict(N=N, variant=variant, beats=beats, old_s=to, new_s=tn,
                         speedup=to / tn, calls=len(t["new"])))
    return rows, loads


def markdown_whole_call(rows, loads):
    L = ["| N | start | old ms | new ms | speed-up old / new | calls per side |",
         "|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['N']} | {r['variant']} | {1e3 * r['old_s']:.2f} | {1e3 * r['new_s']:.2f}"
                 f" | {r['speedup']:.2f} | {r['calls']} |")
    one = [x["load"][0] for x in loads if x["load"]]
    if one:
        L += ["", f"Load average (1 min) before each run: {min(one):.2f}–{max(one):.2f} "
                  f"(median {statistics.median(one):.2f})."]
    return "\n".join(L)


def key(r):
    return (r["method_requested"], r["mu"], r["gamma"], r["N"])


def compare(sides, bench_args, rounds):
    """Per-beat times per case and side over alternating rounds, and the loads."""
    times = {"old": {}, "new": {}}
    errors = {"old": {}, "new": {}}
    work = {"old": {}, "new": {}}
    loads = []
    for k in range(rounds):
        for name in (("old", "new") if k % 2 == 0 else ("new", "old")):
            loads.append(dict(round=k, side=name, load=_load()))
            for r in run(sides[name], bench_args):
                if "failed" in r:
                    continue
                times[name].setdefault(key(r), []).append(r["wall_s_per_beat"])
                errors[name][key(r)] = r["rel_error"]
                work[name][key(r)] = (r["steps"], r["nfev"], r["njev"], r["nlu"])
        print(f"round {k + 1}/{rounds} done, load {_load()}", flush=True)
    rows = []
    for kk in sorted(times["new"]):
        if kk not in times["old"]:
            continue
        to, tn = statistics.median(times["old"][kk]), statistics.median(times["new"][kk])
        rows.append(dict(method=kk[0], mu=kk[1], gamma=kk[2], N=kk[3], old_s_per_beat=to,
                         new_s_per_beat=tn, new_over_old=tn / to,
                         old_times=times["old"][kk], new_times=times["new"][kk],
                         old_error=errors["old"][kk], new_error=errors["new"][kk],
                         same_work=work["old"][kk] == work["new"][kk], work=work["new"][kk],
                         old_work=work["old"][kk]))
    return rows, loads


def markdown(rows, loads, clock):
    L = [f"| method | μ | N | old ms per beat | new ms per beat | new / old | old error | "
         f"new error | steps/nfev/njev/nlu |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        work = "/".join(map(str, r["work"])) + ("" if r["same_work"] else
                                                 " (old " + "/".join(map(str, r["old_work"])) + ")")
        L.append(f"| {r['method']} | {r['mu']:g} | {r['N']} | {1e3 * r['old_s_per_beat']:.3f} | "
                 f"{1e3 * r['new_s_per_beat']:.3f} | {r['new_over_old']:.3f} | "
                 f"{r['old_error']:.3e} | {r['new_error']:.3e} | {work} |")
    if rows:
        ratios = [r["new_over_old"] for r in rows]
        L += ["", f"new / old per beat ({clock} time): geometric mean "
                  f"{statistics.geometric_mean(ratios):.3f}, median {statistics.median(ratios):.3f}, "
                  f"range {min(ratios):.3f}–{max(ratios):.3f}; same work in "
                  f"{sum(r['same_work'] for r in rows)}/{len(rows)} cases."]
    one = [x["load"][0] for x in loads if x["load"]]
    if one:
        L.append(f"Load average (1 min) before each run: {min(one):.2f}–{max(one):.2f} "
                 f"(median {statistics.median(one):.2f}).")
    return "\n".join(L)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    old = ap.add_mutually_exclusive_group(required=True)
    old.add_argument("--old", metavar="PYTHON",
                     help="Python of the reference environment (runs its own tree's script)")
    old.add_argument("--old-commit", metavar="COMMIT",
                     help="a commit of this repository, unpacked and run from PYTHONPATH")
    old.add_argument("--old-tree", metavar="DIR",
                     help="a source tree (linear/, nonlinear/, validation/) run from PYTHONPATH")
    ap.add_argument("--old-python", default=sys.executable,
                    help="Python for --old-commit / --old-tree (default: this one)")
    ap.add_argument("--new", default=sys.executable, help="Python of the new environment")
    ap.add_argument("--N", nargs="+", default=["20", "80", "320", "1000"])
    ap.add_argument("--method", nargs="+", default=["auto"])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--clock", choices=("wall", "cpu"), default="cpu",
                    help="time per beat: process CPU time (default; robust to a busy "
                         "machine) or wall clock")
    ap.add_argument("--json", help="write the comparison to this path")
    ap.add_argument("--whole-call", action="store_true",
                    help="time the whole six-beat call with the default recording (issue 22's "
                         "bar) instead of bench_nonlinear's cases; --N defaults to 40 1000")
    ap.add_argument("--beats", type=float, default=6.0, help="beats per call (--whole-call)")
    add_write_option(ap, "bench_compare")
    args = ap.parse_args(argv)
    if args.old:
        old_side = (args.old, installed_script(args.old), None)
        old_name = f"the environment {args.old}"
    else:
        tree = commit_tree(args.old_commit) if args.old_commit else os.path.abspath(args.old_tree)
        old_side = tree_side(tree, args.old_python)
        old_name = f"commit {args.old_commit}" if args.old_commit else f"the tree {tree}"
    sides = {"old": old_side, "new": (args.new, BENCH, None)}
    if args.whole_call:
        Ns = [int(n) for n in (args.N if "--N" in argv else ("40", "1000"))]
        rows, loads = compare_whole_call(sides, Ns, args.beats, args.repeats, args.rounds)
        text = markdown_whole_call(rows, loads)
        print(text)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(dict(rows=rows, loads=loads), fh, indent=2)
        if args.write:
            write_results(args.write, "The whole call against an earlier tree", text,
                          script=__file__, argv=argv,
                          data=dict(rows=rows, loads=loads, old=old_name),
                          settings=f"Old: {old_name}; new: this tree. {args.rounds} rounds "
                                   f"alternating old/new (fresh processes), each timing "
                                   f"{args.repeats} calls per variant after one untimed call: "
                                   f"`simulate` of the paper's actuation (mu = 100, gamma = 0, "
                                   f"Sp = 4, A = 0.4362 rad), {args.beats:g} "
                                   f"beats, every default (101 frames, every observable); "
                                   f"CPU time; medians over all calls.")
        return rows
    bench_args = ["--N", *args.N, "--method", *args.method, "--repeats", str(args.repeats),
                  "--clock", args.clock]
    rows, loads = compare(sides, bench_args, args.rounds)
    text = markdown(rows, loads, args.clock)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(rows=rows, loads=loads), fh, indent=2)
    if args.write:
        write_results(args.write, "Per-beat time against an earlier tree", text, script=__file__,
                      argv=argv, data=dict(rows=rows, loads=loads, old=old_name),
                      settings=f"Old: {old_name}, its own `validation/bench_nonlinear.py`; new: "
                               f"this tree's. {args.rounds} rounds alternating old/new (fresh "
                               f"processes), each `bench_nonlinear.py {' '.join(bench_args)}`: "
                               f"one beat from the periodic state, the whole `simulate` call "
                               f"timed, median of {args.repeats} per process; the table gives "
                               f"medians over the rounds.")
    return rows


if __name__ == "__main__":
    main()
