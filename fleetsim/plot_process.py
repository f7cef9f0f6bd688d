"""The run's figures drawn in a second process, on the machine's other core.

Matplotlib costs about half a second to import and as much again to draw four figures, all of
it in Python holding the GIL, so a thread cannot overlap it. A child process started when the
run starts imports matplotlib while the parent builds and steps the fleet, then draws the
folder's figures (:func:`fleetsim.plot.plot_run`, which reads only the small tables) while the
parent hashes the files for the manifest. The figures are the same bytes as drawn in-process.

The protocol is one JSON line each way: the parent sends the run folder, the child answers with
the files it drew, or the error and any warnings. The child ignores Ctrl-C (the terminal sends
it to the whole process group; the parent decides what happens), and exits when its input
closes, so a parent that dies, even by SIGKILL, never leaves it behind.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path


class PlotProcess:
    """A child process that draws a run folder's figures; start it early, ``draw`` later, then
    ``wait``. One child, not one per figure: a second costs another second of start-up on a
    two-core machine, more than the drawing it would share (measured, benchmarks/README.md)."""

    def __init__(self):
        env = dict(os.environ, MPLBACKEND="Agg")
        # The child imports this same fleetsim, installed or not.
        root = str(Path(__file__).resolve().parent.parent)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        self.proc = subprocess.Popen([sys.executable, "-m", "fleetsim.plot_process"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, env=env, text=True)

    def draw(self, run_dir: Path) -> None:
        """Ask the child to draw ``run_dir``'s figures; returns at once."""
        self.proc.stdin.write(json.dumps({"run_dir": str(run_dir)}) + "\n")
        self.proc.stdin.flush()

    def wait(self) -> list[Path]:
        """The files drawn; the child's warnings are re-issued here, its error raised."""
        line = self.proc.stdout.readline()
        self.proc.stdin.close()  # the child exits once it has answered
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
            self.proc.kill()
        self.proc.wait()
        for pipe in (self.proc.stdin, self.proc.stdout):
            try:
                pipe.close()
            except OSError:  # a write to the dead child's input may be pending
                pass


def serve() -> int:
    """The child's side: import the plotting code, then draw the folder the parent names."""
    import signal
    import traceback

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    answer_to = sys.stdout
    sys.stdout = sys.stderr  # nothing printed while drawing may corrupt the answer
    from fleetsim.plot import plot_run, warm_up

    warm_up()  # while the parent still steps the fleet
    line = sys.stdin.readline()
    if not line:
        return 0  # the parent went away (or needed no figures)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            job = json.loads(line)
            files, error = [str(p) for p in plot_run(job["run_dir"])], None
        except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
            files = []
            error = (traceback.format_exc() if os.environ.get("FLEETSIM_DEBUG")
                     else f"{type(exc).__name__}: {exc}")
    answer_to.write(json.dumps({"files": files, "error": error,
                                "warnings": [str(w.message) for w in caught]}) + "\n")
    answer_to.flush()
    return 0


if __name__ == "__main__":
    sys.exit(serve())
