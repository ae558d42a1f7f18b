"""Argument parsing shared by the CLI commands: matrices, regions, plants, gains."""

from __future__ import annotations

import importlib.util
import os
import re
import signal
import sys

import numpy as np

from .._certificate import Certificate
from .._gains import PIGains
from .._io import check_figure_format, output_target
from .._plant import Plant
from .._plots._base import pyplot, save
from .._region import Box
from .._verify_certificate import verify_certificate
from ..examples import BUILTIN_PLANTS
from ..exceptions import InputError, PlantCodeError


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the run is, so that it unwinds (and cleans up) like a Ctrl-C."""


#: The signal that interrupted the run (SIGINT unless SIGTERM came).
_INTERRUPT = {"signal": signal.SIGINT}


def on_sigterm(signum, frame):
    """The CLI's SIGTERM handler: remember the signal and unwind the run like a Ctrl-C."""
    _INTERRUPT["signal"] = signum
    raise Terminated()


def interrupted_exit_code():
    """128 + the number of the signal that interrupted the run (130 for Ctrl-C, 143 for SIGTERM)."""
    return 128 + int(_INTERRUPT["signal"])


# Plain decimal numbers only: Python's float() and int() also take "1_7", Arabic-Indic digits and
# surrounding spaces, which no one means on a command line. inf and nan are read so that the
# callers can refuse them by name.
_DECIMAL = re.compile(
    r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:inf|infinity|nan)", re.IGNORECASE
)
_INTEGER = re.compile(r"[+-]?[0-9]+")


def number(text):
    """A plain decimal number (``12``, ``-0.7``, ``1e-3``); ValueError for anything else (argparse ``type``)."""
    if not isinstance(text, str) or not _DECIMAL.fullmatch(text):
        raise ValueError(f"not a plain decimal number: {text!r}")
    return float(text)


def integer(text):
    """A plain decimal integer (``40``, ``-3``); ValueError for anything else (argparse ``type``)."""
    if not isinstance(text, str) or not _INTEGER.fullmatch(text):
        raise ValueError(f"not a plain decimal integer: {text!r}")
    return int(text)


def _entries(text):
    """The entries of ``"a,b c"`` (split by commas and spaces); ValueError for an empty entry (``"1,,2"``)."""
    out = []
    for part in str(text).split(","):
        bits = part.split()
        if not bits:
            raise ValueError("an empty entry between commas")
        out.extend(bits)
    return out


def parse_matrix(text, name):
    """``"a,b;c,d"`` -> 2-d float array (rows split by ';', entries by ',' or spaces)."""
    if text is None:
        return None
    rows = [r.strip() for r in str(text).strip().strip("[]").split(";")]
    if not rows or any(not r for r in rows):
        raise InputError(f"{name}: malformed matrix {text!r}: expected rows like 'a,b;c,d'")
    out = []
    for r in rows:
        try:
            out.append([number(p) for p in _entries(r)])
        except ValueError:
            raise InputError(f"{name}: malformed matrix {text!r}: {r!r} is not a list of numbers") from None
    widths = {len(r) for r in out}
    if len(widths) != 1:
        raise InputError(f"{name}: malformed matrix {text!r}: rows have different lengths {sorted(widths)}")
    arr = np.array(out, dtype=float)
    if not np.isfinite(arr).all():
        raise InputError(f"{name}: matrix {text!r} contains NaN or inf")
    return arr


def parse_vector(text, name, length=None):
    try:
        vec = np.array([number(p) for p in _entries(text)], dtype=float)
    except ValueError:
        raise InputError(f"{name}: expected comma-separated numbers, got {text!r}") from None
    if vec.size == 0:
        raise InputError(f"{name}: expected comma-separated numbers, got {text!r}")
    if not np.isfinite(vec).all():
        raise InputError(f"{name}: {text!r} contains NaN or inf")
    if length is not None and vec.size != length:
        raise InputError(f"{name}: expected {length} numbers, got {vec.size} in {text!r}")
    return vec


