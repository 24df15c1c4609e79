"""The ``counterbend`` command: one entry point, one subcommand per job.

User errors (bad parameters, unreadable files) exit with status 2 and a one-line
reason on stderr, never a traceback; failures to write output exit with status 3, Ctrl-C
with 130 and SIGTERM with 143, each with one line.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import warnings
from typing import NoReturn, Optional, Sequence, Union

from .userfiles import check_outputs
from .units import ParameterWarning

__all__ = ["OneLineParser", "build_parser", "main"]


class OneLineParser(argparse.ArgumentParser):
    """argparse with its usage errors in one line (exit 2): ``counterbend run: error:
    argument --grading: invalid float value: 'x' (counterbend run --help)``; subcommand
    parsers are of the same class (``add_subparsers`` makes them so)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} ({self.prog} --help)\n")


#: the subcommands this module defines; the others (linear, fit, sweep) are their packages'
OWN_COMMANDS = ("run", "scenes", "plot", "animate", "validate", "export", "repair", "figures")


def build_parser(command: Optional[str] = None) -> argparse.ArgumentParser:
    """The ``counterbend`` argument parser with every subcommand (one-line errors).

    ``command``: the subcommand about to be parsed; when it is one of this module's
    (OWN_COMMANDS), the linear, fit and sweep packages are not imported for their
    parsers (``counterbend run`` loads only what it runs)."""
    others = command not in OWN_COMMANDS
    parser = OneLineParser(
        prog="counterbend",
        description="Cross-linked filament bundles (flagella, cilia) in viscous fluid: "
                    "linear theory and nonlinear simulation.")
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    if others:
        from counterbend.linear import cli as linear_cli
        linear_cli.add_parser(sub)

    run = sub.add_parser("run", help="run a scene file (default: the shipped actuation scene)",
                         description="Simulate the scene described by a TOML file and stream "
                                     "the trajectory into an HDF5 (H5MD) file.")
    run.add_argument("scene", nargs="?", help="scene file (default: the shipped 'actuation' scene; "
                                              "see `counterbend scenes`)")
    run.add_argument("-o", "--out", "--output", dest="output", metavar="FILE",
                     help="trajectory file (default: [output] file of the scene, else <scene name>.h5)")
    run.add_argument("--units", choices=UNIT_CHOICES, default=None,
                     help="also state the summary in these physical units (default: the unit "
                          "system of the scene's [bundle.dimensional], if it has one); needs "
                          "dimensional inputs")
    run.add_argument("--force", action="store_true", help="overwrite an existing output file")
    run.add_argument("--restart", metavar="FILE",
                     help="continue an incomplete trajectory file from its last frame")
    run.add_argument("--error-estimate", action="store_true",
                     help="error bars: also run the scene at N/2 and N/4 (and N/4 at tenfold "
                          "tighter tolerances); the scalar results are Richardson-extrapolated "
                          "and printed with their estimated errors (as [numerics] "
                          "error_estimate = true)")
    run.add_argument("--quiet", action="store_true", help="no progress bar, no summary, no warnings")
    run.add_argument("--grid", default=None, metavar="GRID",
                     help="segment grid: auto (default; graded at large mu), uniform or graded "
                          "(overrides [numerics] grid)")
    run.add_argument("--grading", default=None, type=float, metavar="R",
                     help="with --grid graded: segments in the base and tip layers about R "
                          "times shorter than in the middle, R in [1, 100] (default 12)")
    run.set_defaults(handler=_run)

    sc = sub.add_parser("scenes", help="list, show or copy the shipped example scenes")
    sc.add_argument("name", nargs="?", help="scene to print (or copy with --copy)")
    sc.add_argument("--copy", metavar="DEST", help="write the scene to this file or directory")
    sc.set_defaults(handler=_scenes)

    pl = sub.add_parser("plot", help="PNG sheets of a trajectory file: waveforms, kymographs, energies",
                        description="Waveform (coloured by sliding), kymographs of theta and "
                                    "curvature, energies and fluid loads of a trajectory.")
    pl.add_argument("trajectory", help="an .h5 file written by counterbend run")
    pl.add_argument("-o", "--out", default=None, metavar="DIR",
                    help="output directory (default: <file stem>_plots)")
    pl.add_argument("--units", choices=UNIT_CHOICES, default=None,
                    help="axes in these physical units (needs a run with dimensional inputs; "
                         "default: simulator units L, E, 1/omega or zeta_perp L^4/E)")
    pl.set_defaults(handler=_plot)

    an = sub.add_parser("animate", help="animation of a trajectory (MP4 with ffmpeg, else GIF)")
    an.add_argument("trajectory", help="an .h5 file written by counterbend run")
    an.add_argument("-o", "--out", default=None, metavar="FILE",
                    help="movie.mp4 or movie.gif (default: <stem>.mp4 if ffmpeg is available, "
                         "else <stem>.gif)")
    an.add_argument("--scale", type=float, default=None,
                    help="drawn half-spacing of the two filaments, units of L (default 0.02)")
    an.add_argument("--fps", type=float, default=20,
                    help="frames per second of the movie (default 20)")
    an.add_argument("--units", choices=UNIT_CHOICES, default=None,
                    help="axes and clock in these physical units (needs a run with dimensional "
                         "inputs; default: simulator units)")
    an.add_argument("--max-frames", type=int, default=300, metavar="N",
                    help="at most this many frames, evenly subsampled from the trajectory "
                         "(default 300)")
    an.set_defaults(handler=_animate)

    va = sub.add_parser("validate", help="run the validation suite and write its report",
                        description="Small-amplitude limit, where linear theory holds, "
                                    "work-precision, stiff and extreme cases, cost scaling, "
                                    "error bars against converged references (exit status 1 "
                                    "if that check fails).")
    va.add_argument("--quick", action="store_true", help="reduced sweeps (a few minutes on 2 cores)")
    va.add_argument("-o", "--out", default="report", metavar="DIR",
                    help="report directory (default: report)")
    va.set_defaults(handler=_validate)

    ex = sub.add_parser("export", help="write a trajectory for other viewers: VTK (PVD + VTP) or XDMF",
                        description="--vtk writes a ParaView data file (.pvd) indexing one "
                                    "VTK polyline file (.vtp) per frame, read by ParaView, "
                                    "VisIt and pyvista; --xdmf rewrites the .xdmf + .xdmf.h5 "
                                    "description read by ParaView, VisIt and meshio.")
    ex.add_argument("trajectory", help="an .h5 file written by counterbend run")
    ex.add_argument("--vtk", action="store_true", help="PVD + VTP polyline series")
    ex.add_argument("--xdmf", action="store_true", help="XDMF description (+ its .xdmf.h5 data)")
    ex.add_argument("-o", "--out", default=None, metavar="DIR",
                    help="output directory (default: --vtk <file stem>_vtk, --xdmf beside the file)")
    ex.set_defaults(handler=_export)

    rp = sub.add_parser("repair", help="make a trajectory whose writer was killed readable by "
                                       "every HDF5 tool",
                        description="A run killed while appending leaves its file marked open; "
                                    "HDF5 tools other than counterbend then refuse it. This "
                                    "rewrites it as a plain file (every frame kept) and "
                                    "rewrites its XDMF description.")
    rp.add_argument("trajectory", help="an .h5 file written by counterbend run")
    rp.set_defaults(handler=_repair)

    fig = sub.add_parser("figures", help="regenerate the paper's figures (PNG + caption files)",
                         description="Counterparts of the paper's Figs. 2-6 from the linear theory.")
    fig.add_argument("-o", "--out", default="figures", metavar="DIR",
                     help="output directory (default: figures)")
    fig.add_argument("--only", nargs="+", metavar="NAME",
                     help="subset of fig2 fig3 fig4 fig5 fig6 (default: all)")
    fig.add_argument("--quick", action="store_true", help="coarser grids, a few seconds")
    fig.set_defaults(handler=_figures)

    if others:
        from .fitting import cli as fit_cli
        fit_cli.add_parser(sub)
        from .sweep.cli import add_parser as add_sweep_parser
        add_sweep_parser(sub)
    return parser


