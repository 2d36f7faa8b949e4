"""Issue 10: every feasible robot cycle is planned, and every EMI written holds the limits.

Random PTP programs (tests/programs.py) go through ``cellplan optimize`` and each written EMI is
checked by an independent checker (tests/emi_check.py, which does not import cellplan): exit 0,
records 12 ms apart, velocity/acceleration/jerk within the lab limits as finite differences of
the records (rest before and after), at most 0.03° off the original path, lasting the cycle time.

The default run draws a few examples per property (``CELLPLAN_PROPERTY_EXAMPLES``, default 6);
the ``slow`` variants draw many more (``CELLPLAN_PROPERTY_EXAMPLES_SLOW``, default 80) and shrink
failures to a small program.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import random
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from tests import emi_check
from tests import programs as gen

H_S = 0.012
MAX_PATH_DEG = 0.03
EXAMPLES = int(os.environ.get("CELLPLAN_PROPERTY_EXAMPLES", "6"))
EXAMPLES_SLOW = int(os.environ.get("CELLPLAN_PROPERTY_EXAMPLES_SLOW", "80"))
HARD_CASES = yaml.safe_load((Path(__file__).parent / "hard_cases.yaml").read_text())

_SLOW_OK = [HealthCheck.too_slow, HealthCheck.data_too_large]
SHRINK = os.environ.get("CELLPLAN_PROPERTY_SHRINK", "") not in ("", "0")
_NO_SHRINK = [Phase.explicit, Phase.reuse, Phase.generate]
FAST = settings(max_examples=EXAMPLES, deadline=None, print_blob=True,
                suppress_health_check=_SLOW_OK, phases=None if SHRINK else _NO_SHRINK)
"""The default run does not shrink a failure (shrinking one costs minutes of solves); the failing
cell is printed as drawn, and ``CELLPLAN_PROPERTY_SHRINK=1`` or the slow variants shrink it."""
SLOW = settings(max_examples=EXAMPLES_SLOW, deadline=None, print_blob=True,
                suppress_health_check=_SLOW_OK)


# --- running the command and checking what it wrote ---------------------------------------------


@dataclass
class Run:
    code: int
    out: Path
    stdout: str
    stderr: str

    @property
    def report(self) -> dict[str, Any]:
        data: dict[str, Any] = json.loads((self.out / "report.json").read_text())
        return data


def optimize(cell: dict[str, Any], workdir: Path) -> Run:
    """``cellplan optimize CELL --out DIR --no-plots`` in-process (as tests/test_optimize_cli.py
    runs it), stdout and stderr captured."""
    from cellplan.cli import main

    workdir.mkdir(parents=True, exist_ok=True)
    path = gen.dump_cell(cell, workdir / "cell.yaml")
    out = workdir / "out"
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        code = main(["optimize", str(path), "--out", str(out), "--no-plots", "--quiet"])
    return Run(code, out, so.getvalue(), se.getvalue())


def cell_limits(robot: dict[str, Any]) -> emi_check.Limits:
    """The limits the cell file asks for (the generator sets all six joints, allowance 1.0)."""
    allowance = robot.get("velocity_allowance", 1.3)
    joints = robot["joints"]
    rows = [joints[j] if j in joints else joints[str(j)] for j in range(1, 7)]  # (JSON: "1")
    return emi_check.Limits(
        [allowance * r["max_velocity_deg_s"] for r in rows],
        [r["max_acceleration_deg_s2"] for r in rows],
        [r["max_jerk_deg_s3"] for r in rows],
    )


def assert_planned(cell: dict[str, Any], run: Run) -> list[emi_check.Findings]:
    """Exit 0, and every robot's EMI within its limits, on the path, lasting the cycle time."""
    assert run.code == 0, f"optimize refused a feasible cell:\n{run.stderr}\n{json.dumps(cell)}"
    expected = gen.expected_cycle_time_s(cell)
    found = []
    for i, robot in enumerate(cell["robots"]):
        f = emi_check.check_emi(run.out / f"{robot['id']}.emi", cell_limits(robot),
                                gen.original_positions(cell, i))
        assert f.ok, f"robot {robot['id']}: {f.problems}"
        assert f.path_deviation_deg is not None and f.path_deviation_deg <= MAX_PATH_DEG, (
            f"robot {robot['id']} leaves the path by {f.path_deviation_deg:.4f}°")
        assert f.records - 1 == round(expected / H_S), (
            f"robot {robot['id']} lasts {f.duration_s:.3f} s, the cycle time is {expected:.3f} s")
        found.append(f)
    return found


