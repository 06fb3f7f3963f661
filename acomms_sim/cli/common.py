"""What every command shares: the exit codes, user-error reporting, terminal detection, the
stop flag (SIGINT/SIGTERM during a run), the progress bar and printing scenario warnings."""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

import typer

from acomms_sim.interrupt import Interrupted

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _raise_interrupted(signum: int, frame: FrameType | None) -> None:
    raise Interrupted(signal.Signals(signum).name)


def install_interrupt_handlers() -> None:
    """SIGINT and SIGTERM raise :class:`Interrupted` (the run command replaces them while it
    simulates, to flush what was simulated)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _raise_interrupted)


def fail(lines: str | list[str], code: int = EXIT_BAD_INPUT) -> typer.Exit:
    """Print error lines on stderr and return the Exit to raise (no traceback)."""
    for line in [lines] if isinstance(lines, str) else lines:
        typer.echo(line, err=True)
    return typer.Exit(code)


def is_terminal() -> bool:
    """Whether stdout is an interactive terminal (rich tables and progress bars)."""
    return sys.stdout.isatty()


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn the errors a user can cause into one-line messages and exit code 2.

    The build and packet errors are looked up among the modules already imported: an error of
    a module that was never imported cannot have been raised, and importing
    ``scenario.build`` only to catch its error would load the whole simulator (about 1 s) in a
    command that does not build a world (``sweep`` validates, its workers build).
    """
    from acomms_sim.scenario.load import ScenarioError

    try:
        yield
    except ScenarioError as exc:
        raise fail(exc.format().splitlines()) from None
    except Exception as exc:
        build = sys.modules.get("acomms_sim.scenario.build")
        packet = sys.modules.get("acomms_sim.link.packet")
        if build is not None and isinstance(exc, build.BuildError):
            raise fail(f"error: {exc}") from None
        if packet is not None and isinstance(exc, packet.EncodingError):
            # a vehicle driven outside what its message can carry
            raise fail(f"error: {exc} (expected positions the message encoding covers, or "
                       "comms.message_encoding: float64)") from None
        raise


class StopFlag:
    """Set by SIGINT/SIGTERM: inside the event loop the run stops at once (``RunInterrupted``),
    elsewhere (building the world) at the first chunk; either way it flushes what it has."""

    def __init__(self) -> None:
        self.set = False
        self._old: dict[int, Any] = {}

    def __enter__(self) -> StopFlag:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        from acomms_sim.world import interrupt_if_stepping

        self.set = True
        interrupt_if_stepping()

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


class Progress:
    """A rich progress bar that appears only once a run has taken more than a second."""

    def __init__(self, total: float, enabled: bool) -> None:
        self.total = total
        self.enabled = enabled
        self.t0 = time.monotonic()
        self.bar: Any = None
        self.task: Any = None

    def __call__(self, t: float) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            if time.monotonic() - self.t0 < 1.0:
                return
            from rich.progress import (
                BarColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            from rich.progress import Progress as RichProgress

            self.bar = RichProgress(TextColumn("[bold]simulating"), BarColumn(),
                                TextColumn("{task.completed:.0f}/{task.total:.0f} s"),
                                TimeElapsedColumn(), TimeRemainingColumn(), transient=True)
            self.bar.start()
            self.task = self.bar.add_task("run", total=self.total)
        self.bar.update(self.task, completed=t)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def print_warnings(issues: list[Any]) -> None:
    """Print a loaded scenario's warnings on stderr, one per line."""
    for w in issues:
        typer.echo(f"warning: {w}", err=True)
