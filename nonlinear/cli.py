"""The ``counterbend`` command: one entry point, one subcommand per job.

User errors (bad parameters, unreadable files) exit with status 2 and a one-line
reason on stderr, never a traceback.
"""
from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    from counterbend.linear import cli as linear_cli

    parser = argparse.ArgumentParser(
        prog="counterbend",
        description="Cross-linked filament bundles (flagella, cilia) in viscous fluid: "
                    "linear theory and nonlinear simulation.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    linear_cli.add_parser(sub)
    fig = sub.add_parser("figures", help="regenerate the paper's figures (PNG + caption files)",
                         description="Counterparts of the paper's Figs. 2-6 from the linear theory.")
    fig.add_argument("--out", default="figures", help="output directory (default: figures)")
    fig.add_argument("--only", nargs="+", metavar="NAME",
                     help="subset of fig2 fig3 fig4 fig5 fig6 (default: all)")
    fig.add_argument("--quick", action="store_true", help="coarser grids, a few seconds")
    fig.set_defaults(handler=_figures)
    return parser


def _figures(args) -> int:
    from counterbend.validation.paper_figures import make_figures

    for path in make_figures(args.out, which=args.only, quick=args.quick):
        print(path)
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args.handler(args) or 0)
    except ValueError as exc:          # bad user input: one line, no traceback
        print(f"counterbend: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:            # output piped into `head` and closed
        return 0


if __name__ == "__main__":
    sys.exit(main())