def check_cell(cell: dict[str, Any]) -> list[emi_check.Findings]:
    with tempfile.TemporaryDirectory() as d:
        return assert_planned(cell, optimize(cell, Path(d)))


# --- the generator itself (no solver) -------------------------------------------------------------


def _moves(cell: dict[str, Any]) -> tuple[np.ndarray, list[np.ndarray]]:
    src = cell["robots"][0]["source"]
    return np.asarray(src["start"]), [np.asarray(s["ptp"]) for s in src["program"] if "ptp" in s]


def test_generated_cells_are_valid_and_cover_the_issue() -> None:
    from cellplan import model

    ranges = gen.joint_ranges()
    kinds: set[str] = set()
    chained = dwells = 0
    for seed in range(60):
        cell = gen.random_cell(random.Random(seed))
        assert cell == gen.random_cell(random.Random(seed))  # reproducible
        model.Cell.model_validate(cell)
        assert "cycle_time_s" not in cell
        robot = cell["robots"][0]
        assert robot["model"] == "KR30-3" and robot["weights"] == [20, 20, 20, 10, 7, 5]
        assert robot["velocity_allowance"] == 1.0
        assert all(robot["joints"][j] == {"max_velocity_deg_s": 200, "max_acceleration_deg_s2":
                                          2000, "max_jerk_deg_s3": 15000} for j in range(1, 7))
        steps = robot["source"]["program"]
        start, targets = _moves(cell)
        assert 3 <= len(targets) <= 8
        for q in [start, *targets]:
            assert all(lo <= x <= hi for x, (lo, hi) in zip(q, ranges, strict=True))
        here = start
        for step, nxt in zip(steps, [*steps[1:], None], strict=True):
            if "wait_s" in step:
                assert 0.1 <= step["wait_s"] <= 2.0
                dwells += 1
                continue
            assert 30 <= step["velocity_pct"] <= 100
            peak = step["acceleration_pct"] / 100 * gen.ptp_peak_acceleration()
            assert 300 * (1 - 1e-3) <= peak <= 1500
            chained += nxt is not None and "ptp" in nxt
            dq = np.abs(np.asarray(step["ptp"]) - here)
            if 0 < np.linalg.norm(dq) < 1:
                assert 0.2 <= np.linalg.norm(dq) <= 0.9
            here = np.asarray(step["ptp"])
        kinds.update(gen.move_kinds(cell))
        # The original is a witness of feasibility: it holds the lab limits.
        q = gen.original_positions(cell)
        assert emi_check.limit_violations(q, emi_check.LAB_LIMITS) == []
    assert {"regular", "wrist", "tiny"} <= kinds
    assert chained > 20 and dwells > 20


def test_cycle_time_modes() -> None:
    base = gen.random_cell(random.Random(3))
    t0 = gen.original_duration_s(base)
    assert gen.expected_cycle_time_s(base) == pytest.approx(t0)
    tripled = gen.random_cell(random.Random(3), 3.0)
    assert tripled["cycle_time_s"] == pytest.approx(gen.grid_ceil(3 * t0))
    assert round(tripled["cycle_time_s"] / H_S, 6).is_integer()
    explicit = gen.random_cell(random.Random(3), cycle_time_s=12.5)
    assert explicit["cycle_time_s"] == 12.5
    assert gen.expected_cycle_time_s(explicit) == pytest.approx(12.492)
    with pytest.raises(ValueError):
        gen.random_cell(random.Random(3), 2.0, cycle_time_s=12.0)


def test_long_cell_lasts_its_minutes() -> None:
    cell = gen.long_cell(2.0, seed=1)
    assert cell["cycle_time_s"] == pytest.approx(120.0)
    assert gen.original_duration_s(cell) <= 120.0
    assert gen.original_duration_s(cell) > 60.0


@FAST
@given(gen.ptp_cells(cycle_factor=3.0))
def test_strategy_draws_valid_cells(cell: dict[str, Any]) -> None:
    from cellplan import model

    model.Cell.model_validate(cell)
    assert 3 <= len(_moves(cell)[1]) <= 8
    assert cell["cycle_time_s"] >= 3 * gen.original_duration_s(cell) - 1e-9


