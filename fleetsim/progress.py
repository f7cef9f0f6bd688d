"""The run's progress bar: tqdm's (``tqdm.auto``: a terminal bar, or a widget in notebooks),
shown only where someone watches (a terminal by default) and only once a run passes 2 s."""

from __future__ import annotations

import shutil
import sys

from tqdm import tqdm as _tqdm
from tqdm.auto import tqdm

# No monitor thread (tqdm's documented switch): it only nudges bars that stall, and a thread
# left running would keep the next run from forking its workers (fleetsim.concurrency).
_tqdm.monitor_interval = 0
tqdm.monitor_interval = 0


class Progress:
    """Work done: a run's vehicle-hours, or a sweep's points (``unit``); ``advance`` as it is
    done, ``close`` at the end. The bar shows the share done, the time spent and an estimate
    of the time left."""

    def __init__(self, total: float, label: str, *, enabled: bool | None = None,
                 delay_s: float = 2.0, stream=None, unit: str = "veh-h"):
        stream = stream or sys.stderr
        enabled = stream.isatty() if enabled is None else enabled
        # A terminal that reports no size (a fresh pseudo-terminal, `script`) would make tqdm
        # print nothing at all: it is then taken as a usual terminal's 100 × 24.
        size = shutil.get_terminal_size((100, 24))
        self.bar = tqdm(total=max(total, 1e-300), desc=label, file=stream, disable=not enabled,
                        ncols=size.columns or 100, nrows=size.lines or 24,
                        delay=delay_s, unit=unit, unit_scale=True, leave=True,
                        bar_format="{desc} [{bar:30}] {percentage:5.1f}%  {elapsed} elapsed, "
                                   "~{remaining} left")

    def advance(self, amount: float) -> None:
        self.bar.update(amount)

    def label(self, text: str) -> None:
        """Say what is being done now (a sweep's current point)."""
        self.bar.set_description_str(text)

    def close(self) -> None:
        self.bar.close()
