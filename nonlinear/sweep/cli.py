"""``counterbend sweep``: run a sweep file into a netCDF results file, or plot one."""
from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:          # the sweep machinery loads when a sweep runs (start-up time)
    from .store import ResultStore

__all__ = ["add_parser", "handle", "summary"]

TERMINATED = "terminated (SIGTERM)"


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``counterbend sweep`` subcommand on ``sub``."""
    sw = sub.add_parser(
        "sweep", help="run thousands of cases of a scene over parameter axes (local pool or Dask)",
        description="Run the cartesian product of a sweep file's axes (periodic orbits from the "
                    "linear solution for driven scenes) into one netCDF file that "
                    "xarray.open_dataset opens; or, with --plot, draw a results file.")
    sw.add_argument("file", help="sweep file (.toml), or with --plot a results file (.nc)")
    sw.add_argument("-o", "--out", "--output", dest="output", metavar="PATH",
                    help="results file (default: <sweep file stem>.nc); "
                         "with --plot the output directory (default: <stem>_plots)")
    sw.add_argument("--workers", type=int, default=None,
                    help="worker processes of the local pool (default: the number of cores)")
    sw.add_argument("--scheduler", metavar="ADDRESS",
                    help="run on Dask: local:N starts a LocalCluster of N workers, "
                         "tcp://HOST:PORT joins a running scheduler (pip install \"counterbend[dask]\")")
    sw.add_argument("--resume", action="store_true",
                    help="complete an existing results file of the same sweep (only missing cases run)")
    sw.add_argument("--retry-failed", action="store_true", help="with --resume: rerun failed cases too")
    sw.add_argument("--force", action="store_true", help="overwrite an existing results file")
    sw.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    sw.add_argument("--batch-size", type=int, default=None, metavar="N",
                    help="cases of the same structure run together, at most N per batch "
                         "(default 16; 1: each case alone; the numbers are the same)")
    sw.add_argument("--write-interval", type=float, default=1.0, metavar="SECONDS",
                    help="rewrite the results file at most this often while cases finish "
                         "(default 1; 0: after every case)")
    sw.add_argument("--error-estimate", action="store_true",
                    help="error bars for every case: each also runs at N/2 and N/4 (its "
                         "coarse levels batched), the results are Richardson-extrapolated and "
                         "recorded with <name>_error and <name>_regime (as [numerics] "
                         "error_estimate = true)")
    sw.add_argument("--plot", action="store_true", help="plot a results file: 1-D lines, 2-D heat maps")
    sw.add_argument("--only", nargs="+", metavar="NAME",
                    help="with --plot: only these observables (default: all)")
    sw.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    """``counterbend sweep ...``: run the sweep file (or plot a results file); the exit status."""
    if args.plot:
        return _plot(args)
    from .stopping import stop_on_signals
    # from the first moment: a Ctrl-C or SIGTERM while the sweep starts (imports, the
    # sweep file, its first write, workers starting) ends it as one later would
    with stop_on_signals():
        return _sweep(args)


def _sweep(args) -> int:
    from .run import SweepInterrupted, check_sweep_output, check_workers, run_sweep
    from .spec import load_sweep_file
    from .stopping import stop_requested

    check_workers(args.workers)
    if args.workers is not None and args.scheduler:
        raise ValueError("give either --workers (local pool) or --scheduler (Dask), not both")
    if not (args.write_interval >= 0 and args.write_interval < float("inf")):
        raise ValueError(f"--write-interval must be in [0, inf) seconds, got {args.write_interval:g}")
    if args.only:
        raise ValueError("--only needs --plot")
    if args.batch_size is not None and args.batch_size < 1:
        raise ValueError(f"--batch-size must be an integer >= 1, got {args.batch_size}")
    if args.retry_failed and not args.resume:
        raise ValueError("--retry-failed needs --resume")
    if args.resume and args.force:
        raise ValueError("give either --resume or --force, not both")
    if args.output is not None and not args.output.strip():
        raise ValueError("-o/--output: the file name is empty")
    spec = load_sweep_file(args.file, error_estimate=args.error_estimate)
    out = args.output or os.path.splitext(os.path.basename(args.file))[0] + ".nc"
    check_sweep_output(spec, out)
    if not args.quiet:
        print(f"sweep of {spec.base_name} ({spec.kind}, route {spec.route}): {spec.n_cases} cases "
              f"over {' x '.join(f'{d} ({n})' for d, n in zip(spec.dims, spec.shape)) or 'no axes'}"
              + ("" if "N" in spec.dims else f", N = {spec.numerics['N']}")
              + (", with error bars (also N/2, N/4)" if spec.error_estimate else "")
              + f" -> {out}",
              file=sys.stderr, flush=True)
    try:                               # run_sweep turns SIGINT/SIGTERM into a clean stop
        reason = stop_requested()
        if reason is not None:
            raise SweepInterrupted(reason, written=False)
        store = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler,
                          resume=args.resume, force=args.force, retry_failed=args.retry_failed,
                          progress=not args.quiet, write_interval=args.write_interval,
                          **({} if args.batch_size is None else
                             dict(batch_size=args.batch_size)))
    except SweepInterrupted as exc:
        if exc.written:
            print(f"counterbend: {exc}; the cases finished so far are in {out} "
                  f"(counterbend sweep {args.file} -o {out} --resume completes it)",
                  file=sys.stderr)
        else:
            print(f"counterbend: {exc} before the sweep started; {out} was not written",
                  file=sys.stderr)
        return 143 if str(exc) == TERMINATED else 130
    except FileExistsError as exc:
        raise ValueError(str(exc)) from None
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    if not args.quiet:
        print(summary(store, out))
    return 0


def summary(store: ResultStore, out: str) -> str:
    """One line of counts (complete, failed, missing), the time and the backend, and the
    failure reasons."""
    done, failed, missing = store.counts()
    ran = (f"{store.wall_s:.1f} s on {store.backend_name}" if store.backend_name != "nothing to run"
           else "nothing left to run")
    lines = [f"{done} of {store.spec.n_cases} cases complete, {failed} failed, {missing} missing; "
             f"{ran} -> {out}"]
    hopf_line = hopf_summary(store)
    if hopf_line:
        lines.append(hopf_line)
    if failed:
        reasons: dict[str, int] = {}
        for s in store.status.reshape(-1):
            if s.startswith("failed"):
                reasons[s] = reasons.get(s, 0) + 1
        for s, n in sorted(reasons.items(), key=lambda kv: -kv[1])[:5]:
            lines.append(f"  {n} x {s}")
    return "\n".join(lines)


def hopf_summary(store: ResultStore) -> str:
    """A sweep over the motors' activity alone (``"motors.activity"``) on the limit-cycle
    route: the Hopf's type from its cycles' amplitudes (:func:`.bifurcation.classify_hopf`,
    the scene's linear onset); "" for any other sweep or without an onset (the simulate
    route's late-run amplitude of a decaying run is no cycle's)."""
    import numpy as np
    from ..scenefile import KeyReader, parse_scene
    from .bifurcation import classify_hopf
    spec = store.spec
    keys = [k for f in spec.factors for k in f.values]
    if keys != ["motors.activity"] or spec.route != "limit_cycle" \
            or "amplitude" not in store.values:
        return ""
    case = parse_scene(spec.case_data(0), KeyReader(spec.path))
    onset_of = getattr(case.scene, "onset", None)
    onset = onset_of(case.params) if onset_of is not None else None
    if onset is None:
        return ""
    done = np.array([s == "complete" for s in store.status.reshape(-1)])
    acts = np.asarray(spec.factors[0].values["motors.activity"], float)[done]
    amps = np.asarray(store.values["amplitude"], float).reshape(-1)[done]
    if "converged" in store.values:          # only cycles count
        conv = np.asarray(store.values["converged"], float).reshape(-1)[done]
        amps = np.where(conv == 1.0, amps, np.nan)
    h = classify_hopf(acts, amps, float(onset.activity))
    return f"Hopf at mu_a* = {onset.activity:.6g}: {h.kind} ({h.reason})"


def _plot(args) -> int:
    from .plotting import plot_sweep
    for name in ("workers", "scheduler"):
        if getattr(args, name):
            raise ValueError(f"--plot takes no --{name}")
    if args.resume or args.force or args.retry_failed or args.error_estimate:
        raise ValueError("--plot takes no --resume, --retry-failed, --force or --error-estimate")
    if args.output is not None and not args.output.strip():
        raise ValueError("-o/--output: the directory name is empty")
    out = args.output or os.path.splitext(os.path.basename(args.file))[0] + "_plots"
    if os.path.exists(out) and not os.path.isdir(out):
        raise ValueError(f"-o/--output {out}: exists and is not a directory; give a directory")
    for path in plot_sweep(args.file, out, observables=args.only):
        print(path)
    return 0