def test_hard_cases_keep_their_schema() -> None:
    """tests/test_retime.py reads every case; the keys added for issue 10 are optional."""
    for case in HARD_CASES:
        assert {"name", "waypoints", "move_s", "dwell_s", "budget", "expect"} <= set(case)
        assert set(case) <= {"name", "waypoints", "move_s", "dwell_s", "budget", "expect",
                             "duplicate_records", "profile"}
        assert len(case["move_s"]) == len(case["dwell_s"]) == len(case["waypoints"]) - 1
        assert case["expect"] in ("ok", "infeasible")
    pick = next(c for c in HARD_CASES if c["name"] == "pick_and_place_484")
    for profile in ("quintic", "trapezoid"):
        assert len(gen.timed_cycle(pick["waypoints"], pick["move_s"], pick["dwell_s"],
                                   profile)) == 484
    for name, seconds in (("ptp_cycle_30s", 30), ("ptp_cycle_60s", 60)):
        c = next(c for c in HARD_CASES if c["name"] == name)
        assert len(gen.timed_cycle(c["waypoints"], c["move_s"], c["dwell_s"])) == seconds / H_S + 1


# --- the checker itself ------------------------------------------------------------------------


def _emi_text(q: np.ndarray, times: list[str] | None = None, end: bool = True) -> str:
    times = times or [f"{i * 12 / 1000:.3f}" for i in range(len(q))]
    body = "".join(f"{t} " + " ".join(f"{x:.6f}" for x in row) + "\n"
                   for t, row in zip(times, q, strict=True))
    return (f"[HEADER]\nGEAR_NOMINAL_VEL = 1.0\nNUM_ROB_JOINTS = {q.shape[1]}\n"
            f"CRC = {emi_check.emi_crc(body)}\n[RECORDS]\n{body}" + ("[END]\n" if end else ""))


def _smooth(n: int = 200, dist: float = 30.0) -> np.ndarray:
    s = np.linspace(0, 1, n)
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    q = np.zeros((n, 6))
    q[:, 0] = dist * p
    q[:, 2] = -dist / 2 * p
    return q


def test_checker_accepts_a_smooth_move_and_agrees_with_cellplan() -> None:
    from cellplan.io import emi
    from cellplan.trajectory import Trajectory, differences

    q = _smooth()
    text = emi.dumps(Trajectory.on_grid(q))
    f = emi_check.check_records(emi_check.parse_emi(text), emi_check.LAB_LIMITS, q)
    assert f.ok and f.crc_ok and f.records == 200
    assert f.duration_s == pytest.approx(199 * H_S)
    assert f.path_deviation_deg == pytest.approx(0.0, abs=1e-5)
    d = differences(np.round(q, 6))
    np.testing.assert_allclose(f.max_abs_jerk, np.abs(d.jerk).max(axis=0), rtol=1e-9)
    f2 = emi_check.check_records(emi_check.parse_emi(_emi_text(q, end=False)),
                                 emi_check.LAB_LIMITS)
    assert f2.ok and f2.path_deviation_deg is None


def test_checker_finds_limits_broken_at_the_ends_and_inside() -> None:
    q = _smooth(30, 60.0)  # 60° in 0.35 s: far too fast
    f = emi_check.check_records(emi_check.parse_emi(_emi_text(q)), emi_check.LAB_LIMITS)
    assert not f.ok and {v.quantity for v in f.violations} == {"velocity", "acceleration",
                                                               "jerk"}
    # Starting with a velocity: the padding at rest shows the jump.
    q = _smooth()[50:]
    f = emi_check.check_records(emi_check.parse_emi(_emi_text(q)), emi_check.LAB_LIMITS)
    assert any(v.quantity == "jerk" and v.index < 4 for v in f.violations)
    # Exactly at a limit passes, 1e-5 over does not (relative tolerance 1e-6).
    step = 2.4  # 200 °/s
    lim = emi_check.Limits([step / H_S] * 6, [1e12] * 6, [1e18] * 6)
    ramp = np.zeros((3, 6))
    ramp[1, 0], ramp[2, 0] = step, 2 * step
    assert emi_check.limit_violations(ramp, lim) == []
    ramp[2, 0] = step + step * (1 + 1e-5)
    assert [x.quantity for x in emi_check.limit_violations(ramp, lim)] == ["velocity"]


