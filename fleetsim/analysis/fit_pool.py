"""The fits of a run's groups on the other core (issue 22: the analysis as fast as the run).

A MOVES fleet has dozens of groups (41 model years of cars), each with four fits, which were
most of the analysis' time; the rest of a group's analysis (its curves, soak paths, aggregate
rows) runs here. :func:`fit_pool` hands the fits to one child process while this one goes on
with the next group, and a fit's :class:`~concurrent.futures.Future` is waited for only where
its value is needed; what the child has not started by then, this process fits itself. The
child runs :func:`fleetsim.analysis.fit.fit_hyperbola` on the same inputs, so its results are
the same bytes as fitting here (a test).

The child is a fork of this process where that is safe (:func:`may_fork`: Linux, and no
thread but this one, as at the start of a run, before the chunk builders and the Parquet writer
start theirs, whose locks a fork would copy mid-hold): it has SciPy, Numba and the compiled fit
kernels already, which a fresh interpreter spends about 1.2 CPU-seconds importing. Elsewhere it
is a fresh interpreter (``python -m fleetsim.analysis.fit_pool``), as the figure process is; never
:mod:`multiprocessing`, whose children import the caller's ``__main__`` again (a user's script
without a ``__main__`` guard would run twice). The protocol is pickles on two pipes (the fresh
child's standard input and output), one request (a fit's arguments) and one answer (``("ok",
FitResult)`` or ``("error", exception)``) at a time. The child ignores Ctrl-C (the terminal
sends it to the whole process group; the run decides) and exits when its input closes.

Small runs fit here (:class:`InlineFits`): the child costs about half a second of the other
core to start, more than a few fits take.
"""

from __future__ import annotations

import collections
import gc
import os
import pickle
import signal
import subprocess
import sys
import threading
import warnings
from concurrent.futures import Future

import numpy as np

from fleetsim.analysis import fit_kernels
from fleetsim.analysis.fit import fit_hyperbola
from fleetsim.process import child_environment

#: Runs with at least this many fits send them to a child process.
POOL_MIN_FITS = 16


class InlineFits:
    """Fits computed here, when submitted."""

    def submit(self, **arguments) -> Future:
        future: Future = Future()
        future.set_result(fit_hyperbola(**arguments))
        return future

    def results(self, futures: dict[str, Future]) -> dict:
        return {name: future.result() for name, future in futures.items()}

    def close(self) -> None:
        pass

    kill = close


