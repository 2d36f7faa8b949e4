"""KUKA logger files: reading, the thesis's grooming, currents kept, writer, errors with lines."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellplan.errors import FormatError
from cellplan.io import logger
from cellplan.trajectory import Trajectory


def log_text(angles: np.ndarray, currents: np.ndarray | None = None, t0_ms: int = 480,
             sep: str = " ") -> str:
    n = len(angles)
    cur = currents if currents is not None else np.arange(n * 6).reshape(n, 6) % 17 - 8.0
    lines = []
    for k in range(n):
        vals = [*(f"{c:g}" for c in cur[k]), *(f"{a:g}" for a in angles[k]), str(t0_ms + 12 * k)]
        lines.append(sep.join(vals))
    return "\n".join(lines) + "\n"


def recorded(lead: int, motion: np.ndarray, tail: int) -> np.ndarray:
    """A log: ``lead`` samples at rest before the motion, ``tail`` samples at rest after."""
    return np.vstack([np.repeat(motion[:1], lead, axis=0), motion,
                      np.repeat(motion[-1:], tail, axis=0)])


MOTION = np.column_stack([np.linspace(-180, -170, 11), *[np.full(11, v) for v in
                                                         (-90, 90, 0, -90, 0)]])


def test_grooming_trims_the_lead_in_and_cuts_after_three_equal_samples() -> None:
    q = recorded(7, MOTION, 20)
    f = logger.loads(log_text(q), name="run.log")
    t = f.trajectory
    # Keep the last rest sample before the motion, the motion, and 3 equal samples at the end
    # (the motion's last posture and two copies).
    assert f.first_record == 7  # the motion's first sample: the last one at the start posture
    np.testing.assert_array_equal(t.positions_deg[0], MOTION[0])
    assert not np.array_equal(t.positions_deg[1], MOTION[0])
    np.testing.assert_array_equal(t.positions_deg[-3:], np.repeat(MOTION[-1:], 3, axis=0))
    assert not np.array_equal(t.positions_deg[-4], MOTION[-1])
    assert t.n_records == len(MOTION) + 2
    np.testing.assert_allclose(t.times_s, np.arange(t.n_records) * 0.012)
    assert f.n_records_in_file == len(q)


def test_grooming_keeps_the_currents_aligned_with_the_angles() -> None:
    q = recorded(5, MOTION, 9)
    cur = np.arange(len(q) * 6, dtype=float).reshape(len(q), 6)
    t = logger.loads(log_text(q, cur)).trajectory
    assert t.currents_pct is not None
    start = logger.groom(q).start
    np.testing.assert_array_equal(t.currents_pct, cur[start : start + t.n_records])


def test_grooming_keeps_standstills_inside_the_cycle() -> None:
    back = MOTION[::-1]
    q = recorded(4, np.vstack([MOTION, np.repeat(MOTION[-1:], 30, axis=0), back]), 10)
    t = logger.loads(log_text(q)).trajectory
    assert t.n_records == len(MOTION) + 30 + len(back) + 2
    np.testing.assert_array_equal(t.positions_deg[-1], back[-1])


def test_grooming_a_log_that_ends_before_three_equal_samples_keeps_everything() -> None:
    q = recorded(3, MOTION, 1)
    t = logger.loads(log_text(q)).trajectory
    np.testing.assert_array_equal(t.positions_deg[-1], MOTION[-1])
    assert t.n_records == len(MOTION) + 1


def test_a_log_that_never_moves_grooms_to_one_record() -> None:
    q = np.repeat(MOTION[:1], 12, axis=0)
    assert logger.loads(log_text(q)).trajectory.n_records == 1
    assert logger.loads(log_text(q), groomed=False).trajectory.n_records == 12


def test_grooming_tolerates_print_noise() -> None:
    q = recorded(6, MOTION, 8)
    q[:6, 1] += np.array([1, -1, 1, -1, 1, -1]) * 2e-4  # encoder noise on the lead-in
    assert logger.groom(q) == slice(6, 6 + len(MOTION) + 2)


def test_header_comments_and_separators() -> None:
    q = recorded(2, MOTION, 4)
    text = "# KUKA logger, R30\ncur1 cur2 cur3 cur4 cur5 cur6 a1 a2 a3 a4 a5 a6 t_ms\n\n"
    for sep in (" ", "\t", ", ", ";"):
        t = logger.loads(text + log_text(q, sep=sep)).trajectory
        assert t.n_records == len(MOTION) + 2


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 30), st.integers(0, 2**32 - 1))
def test_property_write_read_is_exact(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = np.round(np.cumsum(rng.uniform(-2, 2, (n, 6)), axis=0), 6)
    cur = np.round(rng.uniform(-100, 100, (n, 6)), 6)
    traj = Trajectory.on_grid(q)
    traj = Trajectory(traj.times_s, q, cur)
    back = logger.loads(logger.dumps(traj), groomed=False).trajectory
    np.testing.assert_array_equal(back.positions_deg, q)
    np.testing.assert_array_equal(back.currents_pct, cur)
    np.testing.assert_allclose(back.times_s, traj.times_s, atol=1e-12)


def test_written_file_with_header_reads_back(tmp_path: Path) -> None:
    traj = Trajectory.on_grid(recorded(0, MOTION, 2))  # already groomed
    path = tmp_path / "x.log"
    logger.write(path, traj, header=True)
    first = path.read_text().splitlines()[0]
    assert first.startswith("current1_pct\t") and first.endswith("time_ms")
    back = logger.read(path).trajectory
    np.testing.assert_array_equal(back.positions_deg, traj.positions_deg)
    np.testing.assert_array_equal(back.currents_pct, np.zeros_like(traj.positions_deg))


def good_lines() -> list[str]:
    return log_text(recorded(2, MOTION, 4)).splitlines()


def edited(line: int, text: str | None) -> str:
    lines = good_lines()
    if text is None:
        del lines[line - 1]
    else:
        lines[line - 1] = text
    return "\n".join(lines) + "\n"


def row(angles: list[float], t_ms: float, currents: str = "1 2 3 4 5 6") -> str:
    return f"{currents} {' '.join(str(a) for a in angles)} {t_ms:g}"


A0 = [-180, -90, 90, 0, -90, 0]


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        (edited(3, "1 2 3 4 5 6 -180 -90 90 0 -90 504"), 3, "12 columns, expected 13"),
        (edited(3, row(A0, 504) + " 7"), 3, "14 columns, expected 13"),
        (edited(3, row(A0, 504, "1 2 x 4 5 6")), 3, "column 3 is 'x', not a number"),
        (edited(3, row([-180, "nan", 90, 0, -90, 0], 504)), 3, "NaN"),  # type: ignore[list-item]
        (edited(3, row(A0, 480)), 3, "does not increase"),
        (edited(3, row(A0, 505)), 3, "off the 12 ms grid"),
        (edited(3, None), 3, "off the 12 ms grid"),
        (edited(4, row([-158, -90, 90, 0, -90, 0], 516)), 4, "joint 1 jumps"),
        ("", 1, "the file is empty"),
        ("# only a comment\na b c\n", 1, "no samples"),
    ],
)
def test_malformed_input_names_file_and_line(text: str, line: int, message: str) -> None:
    with pytest.raises(FormatError) as info:
        logger.loads(text, name="logs/run1.log")
    err = info.value
    assert (err.file, err.line) == ("logs/run1.log", line)
    assert message in err.message
    assert str(err).startswith(f"logs/run1.log:{line}: ")


def test_read_from_a_file(write_file: Callable[[str, str], Path]) -> None:
    path = write_file("r.log", log_text(recorded(3, MOTION, 6)))
    f = logger.read(path)
    assert f.trajectory.source == str(path)
    with pytest.raises(FormatError, match="file not found"):
        logger.read(path.with_name("missing.log"))
