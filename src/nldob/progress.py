"""A minimal text progress bar for the command line, shown only on a terminal.

Hand-written (about 30 lines) rather than a dependency: it draws
``estimate  42% |########            | 4200/10000`` with carriage returns on
standard error, and nothing at all when the stream is not a terminal (a
pipe, a file, CI), so logs and captured output stay clean.
"""

from __future__ import annotations

import sys
from typing import TextIO


class ProgressBar:
    """``bar(done, total)`` redraws the bar; :meth:`close` ends the line.

    Args:
        label: Text before the bar.
        stream: Where to draw (default: standard error).
        width: Characters of the bar itself.
    """

    def __init__(self, label: str, stream: TextIO | None = None, width: int = 30) -> None:
        """Draw nothing unless ``stream`` is a terminal."""
        self.stream = sys.stderr if stream is None else stream
        self.label = label
        self.width = width
        isatty = getattr(self.stream, "isatty", None)
        self.enabled = bool(isatty and isatty())
        self._drawn = False

    def __call__(self, done: int, total: int) -> None:
        """Show ``done`` of ``total``."""
        if not self.enabled or total <= 0:
            return
        filled = self.width * done // total
        bar = "#" * filled + " " * (self.width - filled)
        self.stream.write(f"\r{self.label} {100 * done // total:3d}% |{bar}| {done}/{total}")
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the bar's line (if one was drawn)."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