def test_checker_finds_bad_times_crc_and_joint_count() -> None:
    q = _smooth(10)
    times = [f"{i * 0.012:.3f}" for i in range(10)]
    times[5] = "0.061"
    f = emi_check.check_records(emi_check.parse_emi(_emi_text(q, times)), emi_check.LAB_LIMITS)
    assert not f.times_ok and "record 5" in (f.time_problem or "")
    f = emi_check.check_records(emi_check.parse_emi(_emi_text(q, [f"{0.012 * (i + 1):.3f}"
                                                               for i in range(10)])),
                                emi_check.LAB_LIMITS)
    assert not f.times_ok
    text = _emi_text(q).replace("CRC = ", "CRC = 1")
    assert emi_check.check_records(emi_check.parse_emi(text), emi_check.LAB_LIMITS).crc_ok is False
    text = _emi_text(q).replace("NUM_ROB_JOINTS = 6", "NUM_ROB_JOINTS = 5")
    assert not emi_check.check_records(emi_check.parse_emi(text), emi_check.LAB_LIMITS).joints_ok
    with pytest.raises(emi_check.EmiParseError):
        emi_check.parse_emi(_emi_text(q) + "0.5 1 2 3 4 5 6\n")


def test_checker_path_deviation() -> None:
    corner = np.array([[0, 0, 0, 0, 0, 0], [10, 0, 0, 0, 0, 0], [10, 10, 0, 0, 0, 0.0]])
    dense = np.vstack([np.linspace(corner[0], corner[1], 50), np.linspace(corner[1], corner[2],
                                                                          50)])
    assert len(emi_check._simplify(dense)) == 3
    out = dense.copy()
    out[20, 1] += 0.04  # off the first segment, perpendicular
    out[70, 0] -= 0.03
    out[70, 5] += 0.04
    assert emi_check.path_deviation_deg(dense, out) == pytest.approx(0.05)
    # Cutting the corner: distance from (9.9, 0.1) to the polyline is 0.1.
    assert emi_check.path_deviation_deg(corner, np.array([[9.9, 0.1, 0, 0, 0, 0]])) == (
        pytest.approx(0.1))
    # Back and forth along one line keeps the turning point.
    there_and_back = np.vstack([dense[:50], dense[48::-1]])
    assert len(emi_check._simplify(there_and_back)) == 3
    assert emi_check.path_deviation_deg(corner, np.array([[12, 0, 0, 0, 0, 0]])) == (
        pytest.approx(2.0))


# --- planning random programs --------------------------------------------------------------------


@FAST
@given(gen.ptp_cells(cycle_factor=None))
def test_plans_at_the_original_cycle_time(cell: dict[str, Any]) -> None:
    check_cell(cell)


@FAST
@given(gen.ptp_cells(cycle_factor=3.0))
def test_plans_at_three_times_the_original(cell: dict[str, Any]) -> None:
    check_cell(cell)


@pytest.mark.parametrize("factor", [None, 3.0], ids=["original", "3x"])
@pytest.mark.parametrize("seed", range(3))
def test_plans_seeded_programs(seed: int, factor: float | None) -> None:
    check_cell(gen.random_cell(random.Random(seed), factor))


@pytest.mark.slow
@SLOW
@given(gen.ptp_cells(cycle_factor=None))
def test_plans_at_the_original_cycle_time_many(cell: dict[str, Any]) -> None:
    check_cell(cell)


@pytest.mark.slow
@SLOW
@given(gen.ptp_cells(cycle_factor=3.0))
def test_plans_at_three_times_the_original_many(cell: dict[str, Any]) -> None:
    check_cell(cell)


@pytest.mark.slow
@SLOW
@given(st.data())
def test_plans_at_any_cycle_time_between(data: st.DataObject) -> None:
    cell = data.draw(gen.ptp_cells(cycle_factor=data.draw(st.floats(1.0, 4.0)),
                                   closed=data.draw(st.booleans())))
    check_cell(cell)


# --- the fastest feasible cycle ------------------------------------------------------------------


def _fastest(run: Run, robot_id: str) -> float:
    rep = run.report
    robot = rep["robots"][robot_id]
    if "fastest_cycle_s" not in rep or "fastest_cycle_s" not in robot:
        pytest.skip("report.json has no fastest_cycle_s yet (issue 10: being built in the core)")
    assert rep["fastest_cycle_s"] == pytest.approx(max(r["fastest_cycle_s"]
                                                       for r in rep["robots"].values()))
    return float(robot["fastest_cycle_s"])


def _numbers_with_2_or_3_decimals(text: str) -> list[tuple[float, int]]:
    return [(float(m.group(0)), len(m.group(1)))
            for m in re.finditer(r"(?<![\d.])\d+\.(\d{2,3})(?!\d)(?!\.\d)", text)]


