"""An independent checker of written EMI files: it does not import ``cellplan``.

It reads an EMI file the way a controller would see it and recomputes, from the records alone,
what the optimiser claims::

    [HEADER]
    GEAR_NOMINAL_VEL = 1.0
    NUM_ROB_JOINTS = 6
    CRC = 2942578096
    [RECORDS]
    0 -160 -90 90 0 -90 0        # t q1 .. q6 (seconds, degrees)
    ...
    [END]                        # optional

- the times are exactly 12 ms apart (compared as decimals, as written: no float rounding),
  starting at 0;
- velocity, acceleration and jerk are finite differences over ``h = 0.012`` of the records padded
  with 3 copies of the first and of the last record (the robot rests before and after), compared
  against per-joint limits with a relative tolerance of 1e-6;
- the path deviation: the largest Euclidean distance (over joints) of any written posture from the
  polyline through the original postures (the caller passes both arrays);
- the duration, ``(records - 1) · h``.

``check_emi(path, limits, original=...)`` returns ``Findings``; ``Findings.ok`` is true when
nothing is wrong, ``Findings.problems`` says what is.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

H_S = 0.012
STEP = Decimal("0.012")
REL_TOL = 1e-6
PAD = 3


@dataclass(frozen=True)
class EmiRecords:
    """The parsed file: header keys (upper case), times as written, postures (degrees)."""

    header: dict[str, str]
    times: list[Decimal]
    positions_deg: np.ndarray
    body: str
    """The ``[RECORDS]`` lines as written (for the CRC)."""


class EmiParseError(ValueError):
    pass


def parse_emi(text: str) -> EmiRecords:
    """Parse EMI text: ``[HEADER]`` (``KEY = VALUE``), ``[RECORDS]`` (``t q1..qn``), ``[END]``."""
    header: dict[str, str] = {}
    section: str | None = None
    times: list[Decimal] = []
    rows: list[list[float]] = []
    body: list[str] = []
    seen_end = False
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        tag = line.upper()
        if tag in ("[HEADER]", "[RECORDS]", "[END]"):
            section = tag[1:-1]
            seen_end = seen_end or section == "END"
            continue
        if section == "HEADER":
            key, sep, value = line.partition("=")
            if not sep:
                raise EmiParseError(f"line {lineno}: header line is not KEY = VALUE: {line!r}")
            header[key.strip().upper()] = value.strip()
        elif section == "RECORDS":
            fields = line.split()
            if len(fields) < 2:
                raise EmiParseError(f"line {lineno}: a record needs a time and joint values")
            if rows and len(fields) - 1 != len(rows[0]):
                raise EmiParseError(f"line {lineno}: {len(fields) - 1} joints, expected "
                                    f"{len(rows[0])}")
            try:
                times.append(Decimal(fields[0]))
                rows.append([float(x) for x in fields[1:]])
            except (InvalidOperation, ValueError):
                raise EmiParseError(f"line {lineno}: not a number in {line!r}") from None
            body.append(raw)
        else:
            where = "after [END]" if seen_end else "outside [HEADER]/[RECORDS]"
            raise EmiParseError(f"line {lineno}: text {where}: {line!r}")
    if not rows:
        raise EmiParseError("no [RECORDS]")
    q = np.array(rows, dtype=float)
    if not np.isfinite(q).all():
        raise EmiParseError("a record holds a value that is not finite")
    return EmiRecords(header, times, q, "\n".join(body) + "\n")


def emi_crc(body: str) -> int:
    """CRC-32 (reflected, start 0xFFFFFFFF, no final XOR) over the body without whitespace."""
    return zlib.crc32(b"".join(body.encode("ascii").split())) ^ 0xFFFFFFFF


@dataclass(frozen=True)
class Limits:
    """Per-joint absolute limits: °/s, °/s², °/s³."""

    velocity: Sequence[float]
    acceleration: Sequence[float]
    jerk: Sequence[float]


@dataclass(frozen=True)
class Violation:
    quantity: str
    joint: int  # 1-based
    index: int  # index into the padded differences
    value: float
    limit: float

    def __str__(self) -> str:
        return (f"joint {self.joint} {self.quantity} {self.value:.3f} exceeds {self.limit:.3f} "
                f"(difference {self.index})")


@dataclass(frozen=True)
class Findings:
    """What the checker found in one EMI file."""

    records: int
    duration_s: float
    times_ok: bool
    time_problem: str | None
    crc_ok: bool | None  # None: the header has no CRC
    joints_ok: bool  # NUM_ROB_JOINTS (when given) matches the columns
    max_abs_velocity: tuple[float, ...]
    max_abs_acceleration: tuple[float, ...]
    max_abs_jerk: tuple[float, ...]
    violations: tuple[Violation, ...] = ()
    path_deviation_deg: float | None = None
    positions_deg: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)

    @property
    def within_limits(self) -> bool:
        return not self.violations

    @property
    def problems(self) -> list[str]:
        out = [str(v) for v in self.violations]
        if not self.times_ok:
            out.append(f"times: {self.time_problem}")
        if self.crc_ok is False:
            out.append("CRC does not match the records")
        if not self.joints_ok:
            out.append("NUM_ROB_JOINTS does not match the record columns")
        return out

    @property
    def ok(self) -> bool:
        return not self.problems


def differences(q: np.ndarray, h: float = H_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity, acceleration, jerk of records padded with rest (3 copies at each end)."""
    q = np.asarray(q, dtype=float)
    padded = np.concatenate([np.repeat(q[:1], PAD, axis=0), q, np.repeat(q[-1:], PAD, axis=0)])
    v = np.diff(padded, axis=0) / h
    a = np.diff(v, axis=0) / h
    j = np.diff(a, axis=0) / h
    return v, a, j