def parse_intervals(text, name):
    """``"-0.7:0.7,-0.3:0.3"`` -> (lo, hi) arrays."""
    lo, hi = [], []
    for part in str(text).split(","):
        part = part.strip()
        bits = part.split(":")
        if len(bits) != 2:
            raise InputError(
                f"{name}: malformed interval {part!r} in {text!r}: expected lo:hi per axis, comma-separated"
            )
        try:
            a, b = number(bits[0].strip()), number(bits[1].strip())
        except ValueError:
            raise InputError(f"{name}: malformed interval {part!r} in {text!r}: lo and hi must be numbers") from None
        if not (np.isfinite(a) and np.isfinite(b)):
            raise InputError(f"{name}: interval {part!r} is not finite")
        lo.append(a)
        hi.append(b)
    return np.array(lo), np.array(hi)


def parse_region(text, plant, samples=None, name="--region"):
    if text is None:
        if plant.default_region is None:
            raise InputError(
                f"{name}: plant '{plant.name}' has no default region; give one, e.g. --region -0.1:0.1,..."
            )
        region = plant.default_region
        try:
            return region if samples is None else region.with_samples(samples)
        except (ValueError, TypeError) as exc:
            raise InputError(_renamed(exc, {"samples": "--samples"})) from None
    lo, hi = parse_intervals(text, name)
    if lo.size != plant.n:
        raise InputError(f"{name}: has {lo.size} intervals, plant '{plant.name}' has {plant.n} states")
    try:
        return Box(lo, hi, samples=samples)
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        if msg.startswith("samples:"):
            raise InputError(_renamed(exc, {"samples": "--samples"})) from None
        raise InputError(f"{name}: {msg[len('region: ') :] if msg.startswith('region: ') else msg}") from None


def _renamed(exc, mapping):
    """The first line of a library error with its leading argument name replaced by the CLI option."""
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    head, sep, rest = msg.partition(":")
    return f"{mapping[head]}:{rest}" if sep and head in mapping else msg


def read_certificate(path, name="--certificate", plant=None):
    """A certificate JSON file, with errors named after the option; refused when it does not verify for ``plant``."""
    try:
        cert = Certificate.from_json(path)
    except (ValueError, TypeError, OverflowError) as exc:
        raise InputError(_renamed(exc, {"certificate": name})) from None
    if plant is not None:
        verdict = verify_certificate(cert, plant)
        if not verdict.ok:
            raise InputError(f"{name}: {path} {verdict.reason} for plant '{plant.name}'")
    return cert


def parse_ints(text, name, what, minimum=None):
    """``"40,20"`` -> 40 or (40, 20); ``what`` says what the integers count (e.g. "points per axis")."""
    try:
        vals = [integer(p) for p in _entries(text)]
    except ValueError:
        raise InputError(f"{name}: expected integers ({what}), got {text!r}") from None
    if not vals:
        raise InputError(f"{name}: expected integers ({what}), got {text!r}")
    if minimum is not None and any(v < minimum for v in vals):
        raise InputError(f"{name}: expected integers >= {minimum} ({what}), got {text!r}")
    return vals[0] if len(vals) == 1 else tuple(vals)


def parse_samples(text, name="--samples"):
    """Points per axis of a region sample, or None (the region's default); the region checks the values."""
    return None if text is None else parse_ints(text, name, "points per axis")


