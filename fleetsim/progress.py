"""A plain progress bar on stderr, shown only on a terminal and only once a run passes 2 s."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, total: float, label: str, *, enabled: bool | None = None,
                 delay_s: float = 2.0, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.total, self.label, self.delay_s = max(total, 1e-300), label, delay_s
        self.done = 0.0
        self.start = time.perf_counter()
        self.shown = False

    def advance(self, amount: float) -> None:
        self.done += amount
        elapsed = time.perf_counter() - self.start
        if not self.enabled or elapsed < self.delay_s:
            return
        frac = min(self.done / self.total, 1.0)
        eta = elapsed / frac - elapsed if frac > 0 else float("nan")
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%  "
                          f"{elapsed:6.1f}s elapsed, ~{eta:5.1f}s left")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
