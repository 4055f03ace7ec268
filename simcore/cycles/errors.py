"""Errors of drive cycles: invariant violations, unreadable files, unknown names."""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["CycleError", "CycleFileError", "UnknownCycleError"]


class CycleError(ValueError):
    """A drive cycle that violates its invariants (raised by :class:`DriveCycle` itself)."""


class CycleFileError(CycleError):
    """A cycle file that cannot be read; the message names the source, row and problem.

    Attributes
    ----------
    source : str
        File name (or ``"<text>"``).
    row : int or None
        1-based data row (the first row after the header is row 1).
    line : int or None
        1-based line number in the file (the header is usually line 1).
    problem : str
        What is wrong, in words a user can act on.
    """

    def __init__(self, source: str, problem: str, *, row: int | None = None,
                 line: int | None = None) -> None:
        self.source, self.problem, self.row, self.line = source, problem, row, line
        where = []
        if row is not None:
            where.append(f"data row {row}")
        if line is not None:
            where.append(f"line {line}" if row is None else f"(line {line})")
        loc = (" " + " ".join(where)) if where else ""
        super().__init__(f"{source}{loc}: {problem}")


class UnknownCycleError(LookupError):
    """An unknown cycle or trace name; the message lists the valid names."""

    def __init__(self, name: str, valid: Iterable[str]) -> None:
        self.name, self.valid = name, list(valid)
        super().__init__(f"unknown drive cycle {name!r}; valid names: {', '.join(self.valid)}")
