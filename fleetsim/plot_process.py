"""The run's figures drawn in a second process, on the machine's other core.

Matplotlib costs about half a second to import and as much again to draw four figures, all of
it in Python holding the GIL, so a thread cannot overlap it. A child process started when the
run starts (by the ``fleetsim`` command, before its own imports: :func:`fleetsim.cli.cmd_run`)
imports matplotlib while the parent imports, builds and steps the fleet; it draws each figure
(:func:`fleetsim.plot.plot_run`) once the parent says the figure's tables are written: the load
traces while the parent still analyses, the rest after. Each request is drawn by forked copies of
the child, its figures split in sets (:data:`SPLIT`) so both cores draw, while the child itself
only takes the requests and answers them in order: the traces never hold up the figures asked
for after them. They are the bytes drawn in-process.

The protocol is JSON lines: the parent sends a request (the run folder, the figures), the child
answers each with the files it drew, or the error and any warnings. The parent closes the
child's input once it has every answer, and the child exits at once. The child ignores Ctrl-C
(the terminal sends it to the whole process group; the parent decides what happens), and exits
when its input closes, so a parent that dies, even by SIGKILL, never leaves it behind.
"""

from __future__ import annotations

import collections
import contextlib
import gc
import json
import os
import select
import signal
import subprocess
import sys
import warnings
from pathlib import Path

from fleetsim.figures import FIGURE_NAMES, SPLIT, FigureOutput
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

    def draw(self, run_dir: Path, names=None, output: FigureOutput | None = None) -> None:
        """Ask the child to draw ``names`` (default: every figure) of ``run_dir``, whose tables
        must be written, in ``output``'s formats and resolution; returns at once."""
        output = output or FigureOutput()
        request = {"run_dir": str(run_dir), "names": None if names is None else list(names),
                   "formats": list(output.formats), "dpi": output.dpi}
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


def _draw(run_dir: str, names, output: FigureOutput) -> dict:
    """Draw ``names``; the answer for the parent: files, error, warnings."""
    import traceback

    from fleetsim.plot import figure_output, plot_run

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with figure_output(output):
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


def _merged(answers: list[dict]) -> dict:
    return {"files": [f for a in answers for f in a["files"]],
            "error": next((a["error"] for a in answers if a["error"]), None),
            "warnings": [w for a in answers for w in a["warnings"]]}


class _Drawing:
    """One request's figures being drawn: each of :data:`SPLIT`'s sets in a forked copy of this
    process where forking is safe (:func:`_can_fork`), so that this process is free to take the
    next request at once; else all of them here, before it returns."""

    def __init__(self, run_dir: str, names=None, output: FigureOutput | None = None):
        names = list(FIGURE_NAMES if names is None else names)
        output = output or FigureOutput()
        self.answers: list = []  # an answer, or the (pid, fd) of the copy drawing it
        if not _can_fork():
            self.answers = [_draw(run_dir, names, output)]
            return
        parts = [[n for n in names if n in names_set] for names_set in SPLIT]
        # A name in no set is drawn (and refused) with the first.
        parts[0] += [n for n in names if not any(n in names_set for names_set in SPLIT)]
        self.answers = [_fork_draw(run_dir, part, output) for part in parts if part]

    def fds(self) -> list[int]:
        return [a[1] for a in self.answers if isinstance(a, tuple)]

    def collect(self, fd: int) -> None:
        """The answer of the copy writing to ``fd``, once it has written it."""
        i = next(i for i, a in enumerate(self.answers) if isinstance(a, tuple) and a[1] == fd)
        pid = self.answers[i][0]
        chunks = []
        while chunk := os.read(fd, 1 << 16):
            chunks.append(chunk)
        os.close(fd)
        os.waitpid(pid, 0)
        text = b"".join(chunks).decode()
        self.answers[i] = json.loads(text) if text else {
            "files": [], "error": "a figure process died", "warnings": []}

    def done(self) -> bool:
        return not self.fds()

    def answer(self) -> dict:
        return _merged(self.answers)

    def kill(self) -> None:
        for a in self.answers:
            if isinstance(a, tuple):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(a[0], signal.SIGKILL)
                os.waitpid(a[0], 0)
                os.close(a[1])


def _fork_draw(run_dir: str, names: list, output: FigureOutput) -> tuple[int, int]:
    """A forked copy of this process draws ``names`` and writes its answer to a pipe; returns
    the copy's pid and the pipe's reading end."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the copy: draw, answer on the pipe, and never return into the caller
        try:
            os.close(read_end)
            with os.fdopen(write_end, "w") as out:
                out.write(json.dumps(_draw(run_dir, names, output)))
        finally:
            os._exit(0)
    os.close(write_end)
    return pid, read_end


def serve() -> int:
    """The child's side: import the plotting code, then draw what the parent asks. Each request
    is drawn by forked copies (:class:`_Drawing`) while this process takes the next one, so the
    load traces asked for before the analysis never hold up the figures asked for after it;
    the answers go back in the order asked. Until its input closes: the parent has every
    answer, or went away (then whatever is still being drawn is stopped)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    answer_to = sys.stdout
    sys.stdout = sys.stderr  # nothing printed while drawing may corrupt the answer
    gc.disable()  # the imports make long-lived objects and little garbage: nothing to collect
    from fleetsim.plot import warm_up

    warm_up()  # while the parent still steps the fleet
    gc.freeze()  # what the imports made lives as long as this process: out of the collector's way
    gc.enable()
    stdin, buffered, open_ = sys.stdin.fileno(), b"", True
    pending: collections.deque[_Drawing] = collections.deque()
    while open_ or pending:
        while pending and pending[0].done():
            answer_to.write(json.dumps(pending.popleft().answer()) + "\n")
            answer_to.flush()
        if not (open_ or pending):
            break
        waiting = [fd for d in pending for fd in d.fds()]
        for fd in select.select([stdin] * open_ + waiting, [], [])[0]:
            if fd != stdin:
                next(d for d in pending if fd in d.fds()).collect(fd)
                continue
            data = os.read(stdin, 1 << 16)
            if not data:  # the parent has every answer, or is gone: nobody reads the rest
                open_ = False
                for drawing in pending:
                    drawing.kill()
                pending.clear()
                continue
            buffered += data
            while b"\n" in buffered:
                line, buffered = buffered.split(b"\n", 1)
                request = json.loads(line)
                pending.append(_Drawing(request["run_dir"], request["names"], FigureOutput(
                    tuple(request.get("formats") or ("png",)), int(request.get("dpi") or 0))))
    return 0


if __name__ == "__main__":
    status = serve()
    # Leave without the interpreter's teardown: its last garbage collections walk every object
    # matplotlib and pandas made (a quarter of a second here), and the parent waits for this
    # exit. Every figure file is closed by now and the answer flushed.
    sys.stderr.flush()
    os._exit(status)
