"""CSV/TSV traces: column recognition, configured columns, delimiters, time units, errors."""

from __future__ import annotations

import numpy as np
import pytest

from cellplan.errors import FormatError
from cellplan.io import trace
from cellplan.model import TraceColumns

Q = np.column_stack([np.linspace(10, 12, 9), np.linspace(-90, -88, 9),
                     *[np.full(9, v) for v in (90.0, 0.0, -90.0, 5.0)]])
"""A short motion that starts and ends without lead-in (grooming keeps it whole)."""
Q_GROOMED = np.vstack([Q, Q[-1:], Q[-1:]])


def table(names: list[str], cols: list[np.ndarray], sep: str, pre: str = "") -> str:
    lines = [sep.join(names)]
    for k in range(len(cols[0])):
        lines.append(sep.join(f"{c[k]:g}" for c in cols))
    return pre + "\n".join(lines) + "\n"


def with_rest(q: np.ndarray) -> np.ndarray:
    return np.vstack([q, q[-1:], q[-1:]])


def test_kuka_trace_export_is_recognised() -> None:
    q = with_rest(Q)
    cur = np.arange(q.size, dtype=float).reshape(q.shape)
    names = ["Sample", "Time [ms]", *(f"AxisPos_CmdIpo{i}" for i in range(1, 7)),
             *(f"CurrAct{i}" for i in range(1, 7))]
    n = len(q)
    cols = [np.arange(n), np.arange(n) * 12.0, *q.T, *cur.T]
    f = trace.loads(table(names, cols, "\t"))
    assert f.delimiter == "\t"
    assert f.columns.positions == [f"AxisPos_CmdIpo{i}" for i in range(1, 7)]
    assert f.columns.currents == [f"CurrAct{i}" for i in range(1, 7)]
    assert (f.columns.time, f.columns.time_unit) == ("Time [ms]", "ms")
    np.testing.assert_array_equal(f.trajectory.positions_deg, q)
    np.testing.assert_array_equal(f.trajectory.currents_pct, cur)


def test_spreadsheet_style_csv_in_seconds() -> None:
    q = with_rest(Q)
    names = ["Time", *(f"Axis {i}" for i in range(1, 7))]
    t = 3.0 + np.arange(len(q)) * 0.012
    f = trace.loads(table(names, [t, *q.T], ","), name="t.csv")
    assert f.delimiter == ","
    assert f.columns.time_unit == "s"
    assert f.trajectory.currents_pct is None
    np.testing.assert_array_equal(f.trajectory.positions_deg, q)
    np.testing.assert_allclose(f.trajectory.times_s, np.arange(len(q)) * 0.012)


@pytest.mark.parametrize(("prefix", "sep"), [("A", " "), ("J", "  "), ("q", "\t"),
                                             ("Joint ", ","), ("joint_", ";")])
def test_other_common_names_and_no_time_column(prefix: str, sep: str) -> None:
    names = [f"{prefix}{i}" for i in range(1, 7)]
    f = trace.loads(table(names, list(with_rest(Q).T), sep))
    assert f.columns.time is None
    np.testing.assert_array_equal(f.trajectory.positions_deg, with_rest(Q))


def test_configured_columns_in_any_order() -> None:
    q = with_rest(Q)
    names = ["ms", "w6", "w5", "w4", "w3", "w2", "w1", "status"]
    n = len(q)
    text = table(names, [np.arange(n) * 12.0, *q.T[::-1], np.zeros(n)], ";")
    text = text.replace(".", ",")  # decimal commas, as German spreadsheets write them
    cols = TraceColumns(time="ms", time_unit="ms", positions=["w1", "w2", "w3", "w4", "w5", "w6"])
    f = trace.loads(text, cols)
    np.testing.assert_array_equal(f.trajectory.positions_deg, q)


