"""The run's figures drawn in a second process, on the machine's other core.

Matplotlib costs about half a second to import and as much again to draw four figures, all of
it in Python holding the GIL, so a thread cannot overlap it. A child process started when the
run starts (by the ``fleetsim`` command, before its own imports: :func:`fleetsim.cli.cmd_run`)
imports matplotlib while the parent imports, builds and steps the fleet; it draws each figure
(:func:`fleetsim.plot.plot_run`) once the parent says the figure's tables are written: the load
traces while the parent still analyses, the rest after, split between itself and a forked copy
so both cores draw. They are the bytes drawn in-process.

The protocol is JSON lines: the parent sends a request (the run folder, the figures), the child
answers each with the files it drew, or the error and any warnings. The parent closes the
child's input once it has every answer, and the child exits at once. The child ignores Ctrl-C
(the terminal sends it to the whole process group; the parent decides what happens), and exits
when its input closes, so a parent that dies, even by SIGKILL, never leaves it behind.
"""

from __future__ import annotations

import gc
import json
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

from fleetsim.process import child_environment as process_environment


def child_environment() -> dict:
    """The figure process's environment (:func:`fleetsim.process.child_environment`): no BLAS
    threads and no jemalloc purging thread, so that the child stays single-threaded until it
    draws and may fork (:func:`_can_fork`), and matplotlib's file backend."""
    return process_environment(MPLBACKEND="Agg")


class PlotProcess:
    """A child process that draws a run folder's figures; start it early, ``draw`` each set of
    figures once its tables are written, then ``wait``. One child, not one per figure: a second
    costs another second of start-up on a two-core machine, more than the drawing it would
    share (measured, benchmarks/README.md)."""

    def __init__(self):
        # Its own process group, so that kill() reaches the copy it forks as well.
        group = {"process_group": 0} if os.name == "posix" else {}
        self.proc = subprocess.Popen([sys.executable, "-m", "fleetsim.plot_process"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, env=child_environment(),
                                     text=True, **group)
        self.asked = 0

    def draw(self, run_dir: Path, names=None) -> None:
        """Ask the child to draw ``names`` (default: every figure) of ``run_dir``, whose tables
        must be written; returns at once."""
        request = {"run_dir": str(run_dir), "names": None if names is None else list(names)}
        self.asked += 1
        try:
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            pass  # the child died early: wait() says so

    def wait(self) -> list[Path]:
        """The files drawn for every request; the child's warnings are re-issued here, its first
        error raised."""
        lines = [self.proc.stdout.readline() for _ in range(self.asked)]
        try:
            self.proc.stdin.close()  # the child exits once it has answered
        except BrokenPipeError:
            pass
        self.proc.wait()
        self.proc.stdout.close()
        if not all(lines):
            raise RuntimeError(f"the figure process exited with status {self.proc.returncode} "
                               "before drawing the figures")
        answers = [json.loads(line) for line in lines]
        for message in (m for a in answers for m in a["warnings"]):
            warnings.warn(message, stacklevel=2)
        for answer in answers:
            if answer["error"]:
                raise RuntimeError(f"drawing the figures failed: {answer['error']}")
        return [Path(p) for a in answers for p in a["files"]]

    def kill(self) -> None:
        """Stop the child at once: the run is being abandoned, and the child must not write
        into the folder the parent is about to remove."""
        if self.proc.poll() is None:
            try:  # the child and the copy it may have forked: their own process group
                if os.name == "posix":
                    os.killpg(self.proc.pid, signal.SIGKILL)
                else:
                    self.proc.kill()
            except ProcessLookupError:
                pass
        self.proc.wait()
        for pipe in (self.proc.stdin, self.proc.stdout):
            try:
                pipe.close()
            except OSError:  # a write to the dead child's input may be pending
                pass


#: The figures (:data:`fleetsim.plot.FIGURES`) in two sets: for a request of figures from both,
#: the child forks and each process draws one set, so both cores draw. A run asks for the load
#: traces first (:data:`EARLY_FIGURES`), then for the rest, which the sets split about evenly:
#: each set takes about half the time of all of them (benchmarks/README.md).
SPLIT = (("tvg_tvv_curves", "load_traces", "model_years"),
         ("normalized_curves", "daily_tvv_by_method"))
FIGURE_NAMES = tuple(n for names in SPLIT for n in names)
#: Drawn from the traces alone, which a run writes before its analysis.
EARLY_FIGURES = ("load_traces",)


def _draw(run_dir: str, names) -> dict:
    """Draw ``names``; the answer for the parent: files, error, warnings."""
    import traceback

    from fleetsim.plot import plot_run

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            files, error = [str(p) for p in plot_run(run_dir, names)], None
        except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
            files = []
            error = (traceback.format_exc() if os.environ.get("FLEETSIM_DEBUG")
                     else f"{type(exc).__name__}: {exc}")
    return {"files": files, "error": error, "warnings": [str(w.message) for w in caught]}


def _can_fork() -> bool:
    """Forking is safe only from a single-threaded process (no lock another thread might hold
    is copied); this child makes sure it is one (no BLAS threads, pyarrow not used yet), and
    checks, where Linux lets it count its threads. On one core a second drawer would only take
    turns."""
    tasks = Path("/proc/self/task")
    return (hasattr(os, "fork") and hasattr(os, "sched_getaffinity") and tasks.is_dir()
            and len(os.sched_getaffinity(0)) > 1 and len(os.listdir(tasks)) == 1)


def _draw_split(run_dir: str, names=None) -> dict:
    """``names`` (default: all) split by :data:`SPLIT`: one set in a forked copy of this
    process, the other here; all here when one set is empty or forking is not safe."""
    names = list(FIGURE_NAMES if names is None else names)
    theirs = [n for n in names if n in SPLIT[1]]
    mine = [n for n in names if n not in theirs]  # a name in no set is drawn (and refused) here
    if not (mine and theirs) or not _can_fork():
        return _draw(run_dir, names)
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the copy: draw, answer on the pipe, and never return into the caller
        try:
            os.close(read_end)
            with os.fdopen(write_end, "w") as out:
                out.write(json.dumps(_draw(run_dir, theirs)))
        finally:
            os._exit(0)
    os.close(write_end)
    mine = _draw(run_dir, mine)
    with os.fdopen(read_end) as answer:
        theirs = answer.read()
    os.waitpid(pid, 0)
    theirs = json.loads(theirs) if theirs else {
        "files": [], "error": "the second figure process died", "warnings": []}
    return {"files": mine["files"] + theirs["files"],
            "error": mine["error"] or theirs["error"],
            "warnings": mine["warnings"] + theirs["warnings"]}


def serve() -> int:
    """The child's side: import the plotting code, then draw what the parent asks, request by
    request, until its input closes (the parent has every answer, or went away)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    answer_to = sys.stdout
    sys.stdout = sys.stderr  # nothing printed while drawing may corrupt the answer
    gc.disable()  # the imports make long-lived objects and little garbage: nothing to collect
    from fleetsim.plot import warm_up

    warm_up()  # while the parent still steps the fleet
    gc.freeze()  # what the imports made lives as long as this process: out of the collector's way
    gc.enable()
    for line in sys.stdin:
        request = json.loads(line)
        answer_to.write(json.dumps(_draw_split(request["run_dir"], request["names"])) + "\n")
        answer_to.flush()
    return 0


if __name__ == "__main__":
    status = serve()
    # Leave without the interpreter's teardown: its last garbage collections walk every object
    # matplotlib and pandas made (a quarter of a second here), and the parent waits for this
    # exit. Every figure file is closed by now and the answer flushed.
    sys.stderr.flush()
    os._exit(status)
