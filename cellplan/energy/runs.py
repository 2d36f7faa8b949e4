"""Reading a run (a trajectory, maybe with currents) from an EMI, logger or CSV trace file."""

from __future__ import annotations

from pathlib import Path

from cellplan.errors import FormatError
from cellplan.trajectory import Trajectory


def read_run(path: str | Path) -> Trajectory:
    """An EMI file (has ``[RECORDS]``), a CSV/TSV trace (``.csv``/``.tsv``) or a KUKA logger file.

    Logger files and traces are groomed (lead-in and lead-out trimmed) by their readers.
    Fails with ``FormatError`` naming the file and line.
    """
    p = Path(path)
    try:
        head = p.read_bytes()[:4096].decode("utf-8", errors="replace").upper()
    except FileNotFoundError:
        raise FormatError("file not found", file=str(path)) from None
    if "[RECORDS]" in head or "[HEADER]" in head:
        from cellplan.io import emi

        return emi.read(p).trajectory
    if p.suffix.lower() in (".csv", ".tsv"):
        from cellplan.io import trace

        return trace.read(p).trajectory
    from cellplan.io import logger

    return logger.read(p).trajectory
