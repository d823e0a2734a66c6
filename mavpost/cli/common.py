"""Helpers shared by the command modules: messages for commands not in this version, the
``--progress`` option and the progress display on stderr."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import click

from mavpost.errors import NotBuiltError

F = TypeVar("F", bound=Callable[..., Any])


def not_built(what: str) -> NotBuiltError:
    """The error of a command whose implementation is not in this version yet."""
    return NotBuiltError(f"{what} is not available in this version of mavpost yet; "
                         "no result was written")


def progress_option(func: F) -> F:
    """The ``--progress/--no-progress`` option (default: shown when stderr is a terminal)."""
    return click.option("--progress/--no-progress", default=None,
                        help="Show progress on stderr (default: when stderr is a "
                             "terminal).")(func)


class Progress:
    """What a long command is doing, on stderr: a bar over its steps with the time spent.

    Disabled (silent) unless ``enabled``; ``None`` means "when stderr is a terminal", so
    pipes and files never see it and stdout stays clean.  The elapsed time ticks once a
    second while a step runs (a step may be one long library call).
    """

    def __init__(self, desc: str, total: int, enabled: bool | None = None) -> None:
        self._bar: Any = None
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None
        if enabled is None:
            enabled = sys.stderr.isatty()
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, file=sys.stderr, leave=True,
                             bar_format="{desc}: {n}/{total} |{bar:12}|{postfix} [{elapsed}]")
            self._ticker = threading.Thread(target=self._tick, daemon=True)
            self._ticker.start()

    @property
    def enabled(self) -> bool:
        """True when the progress is shown."""
        return self._bar is not None

    def _tick(self) -> None:
        while not self._stop.wait(1.0):
            self._bar.refresh()

    @contextmanager
    def step(self, text: str) -> Iterator[None]:
        """Show ``text`` as the current step; count it done when the block ends."""
        if self._bar is not None:
            self._bar.set_postfix_str(text)
        yield
        if self._bar is not None:
            self._bar.update(1)

    def note(self, text: str) -> None:
        """A line on stderr above the bar (only when the progress is shown)."""
        if self._bar is not None:
            self._bar.write(text, file=sys.stderr)

    def close(self) -> None:
        """Stop the ticker and close the bar."""
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join()
        if self._bar is not None:
            self._bar.set_postfix_str("done")
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
