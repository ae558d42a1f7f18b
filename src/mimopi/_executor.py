"""Chunks of work on an existing engine: in process, a process pool, a concurrent.futures executor or Dask.

Workers receive the work's data once (``payload``) and then only their chunk. With ``executor="process"``
the pool's workers are forked with the payload already in memory, so plants built from closures work;
another executor pickles the payload (with cloudpickle where it is installed, which handles closures).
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


def _install(payload):
    _INSTALLED["payload"] = payload.obj if isinstance(payload, Portable) else payload


def _call_installed(fn, chunk):
    return fn(_INSTALLED["payload"], chunk)


def _call(fn, payload, chunk):
    return fn(payload.obj if isinstance(payload, Portable) else payload, chunk)


def _process_pool(payload, max_workers):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    fork = "fork" in mp.get_all_start_methods()
    context = mp.get_context("fork") if fork else None
    # forked workers inherit the payload (nothing pickled); spawned ones unpickle it once
    return ProcessPoolExecutor(
        max_workers=max_workers, mp_context=context, initializer=_install, initargs=(payload if fork else Portable(payload),)
    )


def map_chunks(fn, payload, chunks, executor=None, max_workers=None):
    """Yield ``fn(payload, chunk)`` for every chunk, in order, on ``executor``.

    ``fn`` must be a module-level function (workers import it); ``payload`` is sent once per worker
    (``"process"``, Dask) or with each chunk (another executor).
    """
    if executor is None or executor == "in-process":
        for c in chunks:
            yield fn(payload, c)
        return
    own = None
    if executor == "process":
        own = executor = _process_pool(payload, max_workers)
    futures = []
    try:
        if own is not None:
            futures = [executor.submit(_call_installed, fn, c) for c in chunks]
        else:
            data = Portable(payload)
            if hasattr(executor, "scatter") and hasattr(executor, "gather"):  # dask: ship the data once
                data = executor.scatter(data, broadcast=True)
            futures = [executor.submit(_call, fn, data, c) for c in chunks]
        for f in futures:
            try:
                out = f.result()
            except (pickle.PicklingError, AttributeError, TypeError) as exc:
                if "pickle" not in str(exc).lower():
                    raise
                raise InputError(
                    f"executor: the work cannot be sent to its workers ({str(exc).splitlines()[0]}); use "
                    "executor='process', a dask Client, or install cloudpickle"
                ) from None
            yield out
    finally:
        for f in futures:
            f.cancel()
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)
