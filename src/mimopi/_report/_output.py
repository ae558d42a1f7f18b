"""The report's directory: checked and locked before any work, built beside it, then swapped in as a set."""

from __future__ import annotations

import fcntl
import os
import shutil
import stat
import tempfile

from .._io import atomic_savefig, atomic_write_json, atomic_write_text
from .._plots._base import pyplot
from ..exceptions import InputError, InputTypeError

#: Resolution of the report's figures.
FIGURE_DPI = 130


def check_writable(out_dir):
    """Create ``out_dir`` if needed; raise InputError('out_dir: ...') when it cannot be written."""
    if not isinstance(out_dir, (str, bytes, os.PathLike)):
        raise InputTypeError(f"out_dir: expected a path, got {type(out_dir).__name__}")
    out_dir = os.fspath(out_dir)
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise InputError(f"out_dir: {out_dir!r} exists and is not a directory")
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as exc:
        raise InputError(f"out_dir: cannot create directory {out_dir!r}: {exc.strerror or exc}") from None
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise InputError(f"out_dir: directory {out_dir!r} is not writable")
    try:
        fd, probe = tempfile.mkstemp(prefix=".mimopi-write-test-", dir=out_dir)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"out_dir: directory {out_dir!r} is not writable: {exc.strerror or exc}") from None
    return out_dir


class OutputDir:
    """A checked, locked directory whose files are written as a set; records the name of every file, in order.

    Use it as a context manager: the files go into a temporary folder beside the directory, and only
    when the block ends without an exception is that folder swapped in for the directory (files of
    the old directory that the new set does not write are carried over). An interrupted run leaves
    the old directory as it was. While the block runs the directory is locked (``flock`` on a lock
    file beside it): a second run into the same directory is refused, not mixed in.
    """

    def __init__(self, out_dir):
        self.path = check_writable(out_dir)
        self.files = []
        self._lock = None
        self._build = None

    def __enter__(self):
        parent, base = os.path.split(os.path.abspath(self.path))
        try:
            lock = open(os.path.join(parent, f".{base}.mimopi-lock"), "a")  # noqa: SIM115 - held until __exit__
        except OSError as exc:
            raise InputError(
                f"out_dir: the report is built beside {self.path!r}, but {parent!r} is not writable: "
                f"{exc.strerror or exc}"
            ) from None
        try:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            raise InputError(f"out_dir: another mimopi run is writing into {self.path!r}; wait for it") from None
        self._lock = lock
        self._build = tempfile.mkdtemp(prefix=f".{base}.mimopi-build-", dir=parent)
        return self

    def __exit__(self, kind, exc, tb):
        try:
            if kind is None:
                self._swap()
        finally:
            if self._build is not None and os.path.isdir(self._build):
                shutil.rmtree(self._build, ignore_errors=True)
            self._build = None
            self._lock.close()  # releases the flock
            self._lock = None
        return False

    def _swap(self):
        """The build folder becomes the directory; the old one's other files move along, then it is removed."""
        for name in os.listdir(self.path):
            kept = os.path.join(self._build, name)
            if not os.path.lexists(kept):
                os.replace(os.path.join(self.path, name), kept)
        os.chmod(self._build, stat.S_IMODE(os.stat(self.path).st_mode))
        old = tempfile.mkdtemp(prefix=".mimopi-old-", dir=os.path.dirname(os.path.abspath(self.path)))
        os.replace(self.path, os.path.join(old, "report"))
        os.replace(self._build, self.path)
        shutil.rmtree(old, ignore_errors=True)

    def file(self, name):
        """The path of ``name`` in the set being built, recorded as written (for writers that take a path)."""
        self.files.append(name)
        return os.path.join(self._build if self._build is not None else self.path, name)

    def json(self, name, obj):
        atomic_write_json(self.file(name), obj)

    def text(self, name, text):
        atomic_write_text(self.file(name), text)

    def figure(self, name, fig):
        """Save ``fig`` as ``name`` (format from the extension) and close it."""
        atomic_savefig(fig, self.file(name), dpi=FIGURE_DPI)
        pyplot().close(fig)