def load_plant(spec):
    """A built-in plant name or ``path/to/file.py:factory``.

    Loading a file runs its code (like ``python file.py`` would): only load
    files you trust. The factory is called without arguments and must return
    a :class:`mimopi.Plant`.
    """
    if spec in BUILTIN_PLANTS:
        return BUILTIN_PLANTS[spec]()
    if ":" not in spec or not spec.rsplit(":", 1)[0].endswith(".py"):
        raise InputError(
            f"--plant: unknown plant {spec!r}; use one of {', '.join(BUILTIN_PLANTS)} or path/to/file.py:factory"
        )
    path, factory = spec.rsplit(":", 1)
    if not os.path.isfile(path):
        raise InputError(f"--plant: cannot read plant file {path!r}: no such file")
    if not factory.isidentifier():
        raise InputError(f"--plant: {factory!r} is not a function name")
    mod_name = f"_mimopi_user_plant_{abs(hash(os.path.abspath(path)))}"
    try:
        spec_obj = importlib.util.spec_from_file_location(mod_name, path)
        module = importlib.util.module_from_spec(spec_obj)
        sys.modules[mod_name] = module
        spec_obj.loader.exec_module(module)
    except SystemExit as exc:
        sys.modules.pop(mod_name, None)
        raise InputError(
            f"--plant: loading {path!r} called sys.exit({exc.code!r}); a plant file must only define functions"
        ) from None
    except Exception as exc:
        sys.modules.pop(mod_name, None)
        raise InputError(
            f"--plant: cannot load {path!r}: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        ) from None
    fn = getattr(module, factory, None)
    if fn is None or not callable(fn):
        raise InputError(f"--plant: {path!r} has no function {factory!r}")
    try:
        plant = fn()
    except PlantCodeError:
        raise  # the plant's f or Jacobian is broken: already one line naming the plant, the function and the point
    except SystemExit as exc:
        raise InputError(f"--plant: {factory}() called sys.exit({exc.code!r})") from None
    except (ValueError, TypeError) as exc:
        raise InputError(
            f"--plant: {factory}() failed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
        ) from None
    except Exception as exc:
        raise InputError(
            f"--plant: {factory}() raised {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        ) from None
    if not isinstance(plant, Plant):
        raise InputError(f"--plant: {factory}() returned {type(plant).__name__}, expected a mimopi.Plant")
    return plant


def parse_gains(args, plant):
    """Gains from --gains FILE, or --kp/--ki, or the plant's reference gains."""
    gains_file = getattr(args, "gains", None)
    if gains_file is not None:
        if args.kp is not None or args.ki is not None:
            raise InputError("--gains: give either --gains or --kp/--ki, not both")
        try:
            gains = PIGains.from_json(gains_file)
        except (ValueError, TypeError) as exc:
            raise InputError(_renamed(exc, {"gains": "--gains"})) from None
    elif args.kp is not None or args.ki is not None:
        if args.kp is None or args.ki is None:
            raise InputError(f"{'--ki' if args.ki is None else '--kp'}: give both --kp and --ki")
        KP = parse_matrix(args.kp, "--kp")
        KI = parse_matrix(args.ki, "--ki")
        if KP.shape != (plant.m, plant.n):
            raise InputError(
                f"--kp: expected a {plant.m}x{plant.n} matrix for plant '{plant.name}', got {KP.shape[0]}x{KP.shape[1]}"
            )
        if KI.shape != (plant.m, plant.p):
            raise InputError(
                f"--ki: expected a {plant.m}x{plant.p} matrix for plant '{plant.name}', got {KI.shape[0]}x{KI.shape[1]}"
            )
        gains = PIGains(KP, KI)
    else:
        if plant.reference_gains is None:
            raise InputError(f"--kp: plant '{plant.name}' has no reference gains; give --kp and --ki")
        gains = plant.reference_gains
    return gains.check_fits(plant, "--gains" if gains_file else "--kp/--ki")


def add_plant_args(parser, gains=True):
    parser.add_argument(
        "--plant",
        default="uav",
        help="built-in plant (uav, attitude) or path/to/file.py:factory, a function of no arguments "
        "returning a mimopi.Plant; loading the file runs its code, so only load files you trust [uav]",
    )
    if gains:
        parser.add_argument("--kp", help='proportional gain K_P, rows separated by ";", e.g. "1.7,0.59;-0.59,1.96"')
        parser.add_argument("--ki", help="integral gain K_I, same format")
        parser.add_argument("--gains", metavar="FILE", help="read K_P and K_I from a JSON file (e.g. from mimopi tune)")


def save_plot(path, draw, figsize):
    """A one-axes figure of size ``figsize``, drawn by ``draw(ax=ax)``, saved (atomically) to ``path``."""
    fig, ax = pyplot().subplots(figsize=figsize)
    draw(ax=ax)
    save(fig, path)


def check_figure_path(path, name):
    """:func:`check_output_path` plus: the extension is a format matplotlib can write."""
    if path is None:
        return None
    check_output_path(path, name)
    check_figure_format(path, name)
    return path


def check_output_path(path, name):
    """Fail early (before any work) when an output file cannot be written (``-``: standard output)."""
    if path is None:
        return None
    kind, target = output_target(path, name)
    if kind != "file":
        return path
    directory = os.path.dirname(target) or "."
    if not os.path.isdir(directory):
        raise InputError(f"{name}: directory {directory!r} does not exist")
    if not os.access(directory, os.W_OK):
        raise InputError(f"{name}: directory {directory!r} is not writable")
    if os.path.isdir(path):
        raise InputError(f"{name}: {path!r} is a directory")
    return path
