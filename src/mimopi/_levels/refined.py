"""A sound level on the partition a greedy search picks: cells doubled along the axes that lower gamma most."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .._gains import as_gains
from .._progress import progress_bar
from .._validation import as_bool, as_positive_float, as_positive_int
from ..exceptions import InputError, InputTypeError
from ._base import CertificateLevel
from ._sound import _SoundLevel

#: Default cap on the polytope's vertices of a partition the search tries (16 cells of 2^10 corners).
DEFAULT_REFINED_VERTICES = 2**14


class RefinedPartition(CertificateLevel):
    """A sound level certified on the per-axis partition that a greedy search finds best.

    Starting from the level's own partition, each step certifies the partitions with the cells of one
    axis doubled (one per axis the Jacobians depend on and the bounding grid can still split) and keeps
    the one with the smallest gamma. Doubling refines: every new cell lies in a cell of the last
    partition, so with the parameterised polytope (the same basis and sub-box grid for every partition,
    one storage over all cells) gamma cannot grow, and where one axis carries the nonlinearity, splitting
    it alone costs a fraction of a uniform partition's vertices. The search stops when no axis lowers
    gamma by ``min_gain`` (relative), when a partition would exceed ``max_vertices`` vertices or
    ``max_seconds`` have passed. While nothing certifies, a step doubles every axis at once.

    Every candidate is a complete certificate of ``level`` and sound on its own; the result is the
    best of them, unchanged but for its reason (which names the partition chosen) and
    ``details["refinement"]`` (every partition tried, with gamma, vertices and seconds, and why the
    search stopped).

    Parameters
    ----------
    level : LyapunovLevel, LMILevel or LMIPDLevel, optional
        The sound level to refine (default ``LMILevel()``); its partition is the start.
    max_vertices : int
        Partitions whose polytope would have more vertices are not tried.
    min_gain : float
        Smallest relative decrease of gamma that makes a step worth its vertices.
    max_seconds : float, optional
        No new step starts after this many seconds.
    progress : bool or None
        A line per candidate on stderr (None: when stderr is a terminal; when it is not, a line
        every few seconds).

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> tank = mp.examples.quadruple_tank()
    >>> c = mp.certify(tank, None, None, level=mp.RefinedPartition(mp.LMILevel(), progress=False))
    >>> c.feasible, c.details["refinement"]["partition"]
    (True, [1, 1, 1, 1])
    """

    name = "refined"
    convention = "theorem"
    compared = False  # a search over partitions of another level: several of its certificates

    def __init__(
        self, level=None, max_vertices=DEFAULT_REFINED_VERTICES, min_gain=0.01, max_seconds=None, progress=None
    ):
        from .lmi import LMILevel

        level = LMILevel() if level is None else level
        if not isinstance(level, _SoundLevel):
            raise InputTypeError(
                f"level: expected a sound level (LyapunovLevel, LMILevel, LMIPDLevel), got {type(level).__name__}"
            )
        self.level = level
        self.max_vertices = as_positive_int(max_vertices, "max_vertices")
        self.min_gain = as_positive_float(min_gain, "min_gain", strict=False)
        if self.min_gain >= 1:
            raise InputError(f"min_gain: a relative decrease of gamma, below 1; got {self.min_gain}")
        self.max_seconds = None if max_seconds is None else as_positive_float(max_seconds, "max_seconds")
        self.progress = None if progress is None else as_bool(progress, "progress")

    @property
    def bounds(self):
        """The inner level's range method (what a plant-scope closure bounds its Jacobians with)."""
        return self.level.bounds

    def __repr__(self):
        return f"RefinedPartition({self.level!r}, max_vertices={self.max_vertices}, min_gain={self.min_gain})"

    def certify(self, plant, K, region):
        gains = as_gains(K, plant)
        t0 = time.perf_counter()
        jb = self.level._bounds(plant, region)
        counts = tuple(int(c) for c in jb.details["partition"])
        room = [max(1, int(s) - 1) for s in jb.details["grid_shape"]]  # cells lie between the grid's samples
        varies = _varying_axes(jb)
        tried = []
        with progress_bar(None, "refine partition", self.progress, piped_interval=5.0) as bar:

            def attempt(partition):
                t = time.perf_counter()
                cert = self.level.with_partition(partition).certify(plant, gains, region)
                tried.append(_row(partition, cert, time.perf_counter() - t))
                bar.update()
                bar.set_postfix_str(f"{list(partition)}: {_gamma_text(cert)}")
                return cert

            best = attempt(counts)
            while True:
                steps = _steps(counts, room, varies, feasible=best.feasible)
                # Doubling the cells along k axes at most multiplies the corners by 2^k.
                growth = max((int(np.prod(np.divide(p, counts))) for p in steps), default=0)
                if not steps:
                    stopped = "no axis the Jacobians depend on can be split further on the bounding grid"
                elif best.details["polytope"]["n_vertices"] * growth > self.max_vertices:
                    stopped = f"the next partition could have more than max_vertices={self.max_vertices} vertices"
                elif self.max_seconds is not None and time.perf_counter() - t0 > self.max_seconds:
                    stopped = f"max_seconds={self.max_seconds:g} passed"
                else:
                    p, cert = min(((p, attempt(p)) for p in steps), key=lambda x: _gamma_or_inf(x[1]))
                    if best.feasible and _gamma_or_inf(cert) > best.gamma * (1.0 - self.min_gain):
                        best_gain = f"best {1.0 - cert.gamma / best.gamma:+.2%}" if cert.feasible else "none certifies"
                        stopped = f"no axis lowers gamma by min_gain={self.min_gain:g} ({best_gain})"
                    else:
                        counts, best = p, cert
                        continue
                break
        return _with_refinement(best, counts, tried, stopped, time.perf_counter() - t0)


