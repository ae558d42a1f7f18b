"""A progress bar on stderr: tqdm when it is installed, else a minimal built-in one.

tqdm is optional (not a dependency): the built-in bar prints one carriage-
returned line, at most a few times per second, and a final newline.
"""

from __future__ import annotations

import sys
import time


def _auto_enabled():
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


class _NullBar:
    def update(self, n=1):
        pass

    def set_postfix_str(self, text):
        pass

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class _SimpleBar(_NullBar):
    """``desc: 12/40 (30%) 1.2 s  best 3.71``, rewritten in place on stderr."""

    def __init__(self, total, desc, stream=None, min_interval=0.2):
        self.total = total
        self.desc = desc
        self.n = 0
        self.postfix = ""
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = time.perf_counter()
        self.last = -1.0
        self.min_interval = min_interval
        self.closed = False

    def _draw(self, force=False):
        now = time.perf_counter()
        if not force and now - self.last < self.min_interval:
            return
        self.last = now
        if self.total:
            pct = 100.0 * self.n / self.total
            count = f"{self.n}/{self.total} ({pct:3.0f}%)"
        else:
            count = f"{self.n}"
        tail = f"  {self.postfix}" if self.postfix else ""
        try:
            self.stream.write(f"\r{self.desc}: {count} {now - self.t0:.1f} s{tail}\x1b[K")
            self.stream.flush()
        except (OSError, ValueError):
            pass

    def update(self, n=1):
        self.n += n
        self._draw()

    def set_postfix_str(self, text):
        self.postfix = text
        self._draw()

    def close(self):
        if self.closed:
            return
        self.closed = True
        self._draw(force=True)
        try:
            self.stream.write("\n")
            self.stream.flush()
        except (OSError, ValueError):
            pass


class _LineBar(_SimpleBar):
    """For a stderr that is not a terminal (a pipe, a log file): a whole line at most every ``interval`` seconds."""

    def __init__(self, total, desc, interval, stream=None):
        super().__init__(total, desc, stream, min_interval=interval)
        self.last = self.t0  # the first line after one interval, not at once

    def _draw(self, force=False):
        now = time.perf_counter()
        if not force and now - self.last < self.min_interval:
            return
        self.last = now
        count = f"{self.n}/{self.total}" if self.total else f"{self.n}"
        tail = f"  {self.postfix}" if self.postfix else ""
        try:
            self.stream.write(f"{self.desc}: {count} {now - self.t0:.1f} s{tail}\n")
            self.stream.flush()
        except (OSError, ValueError):
            pass

    def close(self):
        if not self.closed:
            self.closed = True
            self._draw(force=True)


def progress_bar(total=None, desc="", enable=None, piped_interval=None):
    """A progress bar on stderr.

    Parameters
    ----------
    total : int, optional
        Number of steps (None: unknown).
    desc : str
    enable : bool or None
        None shows the bar only when stderr is a terminal.
    piped_interval : float, optional
        When stderr is not a terminal and ``enable`` is not False: one line
        every ``piped_interval`` seconds (and one at the end) instead.
    """
    tty = _auto_enabled()
    if piped_interval is not None and enable is not False and not tty:
        return _LineBar(total, desc, piped_interval)
    if enable is None:
        enable = tty
    if not enable:
        return _NullBar()
    try:
        from tqdm import tqdm
    except ImportError:
        return _SimpleBar(total, desc)
    return tqdm(total=total, desc=desc, file=sys.stderr, leave=True, dynamic_ncols=True)