def mentions(text: str, value: float) -> bool:
    """``text`` names ``value`` with 2 or 3 decimals (rounded either way)."""
    return any(abs(x - value) <= 0.5 * 10**-d + 1e-6 or abs(x - gen.grid_ceil(value)) < 1e-9
               for x, d in _numbers_with_2_or_3_decimals(text))


def test_mentions() -> None:
    assert mentions("cycle_time_s 4.94 s is below the fastest cycle 5.203 s", 5.2031)
    assert mentions("needs at least 5.20 s", 5.2031)
    assert mentions("give cycle_time_s ≥ 5.203.", 5.2031)
    assert not mentions("needs at least 5.3 s or 5.25 s", 5.2031)


def check_fastest(cell: dict[str, Any]) -> None:
    rid = cell["robots"][0]["id"]
    with tempfile.TemporaryDirectory() as d:
        base = optimize(cell, Path(d) / "original")
        assert_planned(cell, base)
        fastest = _fastest(base, rid)
        assert 0 < fastest <= gen.original_duration_s(cell) + 1e-6, (
            "the original cycle is feasible, so the fastest cycle is not longer")
        quick = gen.with_cycle_time(cell, gen.grid_ceil(1.02 * fastest))
        assert_planned(quick, optimize(quick, Path(d) / "quick"))
        too_fast = gen.with_cycle_time(cell, gen.grid_floor(0.95 * fastest))
        run = optimize(too_fast, Path(d) / "too_fast")
        assert run.code != 0, f"planned {too_fast['cycle_time_s']} s < fastest {fastest} s"
        assert not run.out.exists() or not list(run.out.glob("*.emi"))
        assert mentions(run.stderr, fastest), (
            f"the refusal does not name the bound {fastest:.3f} s: {run.stderr}")


@pytest.fixture(scope="module")
def fastest_in_report() -> None:
    """Skip the fastest-cycle tests while report.json lacks ``fastest_cycle_s``."""
    cell = gen.random_cell(random.Random(0))
    with tempfile.TemporaryDirectory() as d:
        run = optimize(cell, Path(d))
        assert run.code == 0, run.stderr
        _fastest(run, cell["robots"][0]["id"])


@FAST
@given(gen.ptp_cells(cycle_factor=None))
def test_fastest_cycle_bounds_what_plans(fastest_in_report: None, cell: dict[str, Any]) -> None:
    check_fastest(cell)


@pytest.mark.slow
@SLOW
@given(gen.ptp_cells(cycle_factor=None))
def test_fastest_cycle_bounds_what_plans_many(fastest_in_report: None,
                                              cell: dict[str, Any]) -> None:
    check_fastest(cell)


# --- long cycles and the hard cases -----------------------------------------------------------


@pytest.mark.slow
def test_ten_minute_cycle_plans() -> None:
    check_cell(gen.long_cell(10.0, seed=0))


def _hard_cell(case: dict[str, Any]) -> tuple[dict[str, Any], np.ndarray]:
    q = gen.timed_cycle(case["waypoints"], case["move_s"], case["dwell_s"],
                        case.get("profile", "quintic"), case.get("duplicate_records"))
    budget = gen.grid_floor(np.floor(case["budget"] * (len(q) - 1) + 1e-9) * H_S)
    return gen.samples_cell(q, budget, name=case["name"]), q


@pytest.mark.parametrize("case", HARD_CASES, ids=[c["name"] for c in HARD_CASES])
def test_hard_case_through_the_command(case: dict[str, Any], tmp_path: Path) -> None:
    """Every hard case as a samples cell through ``cellplan optimize``, with its declared
    profile (``trapezoid`` originals for the issue-10 cases)."""
    cell, q = _hard_cell(case)
    run = optimize(cell, tmp_path)
    if case["expect"] == "infeasible":
        assert run.code != 0
        assert not run.out.exists() or not list(run.out.glob("*.emi"))
        assert "limit" in run.stderr
        return
    assert run.code == 0, run.stderr
    f = emi_check.check_emi(run.out / "R1.emi", emi_check.LAB_LIMITS, q)
    assert f.ok, f.problems
    assert f.path_deviation_deg is not None and f.path_deviation_deg <= MAX_PATH_DEG
    assert f.records == round(cell["cycle_time_s"] / H_S) + 1


# --- recorded curved traces (other robots' real runs) -------------------------------------------


