"""The signals a command unwinds on, as exceptions: importing this loads nothing else (the command
line takes its signals over before its heavy imports)."""

from __future__ import annotations

from pathlib import Path


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM (``signum``), raised where the program is, so it unwinds as it does
    for Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class Committed(Interrupted):
    """A signal that came while the finished folder was moved into place: the folder is in
    place and complete (``path``); the command ends as the signal asks, and says so."""

    def __init__(self, signum: int, path: Path):
        super().__init__(signum)
        self.path = path
