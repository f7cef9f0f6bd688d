"""Every process fleetsim starts besides its own, on :mod:`concurrent.futures`.

A run keeps both cores busy with two kinds of work that hold the GIL (so a thread cannot overlap
them) and are independent of the stepping: the hyperbola fits of its groups and its figures.
Each gets a :class:`Workers`, a :class:`~concurrent.futures.ProcessPoolExecutor` of one process
forked from this one:

* **fits** (:func:`fleetsim.analysis.report.start_fits`): forked as the run starts, after the
  imports, so the worker has SciPy, Numba and the compiled kernels already;
* **figures** (:func:`figure_workers`): forked by the ``fleetsim`` command before its own heavy
  imports, so that matplotlib loads in the worker while this process imports and steps.

Forked, never spawned: a spawned worker imports the caller's ``__main__`` again (a user's script
without a ``__main__`` guard would run twice). A fork copies only the thread that forks, so it
is safe where no other thread may hold a lock the child would need: :func:`may_fork` allows it
on Linux when every other live thread is one this module started (an executor's manager
thread, which the child never uses). Elsewhere the work is done here (:class:`Inline`).

Each worker ignores Ctrl-C (the terminal sends it to the whole process group; the run decides),
leaves when this process goes away, even by SIGKILL (it watches its parent), and is killed with
the run when the run is abandoned (:meth:`Workers.kill`). What a worker has not started when
its result is needed, this process computes itself (:meth:`Workers.results`): the run never
waits idle on a queue, and loses time, never a result, if a worker dies.
"""

from __future__ import annotations

import concurrent.futures as cf
import gc
import importlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable

#: Threads this module started (its executors' manager threads): a fork may leave them behind.
_OURS: set[threading.Thread] = set()


def may_fork() -> bool:
    """A fork of this process may serve as a worker: on Linux (macOS' system libraries are not
    safe to use in a forked child), with no thread alive but the calling one and the threads
    this module started."""
    others = set(threading.enumerate()) - {threading.current_thread()} - _OURS
    return sys.platform == "linux" and hasattr(os, "fork") and not others


#: A worker died or was stopped before answering (re-exported for the callers' except clauses).
BrokenExecutor = cf.BrokenExecutor


def call(module: str, name: str, /, *args, **kwargs):
    """``module.name(*args, **kwargs)``: work named by its module, so that submitting it loads
    nothing here (the figures' code imports matplotlib only in its worker)."""
    return getattr(importlib.import_module(module), name)(*args, **kwargs)


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)


class Inline:
    """Work done here, when submitted: the :class:`Workers` interface without a process."""

    def submit(self, fn: Callable, /, *args, **kwargs) -> cf.Future:
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:  # noqa: BLE001 - raised where the result is read
            future.set_exception(exc)
        return future

    def results(self, futures: dict[str, cf.Future]) -> dict:
        """Each named future's result."""
        return {name: future.result() for name, future in futures.items()}

    def close(self) -> None:
        """Nothing to wait for."""

    kill = close


def _watch_parent(parent: int) -> None:
    """Leave at once when the parent is gone (reparented): a SIGKILLed run leaves no worker."""
    while os.getppid() == parent:
        time.sleep(0.2)
    os._exit(0)


def _worker_start(parent: int, environ: dict, module: str | None, warm_up: str | None) -> None:
    """A worker's initializer: its environment, Ctrl-C ignored, the parent watched, ``module``
    imported and its ``warm_up`` called, and what that made kept out of the collector's way."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.environ.update(environ)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="fleetsim-parent-watch").start()
    if module is not None:
        loaded = importlib.import_module(module)
        if warm_up is not None:
            getattr(loaded, warm_up)()
    gc.freeze()


class Workers:
    """A :class:`~concurrent.futures.ProcessPoolExecutor` of forked workers, started now.

    Parameters
    ----------
    n : int
        Worker processes.
    module, warm_up : str, optional
        A module each worker imports as it starts, and a function of it to call (to compile or
        load what the work needs before the first request).
    environ : dict, optional
        Environment variables set in each worker before it imports ``module``.
    """

    def __init__(self, n: int = 1, module: str | None = None, warm_up: str | None = None,
                 environ: dict | None = None):
        before_threads = set(threading.enumerate())
        before_children = set(multiprocessing.active_children())
        self.executor = cf.ProcessPoolExecutor(
            n, mp_context=multiprocessing.get_context("fork"), initializer=_worker_start,
            initargs=(os.getpid(), dict(environ or {}), module, warm_up))
        # The first submission forks every worker (a fork pool starts them all at once),
        # before its manager thread starts; the workers import while this process goes on.
        self.executor.submit(int)
        self.processes = set(multiprocessing.active_children()) - before_children
        _OURS.update(set(threading.enumerate()) - before_threads)

    def submit(self, fn: Callable, /, *args, **kwargs) -> cf.Future:
        """``fn(*args, **kwargs)`` on a worker (``fn`` must be importable by name)."""
        try:
            return self.executor.submit(fn, *args, **kwargs)
        except (cf.BrokenExecutor, RuntimeError):  # a worker died, or shut down: do it here
            return Inline().submit(fn, *args, **kwargs)

    def results(self, futures: dict[str, cf.Future], fn: Callable | None = None,
                arguments: dict[str, tuple] | None = None) -> dict:
        """Each named future's result. With ``fn`` and each future's ``arguments`` (args,
        kwargs), one no worker has started is cancelled and computed here, as is one whose
        worker died."""
        out = {}
        for name, future in futures.items():
            if fn is not None and future.cancel():
                args, kwargs = arguments[name]
                out[name] = fn(*args, **kwargs)
                continue
            try:
                out[name] = future.result()
            except cf.BrokenExecutor:
                if fn is None:
                    raise
                args, kwargs = arguments[name]
                out[name] = fn(*args, **kwargs)
        return out

    def close(self) -> None:
        """Every result is in: let the workers exit, and wait for them."""
        self.executor.shutdown(wait=True)

    def kill(self) -> None:
        """The run is being abandoned: stop the workers at once, their work unanswered (none
        may write into a folder the run is about to remove)."""
        for process in self.processes:
            if process.is_alive():
                process.kill()
        # The executor's manager thread reaps the killed workers too: waiting for it (not only
        # for each process) leaves no second waitpid in flight, whose ECHILD would leave a dead
        # worker reported alive.
        self.executor.shutdown(wait=True, cancel_futures=True)
        for process in self.processes:
            process.join()


def fit_workers(n_fits: int, least: int) -> Inline | Workers:
    """Where ``n_fits`` fits are computed: a forked worker where there are at least ``least``
    of them, a second core and a fork is safe (:func:`may_fork`), else here (a worker costs
    about half a second of the other core to start, more than a few fits take)."""
    if n_fits >= least and _cores() > 1 and may_fork():
        try:
            return Workers(1)
        except OSError:  # no process to be had: every fit here, as a small run does
            pass
    return Inline()


def figure_workers() -> Workers:
    """The figures' worker: forked now, it imports matplotlib (its file backend) and the
    plotting code while this process goes on (:func:`fleetsim.plot.warm_up`)."""
    return Workers(1, "fleetsim.plot", "warm_up", {"MPLBACKEND": "Agg"})