def test_comment_lines_are_skipped() -> None:
    pre = "# exported by WorkVisual\n% second comment\n// third\n"
    names = ["t", *(f"A{i}" for i in range(1, 7))]
    q = with_rest(Q)
    text = table(names, [np.arange(len(q)) * 0.012, *q.T], ",", pre)
    text = text.replace("\n2,", "\n# a comment between records\n2,", 1)
    np.testing.assert_array_equal(trace.loads(text).trajectory.positions_deg, q)


def test_a_faster_trace_is_decimated_to_the_12_ms_grid() -> None:
    fine = np.repeat(with_rest(Q), 3, axis=0)[: 3 * (len(Q) + 2) - 2]  # 4 ms samples
    names = ["Time_ms", *(f"Axis{i}" for i in range(1, 7))]
    f = trace.loads(table(names, [np.arange(len(fine)) * 4.0, *fine.T], ","))
    np.testing.assert_array_equal(f.trajectory.positions_deg, with_rest(Q))


def test_grooming_trims_a_trace_like_a_log() -> None:
    q = np.vstack([np.repeat(Q[:1], 5, axis=0), Q, np.repeat(Q[-1:], 9, axis=0)])
    names = [f"A{i}" for i in range(1, 7)]
    f = trace.loads(table(names, list(q.T), ","))
    np.testing.assert_array_equal(f.trajectory.positions_deg, Q_GROOMED)
    assert trace.loads(table(names, list(q.T), ","), groomed=False).trajectory.n_records == len(q)


GOOD = table(["Time", *(f"Axis {i}" for i in range(1, 7))],
             [np.arange(len(Q)) * 0.012, *Q.T], ",").splitlines()


def edited(line: int, text: str) -> str:
    lines = list(GOOD)
    lines[line - 1] = text
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        (edited(4, "0.024,10.5,-89.5,90,0,-90"), 4, "6 columns, but the header (line 1) names 7"),
        (edited(4, "0.024,10.5,x,90,0,-90,5"), 4, "column 'Axis 2' is 'x', not a number"),
        (edited(4, "0.024,10.5,-89.5,NaN,0,-90,5"), 4, "column 'Axis 3' is 'NaN'"),
        (edited(4, "0.012,10.5,-89.5,90,0,-90,5"), 4, "does not increase"),
        (edited(4, "0.025,10.5,-89.5,90,0,-90,5"), 4, "off the 12 ms grid"),
        (edited(4, "0.024,30.5,-89.5,90,0,-90,5"), 4, "joint 1 jumps"),
        (edited(1, "Time,B1,B2,B3,B4,B5,B6"), 1, "cannot tell which columns"),
        (edited(1, "Time,A1,A1,A3,A4,A5,A6"), 1, "column 'A1' appears twice"),
        (GOOD[0] + "\n", 1, "no records after the header"),
        ("", 1, "the file is empty"),
        ("# just a comment\n", 1, "the file is empty"),
    ],
)
def test_malformed_input_names_file_and_line(text: str, line: int, message: str) -> None:
    with pytest.raises(FormatError) as info:
        trace.loads(text, name="traces/r1.csv")
    err = info.value
    assert (err.file, err.line) == ("traces/r1.csv", line)
    assert message in err.message


def test_a_sample_period_that_does_not_divide_12_ms() -> None:
    names = ["Time_ms", *(f"Axis{i}" for i in range(1, 7))]
    text = table(names, [np.arange(len(Q)) * 5.0, *Q.T], ",")
    with pytest.raises(FormatError, match="5 ms apart") as info:
        trace.loads(text)
    assert info.value.line == 3


def test_configured_columns_must_exist() -> None:
    with pytest.raises(FormatError, match="no column 'Angle1'") as info:
        trace.loads("\n".join(GOOD), TraceColumns(positions=[f"Angle{i}" for i in range(1, 7)]))
    assert info.value.line == 1
    with pytest.raises(FormatError, match="names 2 columns, the robot has 6"):
        trace.loads("\n".join(GOOD), TraceColumns(positions=["Axis 1", "Axis 2"]))
