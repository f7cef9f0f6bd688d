"""The run's figures drawn in a second process, on the machine's other core.

Matplotlib costs about half a second to import and as much again to draw four figures, all of
it in Python holding the GIL, so a thread cannot overlap it. A child process started when the
run starts imports matplotlib while the parent builds and steps the fleet; once the analysis has
written the small tables it draws the folder's figures (:func:`fleetsim.plot.plot_run`), split
between itself and a forked copy so both cores draw. They are the bytes drawn in-process.

The protocol is one JSON line each way: the parent sends the run folder, the child answers with
the files it drew, or the error and any warnings, and exits at once. The child ignores Ctrl-C
(the terminal sends it to the whole process group; the parent decides what happens), and exits
when its input closes, so a parent that dies, even by SIGKILL, never leaves it behind.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path


def child_environment() -> dict:
    """The figure process's environment: this one, with no BLAS threads and no jemalloc purging
    thread (pyarrow's allocator starts one at load), so that the child stays single-threaded
    until it draws and may fork (:func:`_can_fork`); and this same fleetsim on its path."""
    env = dict(os.environ, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               MKL_NUM_THREADS="1", JE_ARROW_MALLOC_CONF="background_thread:false")
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


class PlotProcess:
    """A child process that draws a run folder's figures; start it early, ``draw`` later, then
    ``wait``. One child, not one per figure: a second costs another second of start-up on a
    two-core machine, more than the drawing it would share (measured, benchmarks/README.md)."""

    def __init__(self):
        # Its own process group, so that kill() reaches the copy it forks as well.
        group = {"process_group": 0} if os.name == "posix" else {}
        self.proc = subprocess.Popen([sys.executable, "-m", "fleetsim.plot_process"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, env=child_environment(),
                                     text=True, **group)

    def draw(self, run_dir: Path) -> None:
        """Ask the child to draw ``run_dir``'s figures; returns at once."""
        try:
            self.proc.stdin.write(json.dumps({"run_dir": str(run_dir)}) + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            pass  # the child died early: wait() says so

    def wait(self) -> list[Path]:
        """The files drawn; the child's warnings are re-issued here, its error raised."""
        line = self.proc.stdout.readline()
        try:
            self.proc.stdin.close()  # the child exits once it has answered
        except BrokenPipeError:
            pass
        self.proc.wait()
        self.proc.stdout.close()
        if not line:
            raise RuntimeError(f"the figure process exited with status {self.proc.returncode} "
                               "before drawing the figures")
        answer = json.loads(line)
        for message in answer["warnings"]:
            warnings.warn(message, stacklevel=2)
        if answer["error"]:
            raise RuntimeError(f"drawing the figures failed: {answer['error']}")
        return [Path(p) for p in answer["files"]]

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


#: The figures (:data:`fleetsim.plot.FIGURES`) in two sets of about equal drawing time (0.22 +
#: 0.13 s and 0.15 + 0.18 s for the benchmark fleet): the child forks once it has the job and
#: each process draws one set, so both cores draw.
SPLIT = (("tvg_tvv_curves", "normalized_curves"),
         ("daily_tvv_by_method", "load_traces", "model_years"))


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


def _draw_split(run_dir: str) -> dict:
    """The two sets of :data:`SPLIT`, one in a forked copy of this process, one here."""
    if not _can_fork():
        return _draw(run_dir, [n for names in SPLIT for n in names])
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the copy: draw, answer on the pipe, and never return into the caller
        try:
            os.close(read_end)
            with os.fdopen(write_end, "w") as out:
                out.write(json.dumps(_draw(run_dir, SPLIT[1])))
        finally:
            os._exit(0)
    os.close(write_end)
    mine = _draw(run_dir, SPLIT[0])
    with os.fdopen(read_end) as answer:
        theirs = answer.read()
    os.waitpid(pid, 0)
    theirs = json.loads(theirs) if theirs else {
        "files": [], "error": "the second figure process died", "warnings": []}
    return {"files": mine["files"] + theirs["files"],
            "error": mine["error"] or theirs["error"],
            "warnings": mine["warnings"] + theirs["warnings"]}


def serve() -> int:
    """The child's side: import the plotting code, then draw the folder the parent names."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    answer_to = sys.stdout
    sys.stdout = sys.stderr  # nothing printed while drawing may corrupt the answer
    from fleetsim.plot import warm_up

    warm_up()  # while the parent still steps the fleet
    line = sys.stdin.readline()
    if not line:
        return 0  # the parent went away (or needed no figures)
    answer = _draw_split(json.loads(line)["run_dir"])
    answer_to.write(json.dumps(answer) + "\n")
    answer_to.flush()
    return 0


if __name__ == "__main__":
    status = serve()
    # Leave without the interpreter's teardown: its last garbage collections walk every object
    # matplotlib and pandas made (a quarter of a second here), and the parent waits for this
    # exit. Every figure file is closed by now and the answer flushed.
    sys.stderr.flush()
    os._exit(status)
