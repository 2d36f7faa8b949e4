"""KUKA logger text files: a reader with the thesis's grooming, and a writer.

One line every 12 ms with 13 numbers (BRIEF.md §2)::

    cur1 cur2 cur3 cur4 cur5 cur6  a1 a2 a3 a4 a5 a6  time_ms

the motor current of joints 1–6 in percent of the joint's maximum current, the joint angles in
degrees and the time in milliseconds. Numbers are separated by spaces, tabs, commas or semicolons.
Blank lines and lines starting with ``#`` or ``%`` are comments; the first non-comment line may be
a header of column names (no field of it a number).

The log starts a little before and ends a little after the motion. ``groom`` trims it: leading
samples are dropped up to the first sample that differs from the start (we keep the last sample
at rest before it, so the motion starts from rest at its real start posture), and the log is cut
once the motion has been at rest for 3 equal samples after its last movement.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cellplan.errors import FormatError
from cellplan.io._checks import (
    MAX_STEP_DEG,
    check_step,
    check_time,
    empty_file,
    parse_numbers,
    read_text,
)
from cellplan.io.emi import format_number
from cellplan.trajectory import H_S, STANDSTILL_TOL_DEG, Array, Trajectory

N_JOINTS = 6
REST_SAMPLES = 3
"""The motion is over once this many equal samples follow its last movement (BRIEF.md §2)."""

TIME_TOL_MS = 0.5
"""Logger times are printed in whole milliseconds; half a millisecond off is off the grid."""

_SPLIT = re.compile(r"[\s,;]+")
_COMMENT = ("#", "%", "//")


@dataclass(frozen=True)
class LogFile:
    """A logger file: the groomed trajectory (currents in ``currents_pct``) and what was cut."""

    trajectory: Trajectory
    first_record: int
    """Index (0-based, among the file's records) of the first record kept."""
    n_records_in_file: int


def groom(positions_deg: Array, tol_deg: float = STANDSTILL_TOL_DEG) -> slice:
    """The records of a log that belong to the motion (see the module docstring).

    A log that never moves grooms to its first record only. ``tol_deg`` is the largest
    per-joint difference still counted as "equal" (logged angles carry print noise).
    """
    q = np.asarray(positions_deg, dtype=float)
    n = len(q)
    if n == 0:
        return slice(0, 0)
    moved = np.abs(q - q[0]).max(axis=1) > tol_deg
    if not moved.any():
        return slice(0, 1)
    first = max(int(np.argmax(moved)) - 1, 0)
    steps = np.abs(np.diff(q, axis=0)).max(axis=1) > tol_deg
    last_move = int(np.nonzero(steps)[0][-1]) + 1  # first record of the final rest
    stop = min(last_move + REST_SAMPLES, n)
    return slice(first, stop)


def read(
    path: str | Path,
    *,
    name: str | None = None,
    groomed: bool = True,
    max_step_deg: float = MAX_STEP_DEG,
    n_joints: int = N_JOINTS,
) -> LogFile:
    """Read a logger file; ``FormatError`` names the file, the line and the problem."""
    label = name or str(path)
    return loads(read_text(path, label, "logger"), name=label, groomed=groomed,
                 max_step_deg=max_step_deg, n_joints=n_joints)


def loads(
    text: str,
    *,
    name: str = "<log>",
    groomed: bool = True,
    max_step_deg: float = MAX_STEP_DEG,
    n_joints: int = N_JOINTS,
) -> LogFile:
    """Parse logger text. Times must increase on the 12 ms grid; angles may not jump.

    Out: the trajectory with times in s from the first kept record, angles in degrees and the
    currents in percent; with ``groomed`` only the motion (see ``groom``).
    """
    ncols = 2 * n_joints + 1
    rows: list[list[float]] = []
    header_allowed = True
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith(_COMMENT):
            continue
        fields = [f for f in _SPLIT.split(line) if f]
        if header_allowed and not any(_is_number(f) for f in fields):
            header_allowed = False
            continue
        header_allowed = False
        if len(fields) != ncols:
            raise FormatError(
                f"{len(fields)} columns, expected {ncols}: {n_joints} currents in %, "
                f"{n_joints} angles in degrees, time in ms",
                file=name,
                line=lineno,
            )
        vals = parse_numbers(fields, name, lineno, "column")
        t_ms = vals[-1]
        if rows:
            check_time(t_ms / 1000, len(rows), rows[0][-1] / 1000, rows[-1][-1] / 1000, name,
                       lineno, tol_s=TIME_TOL_MS / 1000, unit="ms")
        check_step(rows[-1][n_joints:-1] if rows else None, vals[n_joints:-1], name, lineno,
                   max_step_deg)
        rows.append(vals)
    if not rows:
        raise empty_file(name, "logger samples") if not text.strip() else FormatError(
            "no samples: only comments or a header", file=name, line=1
        )
    data = np.array(rows)
    keep = groom(data[:, n_joints:-1]) if groomed else slice(0, len(data))
    data_kept = data[keep]
    times = (data_kept[:, -1] - data_kept[0, -1]) / 1000.0
    # Times come from the file but sit on the grid to within 0.5 ms: use the exact grid.
    times = np.round(times / H_S) * H_S
    traj = Trajectory(times, data_kept[:, n_joints:-1], data_kept[:, :n_joints], source=name)
    return LogFile(traj, int(keep.start or 0), len(data))


def dumps(traj: Trajectory, *, header: bool = False) -> str:
    """Logger text of a trajectory: currents (0 when it has none), angles, time in whole ms.

    Records are written 12 ms apart whatever ``traj.times_s`` says, like a real log.
    """
    n = traj.n_records
    cur = traj.currents_pct if traj.currents_pct is not None else np.zeros((n, traj.n_joints))
    if cur.shape != traj.positions_deg.shape:
        raise ValueError("currents_pct must have one value per joint and record")
    lines = []
    if header:
        j = range(1, traj.n_joints + 1)
        lines.append("\t".join([*(f"current{i}_pct" for i in j), *(f"angle{i}_deg" for i in j),
                                "time_ms"]))
    for k in range(n):
        vals = [format_number(float(v)) for v in np.round(cur[k], 6)]
        vals += [format_number(float(v)) for v in np.round(traj.positions_deg[k], 6)]
        vals.append(str(k * round(H_S * 1000)))
        lines.append("\t".join(vals))
    return "\n".join(lines) + "\n"


def write(path: str | Path, traj: Trajectory, *, header: bool = False) -> None:
    Path(path).write_text(dumps(traj, header=header), encoding="ascii", newline="\n")


def _is_number(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return True


__all__ = ["LogFile", "dumps", "groom", "loads", "read", "write"]