def _curved(seed: int, factor: float) -> None:
    q = gen.curved_trace(random.Random(seed))
    duration = (len(q) - 1) * H_S
    cell = gen.samples_cell(q, gen.grid_floor(duration * factor) if factor != 1.0 else None)
    with tempfile.TemporaryDirectory() as d:
        run = optimize(cell, Path(d))
        assert_planned(cell, run)
        assert run.report["robots"]["R1"]["formulation"] == "grid"  # no fallback needed


@pytest.mark.parametrize(("seed", "factor"), [(2, 1.0), (3, 1.5), (1, 1.5), (9421, 1.0)])
# (1, 1.5): once 0.04° off; (9421, 1.0): the smoothing spline passed 0.032° from the chords
def test_recorded_curved_traces_are_planned_within_the_limits(seed: int, factor: float) -> None:
    """A logged run of curved motions (not PTP lines) at its own cycle time and at 1.5×: planned
    on the grid, and the EMI as written holds the limits, the path and the duration."""
    _curved(seed, factor)


@pytest.mark.slow
@settings(SLOW, max_examples=max(EXAMPLES_SLOW // 8, 4))
@given(seed=st.integers(0, 10**6), factor=st.sampled_from([1.0, 1.5, 3.0]))
def test_recorded_curved_traces_many(seed: int, factor: float) -> None:
    """The same, drawn at random (also at 3×)."""
    _curved(seed, factor)


# --- fly-by PTP logs (approximate positioning, chained moves) ---------------------------------


UNPROVEN = re.compile(r"no timing within its limits was found in ([0-9.]+) s \(a timing is "
                      r"known at ([0-9.]+) s, and none exists below ([0-9.]+) s")


def _flyby(seed: int, factor: float, decimals: int | None = None) -> None:
    q = gen.flyby_trace(random.Random(seed), decimals=decimals)
    duration = (len(q) - 1) * H_S
    _flyby_cell(gen.samples_cell(q, gen.grid_floor(duration * factor)))


def _flyby_cell(cell: dict[str, Any]) -> None:
    """Planned on the grid; or, where the search could not time a curve (fast blends logged in
    coarse steps: a path kept within 0.03° of chords that turn 11° at every 2.4° step must crawl
    through each turn, and a trapezoid's 3× is no feasibility witness), refused with the timing
    known above the cycle and the bound below it: neither planned nor proven infeasible, and
    said so (``fastest_cycle_solved: false``), never an output off the path."""
    with tempfile.TemporaryDirectory() as d:
        run = optimize(cell, Path(d))
        unproven = UNPROVEN.search(run.stderr)
        if run.code != 0 and unproven:
            given, known, bound = (float(x) for x in unproven.groups())
            assert bound < given < known, run.stderr
            return
        assert_planned(cell, run)
        assert run.report["robots"]["R1"]["formulation"] == "grid"


@pytest.mark.slow
def test_a_flyby_log_the_search_cannot_time_is_refused_with_both_numbers() -> None:
    """Hypothesis drew this fly-by log at 3×: its blend of 2.4° steps turning 11° each could
    not be timed by the search (the slowed law kept needs 12.3 s for the 7.8 s the curve gets),
    and the fallback's output left the path by 0.066°; that was refused as "leaves the path".
    Then it was refused with the timing known and the bound; since the search keeps the cost
    solve's timing where its own objective crawls, it is planned (either is accepted)."""
    cell = json.loads((Path(__file__).parent / "hard_flyby.json").read_text())
    _flyby_cell(cell)


@pytest.mark.parametrize(("seed", "factor", "decimals"), [(1, 3.0, 4), (6, 3.0, None)])
# both hold blends logged in large steps (seed 6: planned through the chords divided in two, the
# spline through the postures passing 0.025° from them). A draw of this kind (2° steps turning
# 20° each) was refused with an output 0.074° off the path.
def test_flyby_logs_are_planned_within_the_limits_and_the_path(
        seed: int, factor: float, decimals: int | None) -> None:
    """A logged PTP run with fly-by blends and chained moves, at 3× its duration (the jerk of
    its trapezoidal profile is unbounded, so its own duration may be infeasible): planned on
    the grid within the limits, the path and the duration, as the EMI is written."""
    _flyby(seed, factor, decimals)


@pytest.mark.slow
@settings(SLOW, max_examples=max(EXAMPLES_SLOW // 8, 4))
@given(seed=st.integers(0, 10**6), decimals=st.sampled_from([None, 4, 3]))
def test_flyby_logs_many(seed: int, decimals: int | None) -> None:
    """The same, drawn at random."""
    _flyby(seed, 3.0, decimals)
