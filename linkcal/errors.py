"""Errors that point at the offending input.

Bad input is reported in one line that names the file, the row (or YAML line)
and the column, so that the command line can print it and exit with code 2.
"""

from __future__ import annotations

__all__ = ["InputError", "FourBarAssemblyError", "LinkcalError"]


class LinkcalError(Exception):
    """Base class of every error linkcal reports to a user (CLI exit code 2)."""


class InputError(LinkcalError, ValueError):
    """Malformed input file or value.

    ``source`` is a file name (or a description such as ``"--joints"``);
    ``line`` and ``column`` are 1-based and optional; ``where`` names the
    field (a YAML key path or a CSV column name).
    """

    def __init__(self, message: str, source: str | None = None, line: int | None = None,
                 column: int | None = None, where: str | None = None):
        self.message = message
        self.source = source
        self.line = line
        self.column = column
        self.where = where
        super().__init__(str(self))

    def __str__(self) -> str:
        location = self.source or "<input>"
        if self.line is not None:
            location += f":{self.line}"
            if self.column is not None:
                location += f":{self.column}"
        elif self.column is not None:
            location += f": column {self.column}"
        field = f" [{self.where}]" if self.where else ""
        return f"{location}:{field} {self.message}"


class FourBarAssemblyError(LinkcalError, ValueError):
    """A planar four-bar cannot be assembled for some configurations (thesis 3.3.2).

    ``indices`` are the configuration indices (0-based) that fail.
    """

    def __init__(self, message: str, indices=()):
        self.indices = tuple(int(i) for i in indices)
        super().__init__(message)
