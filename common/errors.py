"""The one exception for bad input, and how it prints.

Every loader (missions, worlds, CLI arguments, model files) raises :class:`InputError`; the CLI
prints ``str(error)`` as a single line and exits 2. Nothing that reaches the user as bad input
should ever be a traceback.
"""
from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad input from a user: a file, a field or an argument.

    ``str()`` gives ``file:line: field: message`` with the parts that are known.
    """

    def __init__(self, message: str, *, file: str | Path | None = None,
                 line: int | None = None, field: str | None = None) -> None:
        self.message = message
        self.file = str(file) if file is not None else None
        self.line = line
        self.field = field
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.file is not None:
            where = self.file
            if self.line is not None:
                where += f":{self.line}"
            where += ": "
        what = f"{self.field}: " if self.field else ""
        return " ".join(f"{where}{what}{self.message}".splitlines())
