"""``Problem``: one finding of ``cellplan check``, at a file and line, an error or a warning."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

from cellplan import model
from cellplan.errors import CellError

Severity = Literal["error", "warning"]
Loc = tuple[str | int, ...]


@dataclass(frozen=True)
class Problem:
    """What is wrong (``message``), where (``file``, ``line``; 1-based, None when unknown).

    ``code`` is a stable short name (e.g. ``zone-empty``) that tests and CI filters can rely on;
    ``field`` is the dotted path of the key in the cell file, when there is one.
    """

    file: str
    line: int | None
    severity: Severity
    code: str
    message: str
    field: str | None = None
    hint: str | None = None

    @property
    def location(self) -> str:
        return f"{self.file}:{self.line}" if self.line is not None else self.file

    @property
    def text(self) -> str:
        """The message with its field and hint, without location or severity."""
        text = f"{self.field}: {self.message}" if self.field else self.message
        return f"{text} ({self.hint})" if self.hint else text

    def __str__(self) -> str:
        return f"{self.location}: {self.severity}: {self.text} [{self.code}]"

    def to_dict(self) -> dict[str, object]:
        return asdict(self)

    @classmethod
    def from_error(cls, err: CellError, code: str, severity: Severity = "error") -> Problem:
        return cls(err.file or "<cell>", err.line, severity, code, err.message, err.field,
                   err.hint)


def at(
    loaded: model.LoadedCell,
    loc: Loc,
    code: str,
    message: str,
    *,
    severity: Severity = "error",
    hint: str | None = None,
) -> Problem:
    """A problem at the cell file's line of ``loc`` (the deepest key of it the file has)."""
    field = ".".join(str(p) for p in loc) or None
    return Problem(loaded.label, loaded.line_of(loc), severity, code, message, field, hint)


def sort_key(p: Problem) -> tuple[str, int, str]:
    return (p.file, p.line or 0, p.code)
