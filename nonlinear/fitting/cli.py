"""``counterbend fit relaxation|probe|beat DATA.csv --json OUT.json [--plot DIR]`` and
``counterbend fit synthesize ...`` (example data from the simulator)."""
from __future__ import annotations

import argparse
import math
import os
import sys

from ..userfiles import check_outputs

__all__ = ['add_parser']

EXPERIMENTS = ("relaxation", "probe", "beat")


def _pair(text):
    try:
        parts = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected FX,FY (two numbers), got {text!r}") from None
    if len(parts) != 2 or not all(math.isfinite(v) for v in parts):
        raise argparse.ArgumentTypeError(f"expected FX,FY (two finite numbers), got {text!r}")
    return tuple(parts)


def _known(values):
    out = {}
    for item in values or ():
        for part in item.split(","):
            name, sep, val = part.partition("=")
            name = name.strip()
            if not sep or not name:
                raise ValueError(f"--known expects NAME=VALUE (e.g. gamma=0), got {part!r}")
            if name in out:
                raise ValueError(f"--known {name}: given twice ({out[name]:g} and {val})")
            try:
                out[name] = float(val)
            except ValueError:
                raise ValueError(f"--known {name}: value must be a number, got {val!r}") from None
    return out


def _common(p):
    p.add_argument("data", help="CSV file (header line; '#' comment lines)")
    p.add_argument("--json", metavar="OUT.json", help="write the fitted parameters here")
    p.add_argument("--plot", metavar="DIR", help="write PNGs: data vs model, residuals, "
                                                 "parameter correlations")
    p.add_argument("--drag-ratio", type=float, default=0.5, help="zeta_par/zeta_perp (default 0.5)")
    p.add_argument("--known", action="append", metavar="NAME=VALUE",
                   help="fix a parameter, e.g. --known gamma=0 (repeatable)")
    p.add_argument("--model", choices=("auto", "linear", "nonlinear"), default="auto",
                   help="forward model (default auto: the simulator unless the linear theory "
                        "is indistinguishable from it within the noise)")
    p.add_argument("--length", type=float, default=1.0,
                   help="bundle length L in the unit of x,y columns (default 1)")
    p.add_argument("--N", type=int, default=32, help="first number of segments (default 32)")
    p.add_argument("--N-max", type=int, default=256,
                   help="largest number of segments of the refinement (default 256)")
    p.add_argument("--method", choices=("profile", "laplace", "mcmc"), default="profile",
                   help="95%% interval: profile likelihood (default), laplace (Jacobian), or "
                        "mcmc (emcee posterior; pip install 'counterbend[mcmc]')")
    p.add_argument("--mcmc-steps", type=int, default=600, metavar="STEPS",
                   help="--method mcmc: steps per walker (default 600; first half discarded)")
    p.add_argument("--force-overwrite", action="store_true",
                   help="overwrite an existing --json file")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--verbose", action="store_true", help="print the fit's progress")


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``counterbend fit`` subcommand (and ``fit synthesize``) on ``sub``."""
    fit = sub.add_parser("fit", help="fit mu, gamma and time scale / Sp to experimental data",
                         description="Least-squares fit of the bundle model to relaxation, "
                                     "probe or beat data, with 95% intervals that include "
                                     "the model's discretisation error.")
    fsub = fit.add_subparsers(dest="experiment", metavar="EXPERIMENT")
    fit.set_defaults(handler=_fit_help, fit_parser=fit)
    r = fsub.add_parser("relaxation", help="clamped bundle relaxing: mu, gamma, time_scale",
                        description="Columns t,s,theta (or t,x,y), long format; clamped base at "
                                    "s = 0, free tip; the first time's shape is the initial "
                                    "shape. time_scale = zeta_perp L^4 / E in the data's time unit.")
    _common(r)
    r.set_defaults(handler=_fit)
    p = fsub.add_parser("probe", help="static shape under a point force: mu, gamma",
                        description="Columns s,theta (or x,y); clamped base; lab-fixed force.")
    _common(p)
    p.add_argument("--force", type=_pair, required=True, metavar="FX,FY",
                   help="point force in units of E/L^2")
    p.add_argument("--position", type=float, required=True, metavar="SP",
                   help="arclength of the loaded point, in (0, 1]")
    p.set_defaults(handler=_fit)
    b = fsub.add_parser("beat", help="driven beat over >= 1 period: mu, gamma, Sp",
                        description="Columns t,s,theta (or t,x,y), t in seconds, at least one "
                                    "period of a pinned bundle driven by its base angle.")
    _common(b)
    b.add_argument("--frequency", type=float, required=True, metavar="HZ",
                   help="beat frequency (1 / the data's time unit)")
    b.set_defaults(handler=_fit)

    sy = fsub.add_parser("synthesize", help="write example data from the simulator (+ noise)",
                         description="Synthetic relaxation, probe or beat data (simulator at N "
                                     "segments, uniform s grid with s = 0 and 1, Gaussian noise).")
    sy.add_argument("kind", choices=EXPERIMENTS, help="which experiment")
    sy.add_argument("-o", "--out", required=True, help="CSV file to write")
    sy.add_argument("--mu", type=float, default=100.0, help="sliding resistance (default 100)")
    sy.add_argument("--gamma", type=float, default=0.0, help="basal compliance (default 0)")
    sy.add_argument("--time-scale", type=float, default=1.0, help="relaxation: zeta_perp L^4/E")
    sy.add_argument("--arc", type=float, default=1.0,
                    help="relaxation: initial curvature (theta = ARC s), rad")
    sy.add_argument("--Sp", type=float, default=4.0, help="beat: sperm number")
    sy.add_argument("--amplitude", type=float, default=0.4362, help="beat: base angle amplitude")
    sy.add_argument("--frequency", type=float, default=1.0, help="beat: Hz")
    sy.add_argument("--force", type=_pair, default=(0.0, 2.0), metavar="FX,FY",
                    help="probe: point force in E/L^2 (default 0,2)")
    sy.add_argument("--position", type=float, default=0.5, help="probe: loaded arclength (default 0.5)")
    sy.add_argument("--noise", type=float, default=0.0, help="std of the angle (or position) noise")
    sy.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    sy.add_argument("--N", type=int, default=200, help="segments of the simulator (default 200)")
    sy.add_argument("--points", type=int, default=41, help="arclength points per frame")
    sy.add_argument("--times", type=int, default=21, help="frames (relaxation; beat: per period)")
    sy.add_argument("--positions", action="store_true", help="write x,y instead of theta")
    sy.add_argument("--force-overwrite", action="store_true", help="overwrite an existing file")
    sy.set_defaults(handler=_synthesize)


def _fit_help(args):
    args.fit_parser.print_help()
    return 0


def _fit(args):
    from ..simulation import SimulationFailed
    from .fit import fit_beat, fit_probe, fit_relaxation
    from .data import DataError

    known = _known(args.known)
    kw = dict(drag_ratio=args.drag_ratio, known=known, model=args.model, N=args.N,
              N_max=args.N_max, length=args.length, method=args.method,
              mcmc_steps=args.mcmc_steps,
              progress=(lambda m: print(m, file=sys.stderr)) if args.verbose else None)
    for flag in ("json", "plot"):
        if getattr(args, flag) is not None and not getattr(args, flag).strip():
            raise ValueError(f"--{flag}: the name is empty")
    if args.plot and os.path.exists(args.plot) and not os.path.isdir(args.plot):
        raise ValueError(f"--plot {args.plot}: exists and is not a directory")
    check_outputs([args.json, args.json and f"{args.json}.tmp{os.getpid()}", args.plot],
                  {args.data: "the data file"}, "fit")
    if args.json and os.path.isfile(args.json) and not args.force_overwrite:
        raise ValueError(f"--json {args.json}: exists; use --force-overwrite to replace it")
    if args.json and os.path.isdir(args.json):
        raise ValueError(f"--json {args.json}: is a directory")
    if args.json and not os.path.isdir(os.path.dirname(os.path.abspath(args.json))):
        raise ValueError(f"--json {args.json}: its directory does not exist")
    try:
        if args.experiment == "relaxation":
            res = fit_relaxation(args.data, **kw)
        elif args.experiment == "probe":
            res = fit_probe(args.data, args.force, args.position, **kw)
        else:
            res = fit_beat(args.data, args.frequency, **kw)
    except DataError:
        raise
    except (RuntimeError, SimulationFailed) as exc:
        print(f"counterbend: error: the model failed during the fit: {exc}", file=sys.stderr)
        return 3
    if args.json:
        res.to_json(args.json)
    if args.plot:
        from .plots import plot_fit
        paths = plot_fit(res, args.plot)
    if not args.quiet:
        print(res.summary())
        if args.json:
            print(f"written {args.json}")
        if args.plot:
            print("plots: " + ", ".join(paths))
    return 0


def _synthesize(args):
    from . import synthetic as S

    if not (math.isfinite(args.noise) and args.noise >= 0):
        raise ValueError(f"--noise must be in [0, inf), got {args.noise!r}")
    if args.points < 4:
        raise ValueError(f"--points must be an integer >= 4, got {args.points}")
    if args.times < 2:
        raise ValueError(f"--times must be an integer >= 2, got {args.times}")
    if os.path.exists(args.out) and not args.force_overwrite:
        raise ValueError(f"{args.out} exists; use --force-overwrite to replace it")
    if args.kind == "relaxation":
        head, rows = S.relaxation_data(args.mu, args.gamma, args.time_scale,
                                       initial=("arc", args.arc), n_times=args.times,
                                       n_s=args.points, noise=args.noise, seed=args.seed,
                                       N=args.N, positions=args.positions)
        cols = ["t", "x", "y"] if args.positions else ["t", "s", "theta"]
    elif args.kind == "probe":
        head, rows = S.probe_data(args.mu, args.gamma, args.force, args.position,
                                  n_s=args.points, noise=args.noise, seed=args.seed, N=args.N,
                                  positions=args.positions)
        cols = ["x", "y"] if args.positions else ["s", "theta"]
    else:
        head, rows = S.beat_data(args.mu, args.gamma, args.Sp, args.amplitude, args.frequency,
                                 n_times=args.times, n_s=args.points, noise=args.noise,
                                 seed=args.seed, N=args.N, positions=args.positions)
        cols = ["t", "x", "y"] if args.positions else ["t", "s", "theta"]
    S.write_csv(args.out, head, rows, cols)
    print(f"{args.out}: {len(rows)} rows ({head})")
    return 0
