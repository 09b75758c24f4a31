"""Tests of nldob.progress: the bar is drawn on terminals only."""

from __future__ import annotations

import io

from nldob.progress import ProgressBar


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_silent_when_not_a_terminal():
    """On a pipe or file nothing at all is written."""
    stream = io.StringIO()
    bar = ProgressBar("estimate", stream)
    for k in range(1, 11):
        bar(k, 10)
    bar.close()
    assert stream.getvalue() == ""


def test_draws_on_a_terminal():
    """On a terminal the bar is redrawn in place and ends with a newline at 100 %."""
    stream = _Terminal()
    bar = ProgressBar("estimate", stream, width=10)
    bar(5, 10)
    bar(10, 10)
    bar.close()
    text = stream.getvalue()
    assert text.count("\r") == 2 and text.endswith("estimate 100% |##########| 10/10\n")
    assert "estimate  50% |#####     | 5/10" in text