def limit_violations(q: np.ndarray, limits: Limits, h: float = H_S,
                     rel_tol: float = REL_TOL) -> list[Violation]:
    """The worst excess per quantity and joint (none when every difference is within limits)."""
    out = []
    for name, arr, lim in zip(("velocity", "acceleration", "jerk"), differences(q, h),
                              (limits.velocity, limits.acceleration, limits.jerk), strict=True):
        lim_arr = np.asarray(lim, dtype=float)
        if lim_arr.shape != (arr.shape[1],):
            raise ValueError(f"{name} limits for {lim_arr.size} joints, the file has "
                             f"{arr.shape[1]}")
        excess = np.abs(arr) - lim_arr * (1 + rel_tol)
        for jnt in range(arr.shape[1]):
            k = int(np.argmax(excess[:, jnt]))
            if excess[k, jnt] > 0:
                out.append(Violation(name, jnt + 1, k, float(arr[k, jnt]), float(lim_arr[jnt])))
    return out


def _simplify(polyline: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """The same polyline with repeated points and (within ``tol`` degrees) collinear interior
    points dropped: a PTP move is a straight line in joint space, so a recorded cycle of
    thousands of postures becomes about one segment per move. Every dropped point lies within
    ``tol`` of the segment that replaces it, so distances to the polyline change by at most
    ``tol``."""
    p = np.asarray(polyline, dtype=float)
    if len(p) < 2:
        return p
    moved = np.ones(len(p), dtype=bool)
    moved[1:] = np.abs(np.diff(p, axis=0)).max(axis=1) > 0
    p = p[moved]
    if len(p) <= 2:
        return p
    out = [0]
    first = 1  # first point dropped since the anchor out[-1]
    for i in range(1, len(p) - 1):
        # Drop p[first..i] if they all lie on the segment anchor -> p[i + 1].
        anchor = p[out[-1]]
        seg = p[i + 1] - anchor
        n2 = float(seg @ seg)
        pending = p[first:i + 1] - anchor
        s = pending @ seg / n2 if n2 > 0 else np.zeros(len(pending))
        off = np.linalg.norm(pending - s[:, None] * seg[None, :], axis=1)
        if n2 > 0 and (s >= 0).all() and (s <= 1).all() and (off <= tol).all():
            continue
        out.append(i)
        first = i + 1
    out.append(len(p) - 1)
    return p[out]


def path_deviation_deg(original: np.ndarray, output: np.ndarray, chunk: int = 2048) -> float:
    """Largest Euclidean distance (degrees, over joints) from a posture of ``output`` to the
    polyline through the postures of ``original`` (brute force over every segment)."""
    out = np.asarray(output, dtype=float)
    ref = _simplify(np.asarray(original, dtype=float))
    if len(out) == 0:
        return 0.0
    if len(ref) == 1:
        return float(np.linalg.norm(out - ref[0], axis=1).max())
    a = ref[:-1]
    ab = ref[1:] - a
    ab2 = (ab**2).sum(axis=1)
    ab2 = np.where(ab2 > 0, ab2, 1.0)
    worst = 0.0
    rows = max(1, chunk * 64 // max(len(a), 1))
    for lo in range(0, len(out), rows):
        p = out[lo:lo + rows]
        ap = p[:, None, :] - a[None, :, :]
        s = np.clip((ap * ab[None]).sum(axis=2) / ab2[None], 0.0, 1.0)
        d = np.linalg.norm(ap - s[:, :, None] * ab[None], axis=2).min(axis=1)
        worst = max(worst, float(d.max()))
    return worst


def check_records(emi: EmiRecords, limits: Limits, original: np.ndarray | None = None,
                  h: float = H_S, rel_tol: float = REL_TOL) -> Findings:
    q = emi.positions_deg
    times_ok, problem = True, None
    step = Decimal(str(h))
    if emi.times[0] != 0:
        times_ok, problem = False, f"first time is {emi.times[0]}, not 0"
    else:
        for i in range(1, len(emi.times)):
            if emi.times[i] - emi.times[i - 1] != step:
                times_ok = False
                problem = (f"record {i}: t = {emi.times[i]} follows {emi.times[i - 1]} "
                           f"(step {emi.times[i] - emi.times[i - 1]}, not {step})")
                break
    crc_ok = None
    if "CRC" in emi.header:
        try:
            crc_ok = int(emi.header["CRC"]) == emi_crc(emi.body)
        except ValueError:
            crc_ok = False
    joints_ok = True
    if "NUM_ROB_JOINTS" in emi.header:
        try:
            joints_ok = int(emi.header["NUM_ROB_JOINTS"]) == q.shape[1]
        except ValueError:
            joints_ok = False
    v, a, j = differences(q, h)
    return Findings(
        records=len(q),
        duration_s=(len(q) - 1) * h,
        times_ok=times_ok,
        time_problem=problem,
        crc_ok=crc_ok,
        joints_ok=joints_ok,
        max_abs_velocity=tuple(float(x) for x in np.abs(v).max(axis=0)),
        max_abs_acceleration=tuple(float(x) for x in np.abs(a).max(axis=0)),
        max_abs_jerk=tuple(float(x) for x in np.abs(j).max(axis=0)),
        violations=tuple(limit_violations(q, limits, h, rel_tol)),
        path_deviation_deg=None if original is None else path_deviation_deg(original, q),
        positions_deg=q,
    )


def check_emi(path: str | Path, limits: Limits, original: np.ndarray | None = None,
              h: float = H_S, rel_tol: float = REL_TOL) -> Findings:
    """Check the EMI file at ``path`` (see the module docstring)."""
    text = Path(path).read_text(encoding="ascii")
    return check_records(parse_emi(text), limits, original, h, rel_tol)


def uniform_limits(n_joints: int, velocity: float, acceleration: float, jerk: float) -> Limits:
    return Limits([velocity] * n_joints, [acceleration] * n_joints, [jerk] * n_joints)


LAB_LIMITS = uniform_limits(6, 200.0, 2000.0, 15000.0)
"""The lab optimiser's limits on every joint (BRIEF.md §3)."""
