"""The run's progress bar: tqdm's (``tqdm.auto``: a terminal bar, or a widget in notebooks),
shown only where someone watches (a terminal by default) and only once a run passes 2 s."""

from __future__ import annotations

import sys

from tqdm.auto import tqdm


class Progress:
    """Vehicle-hours done of a run; ``advance`` as chunks finish, ``close`` at the end."""

    def __init__(self, total: float, label: str, *, enabled: bool | None = None,
                 delay_s: float = 2.0, stream=None):
        stream = stream or sys.stderr
        enabled = stream.isatty() if enabled is None else enabled
        self.bar = tqdm(total=max(total, 1e-300), desc=label, file=stream, disable=not enabled,
                        delay=delay_s, unit="veh-h", unit_scale=True, leave=True,
                        bar_format="{desc} [{bar:30}] {percentage:5.1f}%  {elapsed} elapsed, "
                                   "~{remaining} left")

    def advance(self, amount: float) -> None:
        self.bar.update(amount)

    def close(self) -> None:
        self.bar.close()