class FitPool:
    """Fits computed by one child process and, where this process waits for a fit, here.

    Fits wait in :attr:`queued` until the child has fewer than :data:`IN_FLIGHT` unanswered;
    when the run needs a fit still queued it computes it itself, and while it waits for one
    the child is computing it takes the last queued (the furthest from the child's turn), so
    neither core idles while fits are left. Should the child die, its unanswered fits go back
    to the queue and are all computed here: the run loses time, never a fit."""

    #: Requests the child holds at once: the one it fits and the next, already in its pipe.
    IN_FLIGHT = 2

    def __init__(self, fork: bool | None = None):
        """``fork``: the child a fork of this process (default: where :func:`may_fork`), else a
        fresh interpreter."""
        if fork is None:
            fork = may_fork()
        self.proc = ForkedChild() if fork else subprocess.Popen(
            [sys.executable, "-m", "fleetsim.analysis.fit_pool"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=child_environment())
        self.changed = threading.Condition()
        self.queued: collections.deque[tuple[Future, dict]] = collections.deque()
        self.sent: collections.deque[tuple[Future, dict]] = collections.deque()
        self.closing = self.dead = False
        # One thread writes the requests and one reads the answers, so that the run never
        # waits on a full pipe.
        self.threads = [threading.Thread(target=work, name=f"fleetsim-fits-{work.__name__}",
                                         daemon=True) for work in (self._write, self._read)]
        for thread in self.threads:
            thread.start()

    def submit(self, **arguments) -> Future:
        future: Future = Future()
        with self.changed:
            self.queued.append((future, arguments))
            self.changed.notify_all()
        return future

    def results(self, futures: dict[str, Future]) -> dict:
        """Each named fit's result: computed here where the child has not been sent it."""
        for future in futures.values():
            while not future.done():
                with self.changed:
                    # Not queued and not done: the child has it; wait for its answer, or for
                    # a queued fit to take meanwhile (the child's own, should it die).
                    self.changed.wait_for(lambda f=future: f.done() or self.queued)
                    mine = next((q for q in self.queued if q[0] is future), None) or (
                        self.queued[-1] if self.queued else None)
                    if mine is not None:
                        self.queued.remove(mine)
                if mine is not None:
                    _fit_into(*mine)
        return {name: future.result() for name, future in futures.items()}

    def _write(self) -> None:
        """Send the queued fits as the child takes them; close its input once closing."""
        try:
            while True:
                with self.changed:
                    self.changed.wait_for(lambda: self.closing or self.dead or (
                        self.queued and len(self.sent) < self.IN_FLIGHT))
                    if self.closing or self.dead:
                        break
                    request = self.queued.popleft()
                    self.sent.append(request)
                pickle.dump(request[1], self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                self.proc.stdin.flush()
        except OSError:  # the child died: the reader gives its fits back
            pass
        try:
            self.proc.stdin.close()
        except OSError:
            pass

    def _read(self) -> None:
        """Answer each sent fit in turn. When the child's output ends before the run closes
        the pool, its unanswered fits go back to the front of the queue, for the run."""
        try:
            while True:
                status, value = pickle.load(self.proc.stdout)
                with self.changed:
                    future, _ = self.sent.popleft()
                    if status == "ok":
                        future.set_result(value)
                    else:
                        future.set_exception(value)
                    self.changed.notify_all()
        except (EOFError, OSError, pickle.UnpicklingError):
            pass
        with self.changed:
            self.dead = True
            self.queued.extendleft(reversed(self.sent))
            self.sent.clear()
            left = [] if not self.closing else [f for f, _ in self.queued]
            if self.closing:  # killed: nobody will read these
                self.queued.clear()
            self.changed.notify_all()
        for future in left:
            future.set_exception(RuntimeError("the fit process was stopped before answering"))

    def close(self) -> None:
        """Every fit answered: let the child exit, and wait for it."""
        with self.changed:
            self.closing = True
            self.changed.notify_all()
        self.proc.wait()
        for thread in self.threads:
            thread.join()
        self.proc.stdout.close()

    def kill(self) -> None:
        """The run is being abandoned: stop the child at once, its fits unanswered."""
        with self.changed:
            self.closing = True
            self.changed.notify_all()
        if self.proc.poll() is None:
            self.proc.kill()
        self.close()


def may_fork() -> bool:
    """A fork of this process may serve the fits: on Linux (macOS' system libraries are not
    safe to use in a forked child) and with no thread but the calling one, so no lock of
    Python's or of fleetsim's is held mid-way by a thread the fork leaves behind. (The native
    threads of jemalloc and Arrow's pools, which pyarrow starts, idle on locks their libraries
    re-initialise in a forked child; the child uses neither.)"""
    return sys.platform == "linux" and hasattr(os, "fork") and threading.active_count() == 1


class ForkedChild:
    """The fit child as a fork of this process, with the few of :class:`subprocess.Popen`'s
    attributes the pool uses (``stdin``, ``stdout``, ``pid``, ``returncode``, ``poll``,
    ``wait``, ``kill``).

    The fork warms the fit kernels here first, so that the child finds them compiled. The child
    keeps only its two pipes and /dev/null for its standard streams (no other file of the run:
    the figure process's input would not close while the child held it), takes nothing the
    run made for the collector's (:func:`gc.freeze`: a finaliser of the run's garbage, a
    temporary folder's, must not run here too), and leaves by :func:`os._exit`, which runs no
    ``atexit`` handler and flushes none of the run's buffers."""

    def __init__(self):
        warm_up()
        requests_r, requests_w = os.pipe()
        answers_r, answers_w = os.pipe()
        try:
            with warnings.catch_warnings():
                # Python 3.12+ warns of any fork with native threads; this one has only those
                # of jemalloc and Arrow (may_fork), which re-initialise in the child.
                warnings.filterwarnings("ignore", "This process .* is multi-threaded",
                                        DeprecationWarning)
                pid = os.fork()
        except OSError:
            for fd in (requests_r, requests_w, answers_r, answers_w):
                os.close(fd)
            raise
        if pid == 0:  # the child: never returns
            status = 1
            try:
                gc.freeze()
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
                null = os.open(os.devnull, os.O_RDWR)
                for fd in (0, 1, 2):
                    os.dup2(null, fd)
                keep = sorted((requests_r, answers_w))
                os.closerange(3, keep[0])
                os.closerange(keep[0] + 1, keep[1])
                os.closerange(keep[1] + 1, os.sysconf("SC_OPEN_MAX"))
                status = serve(os.fdopen(requests_r, "rb"), os.fdopen(answers_w, "wb"))
            finally:
                os._exit(status)
        os.close(requests_r)
        os.close(answers_w)
        self.pid, self.returncode = pid, None
        self.stdin, self.stdout = os.fdopen(requests_w, "wb"), os.fdopen(answers_r, "rb")

    def poll(self) -> int | None:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self) -> int:
        if self.returncode is None:
            self.returncode = os.waitstatus_to_exitcode(os.waitpid(self.pid, 0)[1])
        return self.returncode

    def kill(self) -> None:
        if self.returncode is None:
            os.kill(self.pid, signal.SIGKILL)


def _fit_into(future: Future, arguments: dict) -> None:
    try:
        future.set_result(fit_hyperbola(**arguments))
    except Exception as exc:  # noqa: BLE001 - raised where the fit's result is read
        future.set_exception(exc)


def fit_pool(n_fits: int) -> InlineFits | FitPool:
    """Where ``n_fits`` fits are computed: a child process where there are enough of them and
    a second core to run it, else here."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    if n_fits >= POOL_MIN_FITS and (cores or 1) > 1:
        try:
            return FitPool()
        except OSError:  # no child process to be had: every fit here, as a small run does
            pass
    return InlineFits()


def warm_up() -> None:
    """Start Numba and load compiled kernels before the first request: a third of a second,
    spent as the run starts (:func:`fleetsim.analysis.report.start_fits`), not when it waits
    for a fit; by a fresh child while the run steps its fleet, or here before a fork, which
    then finds them loaded (this process fits too, where the child has not started a fit)."""
    fit_kernels.coefficients(np.zeros(5), 0.0, False)
    fit_kernels.lowest_root_argument(1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0)


def serve(requests, answers) -> int:
    """The child's side: answer each request on ``requests`` until it closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    warm_up()
    while True:
        try:
            arguments = pickle.load(requests)
        except EOFError:
            return 0
        try:
            answer = ("ok", fit_hyperbola(**arguments))
        except Exception as exc:  # noqa: BLE001 - raised in the run, where the fit was asked
            answer = ("error", exc)
        try:
            pickle.dump(answer, answers, protocol=pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, TypeError, AttributeError):
            pickle.dump(("error", RuntimeError(f"{type(answer[1]).__name__}: {answer[1]}")),
                        answers, protocol=pickle.HIGHEST_PROTOCOL)
        answers.flush()


if __name__ == "__main__":
    requests, answers = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing printed while fitting may corrupt the answers
    status = serve(requests, answers)
    # Leave without the interpreter's teardown (as the figure process does): its last garbage
    # collections walk what SciPy and Numba made, about a fifth of a second that the run spends
    # waiting in FitPool.close. Every answer is flushed by now.
    sys.stderr.flush()
    os._exit(status)
