"""EMI path tables: the CRC, the tolerant reader, the exact writer, errors with file and line."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellplan.errors import FormatError
from cellplan.io import emi


def crc_bitwise(data: bytes) -> int:
    """CRC-32 bit by bit (reflected polynomial 0xEDB88320, start 0xFFFFFFFF, no final XOR)."""
    reg = 0xFFFFFFFF
    for byte in data:
        reg ^= byte
        for _ in range(8):
            reg = (reg >> 1) ^ 0xEDB88320 if reg & 1 else reg >> 1
    return reg


SMALL = """[HEADER]
GEAR_NOMINAL_VEL = 1.0
NUM_ROB_JOINTS = 6
CRC = {crc}
[RECORDS]
0 -160 0 0 0 -90 0
0.012 -160 -0.0034009 0.0034009 0 -90 0
0.024 -160 -0.01 0.01 0 -90 0
[END]
"""
SMALL_BODY = (
    "0 -160 0 0 0 -90 0\n0.012 -160 -0.0034009 0.0034009 0 -90 0\n0.024 -160 -0.01 0.01 0 -90 0\n"
)


def small(crc: int | None = None) -> str:
    return SMALL.format(crc=emi.crc(SMALL_BODY) if crc is None else crc)


# --- CRC -------------------------------------------------------------------------------------


def test_crc_is_the_jamcrc_variant_of_crc32() -> None:
    # The CRC catalogue's check value of CRC-32/JAMCRC (CRC-32 without the final XOR).
    assert emi.crc("123456789") == 0x340BC6D9


def test_crc_of_a_known_body() -> None:
    body = "0 -160 0 0 0 -90 0\n"
    assert emi.crc(body) == 261716925
    assert emi.crc(body) == crc_bitwise(b"0-160000-900")


def test_crc_ignores_whitespace_layout() -> None:
    spaced = "  0\t-160  0 0 0 -90 0\r\n0.012 -160 -0.0034009 0.0034009 0 -90 0\n"
    compact = "0 -160 0 0 0 -90 0\n0.012 -160 -0.0034009 0.0034009 0 -90 0"
    assert emi.crc(spaced) == emi.crc(compact) == 3124347191


@given(st.text(alphabet="0123456789.- \t\n", max_size=200))
def test_crc_matches_a_bitwise_implementation(body: str) -> None:
    assert emi.crc(body) == crc_bitwise(b"".join(body.encode().split()))


def test_written_crc_verifies() -> None:
    f = emi.loads(small())
    assert f.crc_ok
    text = emi.dumps(f.trajectory)
    assert emi.loads(text).crc_ok


# --- reading ---------------------------------------------------------------------------------


def test_reads_the_small_example() -> None:
    f = emi.loads(small(), name="x.emi")
    t = f.trajectory
    assert t.n_records == 3 and t.n_joints == 6
    np.testing.assert_allclose(t.times_s, [0, 0.012, 0.024])
    assert t.positions_deg[1, 1] == -0.0034009
    assert f.header["NUM_ROB_JOINTS"] == "6"


def test_stale_crc_warns_and_still_reads() -> None:
    with pytest.warns(emi.CrcMismatchWarning, match=r"x.emi:4: CRC 12345"):
        f = emi.loads(small(12345), name="x.emi")
    assert not f.crc_ok
    assert f.trajectory.n_records == 3


def test_tolerant_of_the_variants_found_in_the_wild() -> None:
    text = (
        "[HEADER]\r\n GEAR_NOMINAL_VEL = 1.000000\r\n\r\n[RECORDS]\r\n"
        "\t5.000  1.000000 2\r\n  5.012\t1.5   2.5  \r\n5.024 2 3\r\n"
    )
    t = emi.loads(text).trajectory  # no NUM_ROB_JOINTS, no CRC, no [END], CRLF, offset times
    np.testing.assert_allclose(t.times_s, [0, 0.012, 0.024], atol=1e-12)
    np.testing.assert_array_equal(t.positions_deg, [[1, 2], [1.5, 2.5], [2, 3]])


def test_reads_the_real_r30_file(areus_dir: Path) -> None:
    with pytest.warns(emi.CrcMismatchWarning):
        f = emi.read(areus_dir / "R30_original.emi")
    assert not f.crc_ok  # the lab's files carry stale CRCs
    assert f.trajectory.n_records == 3290
    assert f.trajectory.duration_s == pytest.approx(39.468)
    np.testing.assert_array_equal(f.trajectory.positions_deg[0], [-10, -130, 79.9999, 160, 25, 20])


@pytest.mark.parametrize("name", ["R30_original.emi", "R30_optimized.emi"])
def test_real_files_round_trip_exactly(areus_dir: Path, name: str, tmp_path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", emi.CrcMismatchWarning)
        original = emi.read(areus_dir / name).trajectory
    out = tmp_path / name
    emi.write(out, original)
    again = emi.read(out)  # filterwarnings=error: a wrong CRC here would fail the test
    assert again.crc_ok
    np.testing.assert_array_equal(again.trajectory.positions_deg, original.positions_deg)
    np.testing.assert_allclose(again.trajectory.times_s, original.times_s, atol=1e-9)
    assert emi.dumps(again.trajectory) == out.read_text()


# --- writing ---------------------------------------------------------------------------------


def test_writer_output_is_exact_and_deterministic() -> None:
    from cellplan.trajectory import Trajectory

    traj = Trajectory(np.array([0.0, 0.0121, 0.03]), np.array([[1.0, -0.0], [1.25, 2.0000004],
                                                                 [1.5, -3.1234567]]))
    text = emi.dumps(traj)
    body = "0 1 0\n0.012 1.25 2\n0.024 1.5 -3.123457\n"
    assert text == (
        "[HEADER]\nGEAR_NOMINAL_VEL = 1\nNUM_ROB_JOINTS = 2\n"
        f"CRC = {emi.crc(body)}\n[RECORDS]\n{body}[END]\n"
    )


decimal6 = st.integers(-350_000_000, 350_000_000).map(lambda k: k / 1e6)


@st.composite
def trajectories(draw: st.DrawFn) -> np.ndarray:
    n_joints = draw(st.integers(1, 7))
    n = draw(st.integers(1, 40))
    start = draw(st.lists(decimal6, min_size=n_joints, max_size=n_joints))
    steps = draw(st.lists(st.lists(st.integers(-9_000_000, 9_000_000), min_size=n_joints,
                                   max_size=n_joints), min_size=n - 1, max_size=n - 1))
    k = np.round(np.array(start) * 1e6).astype(np.int64)
    rows = [k]
    for s in steps:
        rows.append(rows[-1] + np.array(s, dtype=np.int64))
    return np.array(rows, dtype=np.int64) / 1e6


@settings(max_examples=60, deadline=None)
@given(trajectories())
def test_property_write_read_write_is_exact(q: np.ndarray) -> None:
    from cellplan.trajectory import Trajectory

    text = emi.dumps(Trajectory.on_grid(q))
    back = emi.loads(text)
    assert back.crc_ok
    np.testing.assert_array_equal(back.trajectory.positions_deg, q)
    np.testing.assert_allclose(back.trajectory.times_s, np.arange(len(q)) * 0.012, atol=1e-12)
    assert emi.dumps(back.trajectory) == text


# --- malformed input: every problem names the file and the line ------------------------------

GOOD = ["[HEADER]", "GEAR_NOMINAL_VEL = 1", "[RECORDS]", "0 1 2", "0.012 1.1 2", "0.024 1.2 2"]


def edited(line: int, text: str | None) -> str:
    """GOOD with line ``line`` (1-based) replaced (``None``: removed) or appended past the end."""
    lines = list(GOOD)
    if line > len(lines):
        lines.append(text or "")
    elif text is None:
        del lines[line - 1]
    else:
        lines[line - 1] = text
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        (edited(5, "0.012 1.1"), 5, "2 numbers, expected 3"),
        (edited(5, "0.012 1.1 2 3"), 5, "4 numbers, expected 3"),
        (edited(5, "0.012 abc 2"), 5, "column 2 is 'abc', not a number"),
        (edited(5, "0.012 1,1 2"), 5, "not a number"),
        (edited(5, "0.012 nan 2"), 5, "NaN"),
        (edited(5, "0.012 1.1 inf"), 5, "NaN or infinite"),
        (edited(6, "0.006 1.2 2"), 6, "does not increase"),
        (edited(6, "0.012 1.2 2"), 6, "does not increase"),
        (edited(6, "0.030 1.2 2"), 6, "off the 12 ms grid"),
        (edited(5, None), 5, "off the 12 ms grid"),
        (edited(6, "0.024 31.2 2"), 6, "joint 1 jumps +30.100°"),
        (edited(2, "GEAR_NOMINAL_VEL 1"), 2, "not KEY = VALUE"),
        (edited(7, "[END]") + "0.036 1 2\n", 8, "text after [END]"),
        ("0 1 2\n", 1, "before [HEADER] or [RECORDS]"),
        ("[HEADER]\nNUM_ROB_JOINTS = 3\n[RECORDS]\n0 1 2\n", 2, "NUM_ROB_JOINTS = 3"),
        ("[HEADER]\nGEAR_NOMINAL_VEL = 1\n[RECORDS]\n\n[END]\n", 5, "no records"),
        ("", 1, "the file is empty"),
        ("\n  \n", 1, "the file is empty"),
        ("[HEADER]\n[RECORDS]\n5\n", 3, "needs a time and at least one joint"),
    ],
)
def test_malformed_input_names_file_and_line(text: str, line: int, message: str) -> None:
    with pytest.raises(FormatError) as info:
        emi.loads(text, name="cell/r1.emi")
    err = info.value
    assert err.file == "cell/r1.emi"
    assert err.line == line
    assert message in err.message
    assert str(err).startswith(f"cell/r1.emi:{line}: ")


def test_missing_and_binary_files(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="file not found"):
        emi.read(tmp_path / "nope.emi")
    p = tmp_path / "bin.emi"
    p.write_bytes(b"[HEADER]\n\xff\xfe\x00")
    with pytest.raises(FormatError) as info:
        emi.read(p)
    assert info.value.line == 2 and "expected a EMI text file" in info.value.message


def test_jump_limit_is_configurable() -> None:
    text = edited(6, "0.024 4.2 2")
    emi.loads(text)  # 3.1° per step: a fast joint, accepted by default
    with pytest.raises(FormatError, match="max 2° per step") as info:
        emi.loads(text, max_step_deg=2.0)
    assert info.value.line == 6
