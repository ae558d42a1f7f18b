"""``mimopi reproduce``: the paper's experiments in one command, published numbers beside ours."""

from __future__ import annotations

from .._report import reproduce
from .._report._output import check_writable
from ..exceptions import InputError
from ._common import _renamed


def register(sub):
    p = sub.add_parser(
        "reproduce", help="reproduce the paper's tables and figures into a directory", description=__doc__
    )
    p.add_argument("--out", default="mimopi-reproduce", metavar="DIR", help="output directory [mimopi-reproduce]")
    p.add_argument("--quick", action="store_true", help="coarse grids and short runs (a smoke test)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def run(args):
    try:  # before any work; an error later in the run keeps its own class
        out_dir = check_writable(args.out)
    except InputError as exc:
        raise InputError(_renamed(exc, {"out_dir": "--out"})) from None
    try:
        result = reproduce(out_dir, quick=args.quick, progress=not args.quiet)
    except InputError as exc:  # the folder is locked by another run
        if not str(exc).startswith("out_dir:"):
            raise
        raise InputError(_renamed(exc, {"out_dir": "--out"})) from None
    print(f"wrote {len(result.files)} files to {result.out_dir} in {result.timings['total']:.1f} s; open report.html")
    return 0
