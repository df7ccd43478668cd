"""`rrrt demo`: the report of the thesis's examples recomputed from the model."""

import argparse

from .common import Result, Subparsers, add_common_options, file_name

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "the thesis's examples recomputed from the model, beside the thesis's numbers"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help=HELP,
        description="Print the report: each section recomputes the thesis's examples and compares them "
                    "with the thesis's printed numbers, naming its errata. With --plot DIR, sections that "
                    "draw figures write them into DIR (created if needed); figures already there are "
                    "replaced only with --force.")
    p.add_argument("--plot", metavar="DIR", type=file_name, help="directory for the figures")
    p.add_argument("--force", action="store_true", help="replace figures that already exist in DIR")
    add_common_options(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..present.report import build_report, render_text

    report = build_report(plot_dir=args.plot, force=args.force)
    text = render_text(report)
    if report.figures:
        text += "\nFigures written:\n" + "\n".join(f"  {p}" for p in report.figures) + "\n"
    return Result(report.data(), text.rstrip("\n"))
