"""The dry run's progress line, fitted to where it goes.

On a terminal one line is rewritten in place (a carriage return before each). Into a file or a
pipe, carriage returns only make a mess of the log: there a plain line goes out every
``PLAIN_EVERY`` updates (the executive sends one a second of mission time), as tqdm does with
``disable=None`` left to a non-terminal.
"""
from __future__ import annotations

import sys
from typing import Callable, TextIO

PLAIN_EVERY = 30


def progress_printer(stream: TextIO | None = None) -> tuple[Callable[[str], None], Callable[[], None]]:
    """(show a progress line, finish): ``finish`` ends a rewritten line with its newline."""
    out = stream if stream is not None else sys.stderr
    if out.isatty():
        def show(line: str) -> None:
            print(f"\r{line}", end="", file=out, flush=True)

        return show, lambda: print(file=out)
    count = [0]

    def show_plain(line: str) -> None:
        if count[0] % PLAIN_EVERY == 0:
            print(line, file=out, flush=True)
        count[0] += 1

    return show_plain, lambda: None