def _command_of(argv: Optional[Sequence[str]]) -> Optional[str]:
    """The subcommand ``argv`` names (its first word not an option; the top-level parser
    has only --version and --help), or None."""
    return next((a for a in (sys.argv[1:] if argv is None else argv)
                 if not a.startswith("-")), None)


UNIT_CHOICES = ("SI", "um-s-pN")


class UserError(ValueError):
    """Bad command-line input (exit status 2)."""


class _VersionAction(argparse.Action):
    """``--version``: the installed version, looked up only when asked for (reading the
    package metadata costs every other command tens of milliseconds)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show program's version number and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"counterbend {_version()}")
        parser.exit()


def _version():
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("counterbend")
    except PackageNotFoundError:       # a source tree without metadata
        return "unknown"


def _scene_text(name):
    from .scenefile import examples
    ex = examples()
    if name not in ex:
        raise UserError(f"no shipped scene {name!r}; available: {', '.join(ex)}")
    return ex[name][1]


def _scenes(args) -> int:
    import os

    from .scenefile import examples
    if args.name is None:
        if args.copy:
            raise UserError("--copy needs a scene name")
        print("Shipped scenes (counterbend scenes NAME to print, --copy DEST to copy):")
        for name, (desc, _) in examples().items():
            print(f"  {name:12s} {desc}")
        return 0
    text = _scene_text(args.name)
    if args.copy is None:
        print(text, end="")
        return 0
    dest = os.path.join(args.copy, f"{args.name}.toml") if os.path.isdir(args.copy) else args.copy
    if os.path.exists(dest):
        raise UserError(f"{dest} exists; not overwritten")
    with open(dest, "w") as fh:
        fh.write(text)
    print(dest)
    return 0


def _summary(res, path, units=None, compile_s=0.0):
    from .report import summary_lines
    return "\n".join(summary_lines(res, path, units, compile_s=compile_s))


def _summary_units(params, requested):
    """The unit system of the summary: the requested one (which needs dimensional inputs),
    else that of the dimensional inputs, else None."""
    from .units import input_units
    if requested is not None:
        if not params.dimensional:
            raise UserError(f"--units {requested} needs a scene with [bundle.dimensional] inputs "
                            "(the dimensionless [bundle] has no physical scale)")
        return requested
    return input_units(params.dimensional) if params.dimensional else None


def _print_warnings(params, scene, N):
    """One line per parameter on a boundary (counterbend.nonlinear.units.parameter_warnings)."""
    from .units import parameter_warnings
    for msg in parameter_warnings(params, scene, N):
        print(f"counterbend: warning: {msg}", file=sys.stderr)


def _run(args) -> int:
    interrupt = _interrupt_stop()      # before the imports: numba's take seconds
    interrupt.install()
    try:
        return _run_with(args, interrupt)
    finally:
        interrupt.uninstall()


def _run_with(args, interrupt) -> int:
    import os

    from ._jit import compile_timer
    from .h5md import H5MDWriter
    from .restarting import restart
    from .scenefile import DEFAULT_SCENE, load_scene_file, load_scene_text
    from .estimate import simulate
    from .xdmf import XDMFWriter

    if args.restart is not None:
        if args.scene or args.output is not None or args.error_estimate:
            raise UserError("--restart FILE takes no scene file, no -o and no --error-estimate "
                            "(the file holds the run and its settings)")
        _nonempty(args.restart, "--restart")
        # the trajectory is continued in place (its own output); its sidecars are rewritten
        check_outputs(trajectory_outputs(args.restart)[1:], {args.restart: "the trajectory"},
                      "run --restart")
        if args.units is not None:            # check before running, not after
            from .h5md import load
            _summary_units(load(args.restart).params, args.units)
        res = _guarded(args.restart, lambda: restart(args.restart, progress=not args.quiet,
                                                     trackers=[args.sigterm, interrupt]))
        if not args.quiet:
            from .h5md import load
            whole = load(args.restart)
            print(f"restarted: {res.t.size} new frames; the file now holds {whole.t.size}")
            print(_summary(whole, args.restart, _summary_units(whole.params, args.units)))
        return 0
    if args.scene is None:
        spec = load_scene_text(_scene_text(DEFAULT_SCENE), f"the shipped scene '{DEFAULT_SCENE}'")
        stem = DEFAULT_SCENE
    else:
        _nonempty(args.scene, "scene file")
        spec = load_scene_file(args.scene)
        stem = os.path.splitext(os.path.basename(args.scene))[0]
    units = _summary_units(spec.params, args.units)
    if args.grid is not None or args.grading is not None:
        spec = _with_grid(spec, args.grid, args.grading)
    if args.error_estimate and not spec.error_estimate:
        import dataclasses

        from .simulation import Numerics, check_error_estimate
        spec = dataclasses.replace(spec, error_estimate=True)
        check_error_estimate(spec.params, spec.scene, Numerics(N=spec.N, rtol=spec.rtol,
                                                               atol=spec.atol, method=spec.method,
                                                               grid=spec.grid,
                                                               grading=spec.grading,
                                                               error_estimate=True))
    if args.output is not None:
        _nonempty(args.output, "-o/--out")
    out = args.output or spec.output or f"{stem}.h5"
    if os.path.isdir(out):
        raise UserError(f"output file {out} is a directory; give a file name")
    check_outputs(trajectory_outputs(out), {args.scene: "the scene file"}, "run")
    if os.path.exists(out) and not args.force:
        raise UserError(f"output file {out} exists; use --force to overwrite it or "
                        f"--restart {out} to continue it")
    writers = [H5MDWriter(out, scene_file=spec.text, overwrite=args.force), XDMFWriter(out, overwrite=args.force)]
    if not args.quiet:
        extra = ", with error bars (also N/2, N/4)" if spec.error_estimate else ""
        print(f"running {spec.scene.kind} scene from {spec.path}: N = {spec.N}, "
              f"method {spec.method}, rtol {spec.rtol:g}{extra} -> {out}", file=sys.stderr)
        _print_warnings(spec.params, spec.scene, spec.N)

    def run():
        with warnings.catch_warnings():        # already printed above, one line each
            warnings.simplefilter("ignore", ParameterWarning)
            return simulate(spec.params, spec.scene,
                            trackers=[*writers, args.sigterm, interrupt],
                            progress=not args.quiet,
                            **spec.simulate_kwargs())

    with compile_timer() as compiling:       # the first run after install compiles
        res = _guarded(out, run)
    if not args.quiet:
        print(_summary(res, out, units, compiling.seconds))
    return 0


def trajectory_outputs(path: Union[str, os.PathLike[str]]) -> list[str]:
    """Every file a run writing the trajectory ``path`` may create or replace: the
    trajectory, its XDMF sidecars, its lock and its temporary files."""
    from .xdmf import sidecar_files
    path = os.fspath(path)
    sidecars = sidecar_files(path)
    return [path, *sidecars, path + ".lock", path + ".part", *(p + ".part" for p in sidecars)]


def _with_grid(spec, grid, grading):
    """The scene spec with the --grid/--grading overrides (checked: exit 2, one line)."""
    import dataclasses

    from .grid import check_grid
    grid = spec.grid if grid is None else grid
    if grading is None and grid == spec.grid:
        grading = spec.grading
    try:
        check_grid(grid, grading)
    except ValueError as exc:
        raise UserError(f"--{str(exc).split()[0]}: {exc}") from None
    return dataclasses.replace(spec, grid=grid, grading=grading)


def _nonempty(value, what):
    if not str(value).strip():
        raise UserError(f"{what}: the file name is empty")


def _out_dir(path, what="-o/--out"):
    """An output directory: not empty, and not an existing file (exit 2, one line)."""
    import os
    _nonempty(path, what)
    if os.path.exists(path) and not os.path.isdir(path):
        raise UserError(f"{what} {path}: exists and is not a directory; give a directory")
    return path


class RunEnded(Exception):
    """A run that ended with an exit status other than 0 (message already printed)."""

    def __init__(self, code: int):
        super().__init__(code)
        self.code = code


def _guarded(path, run):
    """Run a simulation writing ``path``; map its failures onto exit statuses."""
    from .simulation import OutputFailed, SimulationFailed
    try:
        return run()
    except OutputFailed as exc:
        kept = exc.result.t.size if exc.result is not None else 0
        print(f"counterbend: error: {exc}; {kept} frames computed, those appended before "
              f"the fault are kept; `counterbend run --restart {path}` continues once the "
              "cause is gone", file=sys.stderr)
        raise RunEnded(3) from None
    except SimulationFailed as exc:
        if str(exc) == TERMINATED:
            print(f"counterbend: {TERMINATED}; frames so far kept in {path}", file=sys.stderr)
            raise RunEnded(143) from None
        if str(exc) == INTERRUPTED:
            print(f"counterbend: interrupted; frames so far kept in {path} "
                  f"(`counterbend run --restart {path}` continues)", file=sys.stderr)
            raise RunEnded(130) from None
        print(f"counterbend: error: the solver failed: {exc} (frames so far kept in {path})",
              file=sys.stderr)
        raise RunEnded(3) from None
    except KeyboardInterrupt:
        print(f"counterbend: interrupted; frames so far kept in {path} "
              f"(`counterbend run --restart {path}` continues)", file=sys.stderr)
        raise RunEnded(130) from None


def _export(args) -> int:
    if not (args.vtk or args.xdmf):
        raise UserError("export: say what to write, --vtk and/or --xdmf")
    _nonempty(args.trajectory, "trajectory")
    if args.out is not None:
        _out_dir(args.out)
    from .xdmf import sidecar_files
    stem = os.path.splitext(os.path.basename(args.trajectory))[0]
    vtk_dir = args.out or stem + "_vtk"
    check_outputs(([os.path.join(vtk_dir, stem + ".pvd"), os.path.join(vtk_dir, stem + ".pvd.part")]
                   if args.vtk else []) + (sidecar_files(args.trajectory, args.out)
                                           if args.xdmf else []),
                  {args.trajectory: "the trajectory"}, "export")
    if args.vtk:
        from .vtk_export import export_vtk
        print(export_vtk(args.trajectory, vtk_dir))
    if args.xdmf:
        from .xdmf import write_xdmf
        if args.out is not None:
            os.makedirs(args.out, exist_ok=True)
        print(write_xdmf(args.trajectory, args.out))
    return 0


def _repair(args) -> int:
    from .h5md import repair
    from .xdmf import write_xdmf
    _nonempty(args.trajectory, "trajectory")
    check_outputs(trajectory_outputs(args.trajectory)[1:], {args.trajectory: "the trajectory"},
                  "repair")
    from .h5md import load
    # a file that is no trajectory is refused before anything is said or changed
    has_positions = load(args.trajectory).positions is not None
    if repair(args.trajectory):
        print(f"{args.trajectory}: repaired (every frame kept); HDF5 tools can open it again")
    else:
        print(f"{args.trajectory}: nothing to repair")
    if has_positions:
        print(write_xdmf(args.trajectory))
    return 0


def _plot(args) -> int:
    import os

    from .plotting import plot_trajectory
    out = _out_dir(args.out or os.path.splitext(os.path.basename(args.trajectory))[0] + "_plots")
    check_outputs([out], {args.trajectory: "the trajectory"}, "plot")
    for path in plot_trajectory(args.trajectory, out, units=args.units):
        print(path)
    return 0


def _animate(args) -> int:
    import os

    from .plotting import animate
    out = args.out or os.path.splitext(os.path.basename(args.trajectory))[0]
    if not os.path.isdir(out):
        stem = os.path.splitext(out)[0] if os.path.splitext(out)[1].lower() in (".mp4", ".gif") else out
        check_outputs([stem + ".mp4", stem + ".gif"], {args.trajectory: "the trajectory"},
                      "animate")
    path, how = animate(args.trajectory, out, scale=args.scale, fps=args.fps,
                        max_frames=args.max_frames, units=args.units)
    print(f"{path}: {how}")
    return 0


def _validate(args) -> int:
    from counterbend.validation.suite import main as suite_main
    _out_dir(args.out)
    return suite_main(["--out", args.out] + (["--quick"] if args.quick else []))


def _figures(args) -> int:
    from counterbend.validation.paper_figures import make_figures

    _out_dir(args.out)
    for path in make_figures(args.out, which=args.only, quick=args.quick):
        print(path)
    return 0


TERMINATED = "terminated (SIGTERM)"
INTERRUPTED = "interrupted"


def _interrupt_stop():
    """Ctrl-C during ``run`` as a stop rule (a SignalStop on SIGINT): the first press ends
    the run after its current step, with the file finished and marked ``failed:
    interrupted``; it never raises inside numba's compiler or an HDF5 write, where a
    KeyboardInterrupt is swallowed or leaves half a write.  A second press ends the process
    at once (exit 130, one line)."""
    from .stops import SignalStop

    class InterruptStop(SignalStop):
        def _handle(self, signum, frame):
            if self.requested:
                _exit_interrupted(signum, frame)
            self.requested = True

    return InterruptStop(signal.SIGINT, INTERRUPTED)


def _os_error_text(exc):
    """'PATH: reason' for an OSError (without numpy-style '[Errno 2]' prefixes)."""
    if exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    return exc.strerror or str(exc)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"counterbend: warning: {message}", file=sys.stderr)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The command line (also callable in-process: returns the exit status)."""
    try:
        return _main(argv)
    except KeyboardInterrupt:          # Ctrl-C before or after a run (start-up, printing)
        print("counterbend: interrupted", file=sys.stderr)
        return 130


