"""Chunks of work on an existing engine: in process, a process pool, a concurrent.futures executor or Dask.

:class:`Workers` sends the work's data (``payload``) to the workers once, then only the chunks. With
``executor="process"`` the pool's workers are forked with the payload already in memory, so plants built
from closures work and nothing large is pickled; another executor receives the payload pickled (with
cloudpickle where it is installed, which handles closures). The pool's workers run their BLAS on one thread each
(:func:`one_blas_thread`): a pool already puts one process on each core.
"""

from __future__ import annotations

import os
import pickle

from .exceptions import InputError, InputTypeError


def check_executor(executor):
    """``executor`` if it is None, "process", "in-process" or has ``submit``; else a one-line error."""
    if isinstance(executor, str) and executor not in ("process", "in-process"):
        raise InputError(f"executor: must be None, 'process' or an executor object; got {executor!r}")
    if executor is not None and not isinstance(executor, str) and not hasattr(executor, "submit"):
        raise InputTypeError(
            "executor: expected None, 'process', a concurrent.futures.Executor or a dask.distributed.Client, "
            f"got {type(executor).__name__}"
        )
    return executor


def n_workers(executor, max_workers=None):
    """How many chunks ``executor`` runs at once (1 in process)."""
    if executor is None or executor == "in-process":
        return 1
    if executor == "process":
        return max_workers or os.cpu_count() or 1
    nthreads = getattr(executor, "nthreads", None)  # dask.distributed.Client
    if callable(nthreads):
        try:
            return max(1, sum(nthreads().values()))
        except Exception:  # a client that cannot answer yet: one chunk per call is still correct
            return 1
    return getattr(executor, "_max_workers", 1) or 1


def executor_name(executor):
    """What a result records as its executor."""
    if executor is None or executor == "in-process":
        return "in-process"
    if executor == "process":
        return "process"
    return type(executor).__name__


class Portable:
    """A payload that pickles with cloudpickle when it is installed (closures included), else with pickle."""

    def __init__(self, obj):
        self.obj = obj

    def __reduce__(self):
        try:
            import cloudpickle
        except ImportError:  # pragma: no cover - dask brings cloudpickle
            return (Portable, (self.obj,))
        return (_loads, (cloudpickle.dumps(self.obj),))


def _loads(data):
    return Portable(pickle.loads(data))


_INSTALLED = {}

#: Thread-count variables of the BLAS and OpenMP libraries (read when a library is loaded).
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


def one_blas_thread():
    """Run this process's BLAS on one thread.

    A pool worker calls it: with one worker per core, a multithreaded BLAS puts two or more busy threads on
    each core (OpenBLAS's helper threads spin while they wait), so every worker runs slower. The BLAS of a
    forked worker is already loaded: it is set through threadpoolctl when installed, else through OpenBLAS's
    own ``set_num_threads`` (found in the loaded libraries); the environment variables cover libraries
    loaded later and spawned children.
    """
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        openblas_threads(set_to=1)
        return
    threadpool_limits(1)  # pragma: no cover - threadpoolctl is optional


#: OpenBLAS's thread functions under the names its builds export (scipy-openblas's 64-bit build first).
_OPENBLAS_NAMES = ("scipy_openblas_{}_num_threads64_", "scipy_openblas_{}_num_threads", "openblas_{}_num_threads64_",
                   "openblas_{}_num_threads")  # fmt: skip


def openblas_threads(set_to=None):
    """The thread count of every OpenBLAS library this process has loaded (after setting it to ``set_to``).

    Linux only (the loaded libraries are read from ``/proc/self/maps``); elsewhere an empty list.
    """
    import ctypes

    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line.lower() and ".so" in line}
    except OSError:  # pragma: no cover - not Linux: the environment variables are all there is
        return []
    counts = []
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:  # pragma: no cover
            continue
        names = [n for n in _OPENBLAS_NAMES if hasattr(lib, n.format("get"))][:1]
        for name in names:
            if set_to is not None:
                getattr(lib, name.format("set"))(int(set_to))
            counts.append(int(getattr(lib, name.format("get"))()))
    return counts


def _install(key, payload):
    one_blas_thread()
    _INSTALLED[key] = payload.obj if isinstance(payload, Portable) else payload


def _call_installed(fn, key, chunk):
    return fn(_INSTALLED[key], chunk)


def _call(fn, payload, chunk):
    return fn(payload.obj if isinstance(payload, Portable) else payload, chunk)


class Workers:
    """Where chunks of one piece of work run: in process, or on an executor that has received ``payload`` once.

    Use as a context manager (a pool it started is shut down on exit); :meth:`map` yields
    ``fn(payload, chunk)`` for each chunk, in order. ``fn`` must be a module-level function.
    """

    def __init__(self, payload, executor=None, max_workers=None):
        self.payload, self.executor, self.max_workers = payload, check_executor(executor), max_workers
        self.n = n_workers(self.executor, max_workers)
        self._pool = self._data = None
        self._key = id(self)

    @property
    def in_process(self):
        return self.executor is None or self.executor == "in-process"

    def __enter__(self):
        if self.executor == "process":
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            fork = "fork" in mp.get_all_start_methods()
            # forked workers inherit the payload (nothing pickled); spawned ones unpickle it once
            self._pool = ProcessPoolExecutor(
                max_workers=self.max_workers,
                mp_context=mp.get_context("fork") if fork else None,
                initializer=_install,
                initargs=(self._key, self.payload if fork else Portable(self.payload)),
            )
        elif not self.in_process:
            self._data = Portable(self.payload)
            if hasattr(self.executor, "scatter") and hasattr(self.executor, "gather"):  # dask: ship it once
                self._data = self.executor.scatter(self._data, broadcast=True)
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def map(self, fn, chunks):
        """``fn(payload, chunk)`` for every chunk, in order (computed in parallel on an executor)."""
        if self.in_process:
            for c in chunks:
                yield fn(self.payload, c)
            return
        if self._pool is not None:
            futures = [self._pool.submit(_call_installed, fn, self._key, c) for c in chunks]
        else:
            futures = [self.executor.submit(_call, fn, self._data, c) for c in chunks]
        try:
            for f in futures:
                yield _result(f)
        finally:
            for f in futures:
                f.cancel()

    def map_largest_first(self, fn, chunks, costs):
        """:meth:`map` with the chunks sent the costliest first (a free worker takes the next: the workers finish
        together), the results in the chunks' order."""
        first = sorted(range(len(chunks)), key=lambda k: -costs[k])
        done = dict(zip(first, self.map(fn, [chunks[k] for k in first])))
        return [done[k] for k in range(len(chunks))]


def _result(future):
    try:
        return future.result()
    except (pickle.PicklingError, AttributeError, TypeError) as exc:
        if "pickle" not in str(exc).lower():
            raise
        raise InputError(
            f"executor: the work cannot be sent to its workers ({str(exc).splitlines()[0]}); use "
            "executor='process', a dask Client, or install cloudpickle"
        ) from None


def map_chunks(fn, payload, chunks, executor=None, max_workers=None):
    """Yield ``fn(payload, chunk)`` for every chunk, in order, on ``executor`` (see :class:`Workers`)."""
    with Workers(payload, executor, max_workers) as workers:
        yield from workers.map(fn, chunks)
