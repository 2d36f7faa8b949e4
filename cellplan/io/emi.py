"""KUKA EMI path tables (``MOVE_EMI``): a tolerant reader and an exact writer.

Format (BRIEF.md §2)::

    [HEADER]
    GEAR_NOMINAL_VEL = 1.0
    NUM_ROB_JOINTS = 6
    CRC = 2942578096
    [RECORDS]
    0 -160 0 0 0 -90 0
    ...
    [END]

The CRC is CRC-32 (reflected table, start 0xFFFFFFFF) without the final XOR, over the bytes of the
``[RECORDS]`` body with all whitespace removed. Lab files carry stale CRCs, so the reader warns.
"""

from __future__ import annotations

import math
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cellplan.errors import FormatError
from cellplan.trajectory import H_S, Array, Trajectory

GRID_TOL_S = 1e-4


class CrcMismatchWarning(UserWarning):
    """An EMI file's CRC does not match its records (common in files edited by hand)."""


def crc(body: str) -> int:
    """The EMI CRC of a ``[RECORDS]`` body (any whitespace layout gives the same value)."""
    return zlib.crc32(b"".join(body.encode("ascii").split())) ^ 0xFFFFFFFF


@dataclass(frozen=True)
class EmiFile:
    trajectory: Trajectory
    header: dict[str, str] = field(default_factory=dict)
    crc_ok: bool = True


def format_number(x: float) -> str:
    """Deterministic short text for a value: up to 6 decimals, no trailing zeros, no ``-0``."""
    s = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def records_body(times_s: Array, positions_deg: Array) -> str:
    lines = []
    for t, q in zip(times_s, positions_deg, strict=True):
        lines.append(" ".join([format_number(float(t)), *(format_number(float(v)) for v in q)]))
    return "\n".join(lines) + "\n"


def dumps(traj: Trajectory, gear_nominal_vel: float = 1.0) -> str:
    """EMI text of a trajectory on the 12 ms grid (times are rewritten as ``i · 0.012``)."""
    times = np.round(np.arange(traj.n_records) * H_S, 6)
    body = records_body(times, np.round(traj.positions_deg, 6))
    return (
        "[HEADER]\n"
        f"GEAR_NOMINAL_VEL = {format_number(gear_nominal_vel)}\n"
        f"NUM_ROB_JOINTS = {traj.n_joints}\n"
        f"CRC = {crc(body)}\n"
        "[RECORDS]\n"
        f"{body}"
        "[END]\n"
    )


def write(path: str | Path, traj: Trajectory, gear_nominal_vel: float = 1.0) -> None:
    Path(path).write_text(dumps(traj, gear_nominal_vel), encoding="ascii", newline="\n")


def read(path: str | Path, *, name: str | None = None) -> EmiFile:
    """Read an EMI file; raises ``FormatError`` naming file and line on anything malformed."""
    p = Path(path)
    label = name or str(path)
    try:
        text = p.read_text(encoding="ascii", errors="strict")
    except FileNotFoundError:
        raise FormatError("file not found", file=label) from None
    except UnicodeDecodeError as e:
        raise FormatError(f"not a text EMI file (byte {e.start} is not ASCII)", file=label) from None
    return loads(text, name=label)


def loads(text: str, *, name: str = "<emi>") -> EmiFile:
    header: dict[str, str] = {}
    section = None
    rows: list[list[float]] = []
    body_lines: list[str] = []
    first_line = 0
    ncols: int | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        upper = line.upper()
        if upper == "[HEADER]":
            section = "header"
            continue
        if upper == "[RECORDS]":
            section = "records"
            continue
        if upper == "[END]":
            section = "end"
            continue
        if section == "header":
            key, sep, value = line.partition("=")
            if not sep:
                raise FormatError(f"header line '{line}' is not KEY = VALUE", file=name, line=lineno)
            header[key.strip().upper()] = value.strip()
        elif section == "records":
            fields = line.split()
            if ncols is None:
                ncols = len(fields)
                first_line = lineno
                if ncols < 2:
                    raise FormatError(
                        "a record needs a time and at least one joint angle", file=name, line=lineno
                    )
            elif len(fields) != ncols:
                raise FormatError(
                    f"record has {len(fields)} numbers, expected {ncols} like line {first_line}",
                    file=name,
                    line=lineno,
                )
            try:
                vals = [float(f) for f in fields]
            except ValueError:
                bad = next(f for f in fields if not _is_float(f))
                raise FormatError(f"'{bad}' is not a number", file=name, line=lineno) from None
            if not all(math.isfinite(v) for v in vals):
                raise FormatError("NaN or infinite value in record", file=name, line=lineno)
            if rows:
                expected = rows[-1][0] + H_S
                if vals[0] <= rows[-1][0]:
                    raise FormatError(
                        f"time {fields[0]} does not increase (previous {rows[-1][0]:g})",
                        file=name,
                        line=lineno,
                    )
                if abs(vals[0] - expected) > GRID_TOL_S:
                    raise FormatError(
                        f"time {fields[0]} is not on the 12 ms grid (expected {expected:.3f})",
                        file=name,
                        line=lineno,
                    )
            rows.append(vals)
            body_lines.append(raw)
        elif section == "end":
            raise FormatError("text after [END]", file=name, line=lineno)
        else:
            raise FormatError(
                f"'{line[:40]}' before [HEADER] or [RECORDS]", file=name, line=lineno
            )
    if not rows:
        raise FormatError("no records (an EMI file needs a [RECORDS] section)", file=name)
    data = np.array(rows)
    njoints = header.get("NUM_ROB_JOINTS")
    if njoints is not None and njoints.isdigit() and int(njoints) != data.shape[1] - 1:
        raise FormatError(
            f"NUM_ROB_JOINTS = {njoints} but records have {data.shape[1] - 1} joint angles",
            file=name,
        )
    crc_ok = True
    if "CRC" in header:
        expected_crc = crc("\n".join(body_lines))
        crc_ok = header["CRC"].strip() == str(expected_crc)
        if not crc_ok:
            warnings.warn(
                f"{name}: CRC {header['CRC']} does not match the records ({expected_crc})",
                CrcMismatchWarning,
                stacklevel=2,
            )
    traj = Trajectory(data[:, 0] - data[0, 0], data[:, 1:], source=name)
    return EmiFile(traj, header, crc_ok)


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True