def _varying_axes(jb):
    """Which axes of the (e, u) box the Jacobian entries depend on (splitting the others changes nothing)."""
    shape = tuple(int(s) for s in jb.details["grid_shape"])
    V = jb.samples["values"].reshape(shape + (-1,))
    return [shape[j] > 1 and float(np.ptp(V, axis=j).max()) > 0 for j in range(len(shape))]


def _steps(counts, room, varies, feasible):
    """The partitions of the next step: one axis doubled each, or (while nothing certifies) every axis at once."""
    single = []
    for j, (c, r, v) in enumerate(zip(counts, room, varies)):
        if v and 2 * c <= r:
            single.append(counts[:j] + (2 * c,) + counts[j + 1 :])
    if feasible or not single:
        return single
    return [tuple(2 * c if v and 2 * c <= r else c for c, r, v in zip(counts, room, varies))]


def _row(partition, cert, seconds):
    return {
        "partition": list(partition),
        "feasible": bool(cert.feasible),
        "gamma": float(cert.gamma) if cert.feasible else None,
        "n_vertices": int(cert.details["polytope"]["n_vertices"]),
        "seconds": float(seconds),
    }


def _gamma_or_inf(cert):
    return cert.gamma if cert.feasible else np.inf


def _gamma_text(cert):
    return f"gamma {cert.gamma:.6g}" if cert.feasible else "not certified"


def _with_refinement(cert, counts, tried, stopped, seconds):
    first = tried[0]
    start = f"gamma {first['gamma']:.6g}" if first["feasible"] else "not certified"
    note = (
        f"; on the partition {list(counts)} (cells per axis), chosen by refinement among {len(tried)} partitions "
        f"(the starting partition {first['partition']}: {start}; stopped: {stopped})"
    )
    details = {
        **cert.details,
        "refinement": {
            "partition": list(counts),
            "tried": tried,
            "stopped": stopped,
            "seconds": float(seconds),
        },
    }
    return dataclasses.replace(cert, reason=cert.reason + note, details=details)


__all__ = ["DEFAULT_REFINED_VERTICES", "RefinedPartition"]
