"""Atomic file output and JSON encoding of numpy values."""

from __future__ import annotations

import io
import json
import math
import os
import stat
import sys
import tempfile

import numpy as np

from .exceptions import InputError


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Largest JSON file read (certificates, gains, results): a bigger one is refused before it is read.
MAX_JSON_BYTES = 64 * 2**20

#: Temporary files of atomic writes in progress; removed on SIGTERM as on SIGINT (see cli).
PENDING_TEMPORARIES = set()


def output_target(path, name="output"):
    """Where an output named ``path`` goes: ``("stdout", None)``, ``("device", p)`` or ``("file", p)``.

    ``"-"`` is standard output; an existing character device (``/dev/null``, a terminal) is written
    through, never replaced; a symlink is followed, so the file it points to is replaced and the link
    kept. Anything else that exists and is not a regular file (a directory, a FIFO, a socket, a block
    device) is refused with a one-line InputError naming ``name``.
    """
    path = os.fspath(path)
    if path == "-":
        return "stdout", None
    real = os.path.realpath(path)
    try:
        st = os.stat(real)
    except FileNotFoundError:
        return "file", real
    except OSError as exc:
        raise InputError(f"{name}: cannot write {path}: {exc.strerror or exc}") from None
    if stat.S_ISCHR(st.st_mode):
        return "device", real
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{name}: {path!r} is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(
            f"{name}: {path!r} is not a regular file (a FIFO, socket or block device); refusing to replace it "
            "(use '-' for standard output)"
        )
    return "file", real


def _tmp_beside(path):
    directory = os.path.dirname(os.path.abspath(path)) or "."
    fd, tmp = tempfile.mkstemp(prefix=".mimopi-", suffix=".tmp", dir=directory)
    PENDING_TEMPORARIES.add(tmp)
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)  # an existing file keeps its mode
    except OSError:
        mode = 0o666 & ~_umask()  # mkstemp creates 0600; give a new file the user's usual mode
    os.chmod(tmp, mode)
    return fd, tmp


def _write_through(path, data, name):
    try:
        if path is None:
            sys.stdout.flush()
            sys.stdout.buffer.write(data)
            sys.stdout.buffer.flush()
        else:
            with open(path, "wb") as fh:
                fh.write(data)
    except OSError as exc:
        raise InputError(f"{name}: cannot write {path or 'standard output'}: {exc.strerror or exc}") from exc


def atomic_write_bytes(path, data, name="output"):
    """Write to a temporary file in the same directory, then rename: never a half-written file.

    ``"-"`` and character devices are written through (:func:`output_target`); a symlink's target is
    replaced, the link kept; an existing file keeps its mode.
    """
    kind, path = output_target(path, name)
    if kind != "file":
        return _write_through(path, data, name)
    try:
        fd, tmp = _tmp_beside(path)
    except OSError as exc:
        raise InputError(f"{name}: cannot write to {path}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())  # the rename must not reach the disk before the data
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise InputError(f"{name}: cannot write {path}: {exc.strerror or exc}") from exc
        raise
    finally:
        PENDING_TEMPORARIES.discard(tmp)


def atomic_write_text(path, text, name="output"):
    atomic_write_bytes(path, text.encode("utf-8"), name)


def to_jsonable(obj):
    """Convert numpy scalars/arrays (recursively) to JSON-ready Python values; NaN/inf -> None."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if hasattr(obj, "to_dict"):
        return to_jsonable(obj.to_dict())
    return obj


def atomic_write_json(path, obj):
    """``obj`` (numpy values allowed, see :func:`to_jsonable`) as indented JSON, written atomically."""
    atomic_write_text(path, json.dumps(to_jsonable(obj), indent=2) + "\n")


def check_figure_format(path, name="path"):
    """The figure format of ``path``'s extension (png when none); ValueError naming ``name`` if matplotlib cannot write it."""
    from matplotlib.backend_bases import FigureCanvasBase

    fmt = os.path.splitext(os.fspath(path))[1].lstrip(".").lower() or "png"
    formats = FigureCanvasBase.get_supported_filetypes()
    if fmt not in formats:
        raise InputError(f"{name}: cannot write a figure as .{fmt}; use one of {', '.join(sorted(formats))}")
    return fmt


def atomic_savefig(fig, path, **kwargs):
    """Save a matplotlib figure atomically (format from the extension)."""
    fmt = check_figure_format(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, **kwargs)
    atomic_write_bytes(path, buf.getvalue())


def read_json(path, what):
    """Parse a JSON file; one-line ValueError starting with ``what`` when it cannot be read or parsed.

    Only a regular file of at most :data:`MAX_JSON_BYTES` is read: a FIFO or a device (``/dev/zero``)
    is refused before it is opened (opening a FIFO blocks; a device may never end), and the size is
    checked before reading. Integers longer than 4300 digits and numbers that overflow a float are
    refused by name.
    """
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{what}: {path} is not a regular file (a FIFO, device or directory)")
        if st.st_size > MAX_JSON_BYTES:
            raise InputError(
                f"{what}: {path} is {st.st_size} bytes, more than the {MAX_JSON_BYTES} a mimopi file can be"
            )
        with open(path, encoding="utf-8") as fh:
            text = fh.read(MAX_JSON_BYTES + 1)
        if len(text) > MAX_JSON_BYTES:
            raise InputError(f"{what}: {path} is larger than the {MAX_JSON_BYTES} bytes a mimopi file can be")
        return json.loads(text, parse_float=_finite_float, parse_int=_bounded_int, parse_constant=_no_constant)
    except InputError:
        raise
    except OSError as exc:
        raise InputError(f"{what}: cannot read {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{what}: {path} is not a text (UTF-8) file") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{what}: {path} is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise InputError(f"{what}: {path} is nested too deeply to be a mimopi file") from None
    except ValueError as exc:  # an integer past Python's digit limit, a float that overflows, NaN
        raise InputError(f"{what}: {path}: {str(exc).splitlines()[0]}") from None


def _finite_float(text):
    x = float(text)
    if not math.isfinite(x):
        raise ValueError(f"the number {text[:20]}{'...' if len(text) > 20 else ''} is too large for a float")
    return x


def _bounded_int(text):
    if len(text.lstrip("-")) > 300:  # beyond any float: a count or a number mimopi could not use
        raise ValueError(f"the integer {text[:20]}... ({len(text)} digits) is too large")
    return int(text)


def _no_constant(text):
    raise ValueError(f"{text} is not a number mimopi reads (use null)")