#: the status of a file whose run a second Ctrl-C ended before it was finished
ABANDONED = "failed: interrupted (a second Ctrl-C ended the process before it finished the file)"


def _exit_interrupted(signum, frame):
    # nothing more is to be saved: mark the files being written (unless a write to one is
    # in flight; readers then see its writer gone) and leave at once, in one line.  Not
    # imported here: no trajectory is being written if h5md was never loaded, nor while
    # its import is still running (the signal can land inside it: no abandon_files yet).
    abandon = getattr(sys.modules.get("counterbend.nonlinear.h5md"), "abandon_files", None)
    if abandon is not None:
        abandon(ABANDONED)
    os.write(2, b"counterbend: interrupted\n")
    os._exit(130)


def console_main() -> int:
    """Entry point of the installed ``counterbend`` program.

    Ctrl-C ends the process at once with exit status 130 and one line, never a traceback
    (a KeyboardInterrupt raised inside an import of a compiled extension surfaces as an
    ImportError): at start-up and shut-down (imports, interpreter exit) and in commands
    with nothing to finish.  ``run`` and ``sweep`` catch it themselves as soon as they
    start (the run finishes its file, the sweep writes what finished; a second Ctrl-C of a
    run leaves at once, marking its file), and end with 130 too.
    """
    signal.signal(signal.SIGINT, _exit_interrupted)
    code = main()
    # the command is over and its files are final: a late Ctrl-C must not turn the exit
    # status into a death by SIGINT while the interpreter shuts down (Python restores the
    # default action of a signal whose handler is Python code then; numba and h5py take a
    # while to unload).  An ignored signal stays ignored through the shutdown.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return code


def _main(argv) -> int:
    import warnings

    parser = build_parser(_command_of(argv))
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    # SIGTERM (kill, batch-scheduler time limits): the run stops after its current step,
    # finishes the trajectory file and marks it "failed: terminated (SIGTERM)"; other
    # commands: SIGTERM ends them at once (exit 143), and they do not import the stop
    # rules (which load the model and numba: the linear commands start without them)
    args.sigterm = None
    if args.handler is _run:
        from .stops import SignalStop
        args.sigterm = SignalStop(reason=TERMINATED)
        args.sigterm.install()
    try:
        with warnings.catch_warnings():    # warnings as one line each, restored afterwards
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            return int(args.handler(args) or 0)
    except RunEnded as exc:            # its one line is printed
        return exc.code
    except ValueError as exc:          # bad user input: one line, no traceback
        print(f"counterbend: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("counterbend: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:            # output piped into `head` and closed
        return 0
    except OSError as exc:             # unwritable output, full disk, ...
        print(f"counterbend: error: {_os_error_text(exc)}", file=sys.stderr)
        return 3
    finally:
        if args.sigterm is not None:
            args.sigterm.uninstall()


if __name__ == "__main__":
    sys.exit(console_main())
