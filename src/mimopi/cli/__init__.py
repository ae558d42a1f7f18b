"""The ``mimopi`` command line: one subcommand per module in this package.

Exit codes follow the exception classes of :mod:`mimopi.exceptions`: bad input
(InputError, PlantCodeError) 2, a computation that cannot finish
(ComputationError) 1, anything else is a bug, 3; every error is one line on stderr.
An interrupt ends every command the same way: SIGINT (Ctrl-C) and SIGTERM unwind the
run (temporary files removed, no half-written output), one line, exit 128 + the
signal's number (130 for Ctrl-C, 143 for SIGTERM), also when a command such as
``tune`` keeps its best result so far.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import re
import signal
import sys
import warnings

import numpy as np

from .._io import PENDING_TEMPORARIES
from .._version import __version__
from ..exceptions import ComputationError, InputError, PlantCodeError
from ._common import _INTERRUPT, interrupted_exit_code, on_sigterm

#: Exit codes by outcome.
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_BUG, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

#: Subcommand modules; each defines ``register(subparsers)`` which sets ``func``.
COMMANDS = ["certify", "field", "reproduce", "tune", "simulate", "falsify"]


class UsageError(Exception):
    """A bad command line (exit code 2)."""


#: RST inline literals (the modules' docstrings are the commands' descriptions): shown bare in --help.
_RST_LITERAL = re.compile(r"``(.+?)``", re.S)


@contextlib.contextmanager
def _sigterm_unwinds():
    try:
        previous = signal.signal(signal.SIGTERM, on_sigterm)
    except ValueError:  # not the main thread (main() called from a worker): leave the handler alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _remove_pending_temporaries():
    for tmp in list(PENDING_TEMPORARIES):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        PENDING_TEMPORARIES.discard(tmp)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        raise UsageError(f"{self.prog}: error: {message}")

    def format_help(self):
        return _RST_LITERAL.sub(r"\1", super().format_help())


def build_parser():
    parser = _Parser(prog="mimopi", description="Certify, tune and simulate MIMO-PI controllers (γ-dissipativity).")
    parser.add_argument("--version", action="version", version=f"mimopi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f".{name}", __name__).register(sub)
    return parser


_NEGATIVE_VALUE = re.compile(r"^-(\d|\.|inf|nan)", re.IGNORECASE)


def _attach_negative_values(argv):
    """``--region -0.7:0.7,...`` -> ``--region=-0.7:0.7,...``.

    argparse takes a value that starts with '-' (and is not a plain number) for an
    option; region, matrix and vector values often do.
    """
    out = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok.startswith("--") and "=" not in tok and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
        else:
            out.append(tok)
            i += 1
    return out


def main(argv=None):
    argv = _attach_negative_values(sys.argv[1:] if argv is None else list(argv))
    _INTERRUPT["signal"] = signal.SIGINT
    # numpy's RuntimeWarnings (an overflow inside a norm) are noise on a command line: every result the
    # library reports is checked for finiteness itself, and says so in one line when it is not.
    with _sigterm_unwinds(), np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return _main(argv)


def _main(argv):
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        code = args.func(args)
        return 0 if code is None else int(code)
    except UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_USAGE
    except (InputError, PlantCodeError) as exc:
        print(f"mimopi: error: {_first_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except ComputationError as exc:  # valid input, but the computation could not finish
        print(f"mimopi: error: {_first_line(exc)}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        _remove_pending_temporaries()
        print("mimopi: interrupted", file=sys.stderr)
        return interrupted_exit_code()
    except BrokenPipeError:
        return EXIT_OK
    except OSError as exc:  # the file system said no (a full disk, a vanished directory)
        print(
            f"mimopi: error: {exc.strerror or _first_line(exc)}"
            + (f": {exc.filename}" if getattr(exc, "filename", None) else ""),
            file=sys.stderr,
        )
        return EXIT_USAGE
    except MemoryError:
        print("mimopi: error: out of memory (use fewer samples, candidates or a smaller grid)", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:
        if os.environ.get("MIMOPI_TRACEBACK"):
            raise
        print(
            f"mimopi: internal error (a bug, please report it): {type(exc).__name__}: {_first_line(exc)} "
            "(MIMOPI_TRACEBACK=1 shows the traceback)",
            file=sys.stderr,
        )
        return EXIT_BUG


def _first_line(exc):
    text = str(exc)
    return text.splitlines()[0] if text.strip() else type(exc).__name__
