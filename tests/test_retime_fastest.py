"""The shortest cycle of curved recorded paths (issue 10): found on the grid itself, so that a
cycle at 1.02× it is planned and one below it refused with both numbers; and logs with the print
precision of real EMI files (0.001°), whose zigzag near the stops a spline through every
posture turned into a crawl."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

from tests import emi_check
from tests import programs as gen
from tests.test_retime_properties import assert_planned, optimize

H_S = 0.012
AREUS = Path(__file__).resolve().parents[2] / "shared" / "data" / "areus"


def _fastest(cell: dict[str, object], tmp_path: Path) -> tuple[float, float]:
    from cellplan import model
    from cellplan.plan import robot_problems
    from cellplan.retime.timing import plan_robots

    path = gen.dump_cell(cell, tmp_path / "probe.yaml")
    loaded = model.load_cell(path)
    _, problems = robot_problems(loaded)
    gp = plan_robots(problems, 1e6, loaded.cell.options.mode, bound_only=True, search=True)
    assert all(gp.found.values())
    return gp.cell_fastest_cycle_s, gp.cell_bound_s


@pytest.mark.parametrize("seed", [4, pytest.param(11, marks=pytest.mark.slow)])
def test_curved_trace_plans_at_102_of_its_fastest_and_refuses_below(seed: int,
                                                                     tmp_path: Path) -> None:
    q = gen.curved_trace(random.Random(seed), decimals=3)
    cell = gen.samples_cell(q)
    fastest, bound = _fastest(cell, tmp_path)
    assert bound <= fastest + 1e-9
    at = gen.grid_ceil(1.02 * fastest)
    run = optimize(gen.samples_cell(q, at), tmp_path / "at")
    found = assert_planned(gen.samples_cell(q, at), run)
    assert found[0].ok
    rep = run.report
    assert rep["fastest_cycle_found"] is True
    assert rep["fastest_cycle_s"] == pytest.approx(fastest, abs=1e-6)
    assert rep["fastest_cycle_bound_s"] == pytest.approx(bound, abs=1e-6)
    below = gen.grid_floor(0.97 * fastest)
    if below >= bound:
        run = optimize(gen.samples_cell(q, below), tmp_path / "below")
        assert run.code != 0
        assert f"{fastest:.3f}" in run.stderr, run.stderr
    run = optimize(gen.samples_cell(q, gen.grid_floor(0.98 * bound)), tmp_path / "under")
    assert run.code != 0
    assert f"{bound:.3f}" in run.stderr, run.stderr  # below the bound: refused with it


def test_a_log_printed_to_three_decimals_is_planned_on_the_grid(tmp_path: Path) -> None:
    q = gen.curved_trace(random.Random(7), 3, decimals=3)
    cell = gen.samples_cell(q)
    run = optimize(cell, tmp_path)
    assert_planned(cell, run)
    assert run.report["robots"]["R1"]["formulation"] == "grid"


@pytest.mark.slow
@pytest.mark.skipif(not AREUS.is_dir(), reason="the AREUS data is not here")
@pytest.mark.parametrize("robot", ["R30", "R10"])
def test_real_run_plans_at_102_of_its_fastest(robot: str, tmp_path: Path) -> None:
    import warnings

    from cellplan.io import emi

    with warnings.catch_warnings():  # the AREUS files carry a stale CRC
        warnings.simplefilter("ignore")
        q = emi.read(AREUS / f"{robot}_original.emi").trajectory.positions_deg
    cell = gen.samples_cell(q)
    cell["robots"][0]["model"] = "KR30-3" if robot == "R30" else "KR16"
    fastest, _ = _fastest(cell, tmp_path)
    at = gen.grid_ceil(1.02 * fastest)
    c = dict(cell, cycle_time_s=at)
    run = optimize(c, tmp_path / "at")
    assert run.code == 0, run.stderr
    f = emi_check.check_emi(run.out / "R1.emi", emi_check.LAB_LIMITS, q)
    assert f.ok, f.problems
    assert f.path_deviation_deg is not None and f.path_deviation_deg <= 0.03
    assert np.isclose(f.duration_s, at, atol=1e-6)


def test_check_and_optimize_agree_on_a_curved_cycle(tmp_path: Path) -> None:
    """`cellplan check` judges a cycle time with the numbers `optimize` refuses with: between
    the bound and the shortest timing found it is an error naming the latter, and at 1.02× the
    shortest found it is valid (issue 10: the check was looser than the planner)."""
    from cellplan.checks import check_files

    q = gen.curved_trace(random.Random(4), decimals=3)
    fastest, bound = _fastest(gen.samples_cell(q), tmp_path)
    between = gen.grid_floor((fastest + bound) / 2)
    assert bound < between < fastest  # this trace's curves need more than the bound
    path = gen.dump_cell(gen.samples_cell(q, between), tmp_path / "between.yaml")
    found = [p for p in check_files([path]) if p.code == "cycle-time"]
    assert found and f"{fastest:.3f}" in found[0].message, found
    ok = gen.dump_cell(gen.samples_cell(q, gen.grid_ceil(1.02 * fastest)), tmp_path / "ok.yaml")
    assert not [p for p in check_files([ok]) if p.code == "cycle-time"]


def test_a_curve_the_search_could_not_time_is_flagged_and_still_planned(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """When the solver fails on a curve's fastest timing (here: 2 iterations allowed), the kept
    timing is its starting law slowed until it holds: the report says so
    (``fastest_cycle_solved``), the CLI says "at most", and a cycle above it is planned."""
    from cellplan.retime import grid, timing

    monkeypatch.setattr(grid, "FASTEST_MAX_ITER", 2)
    monkeypatch.setattr(grid, "_SOLVERS", type(grid._SOLVERS)())
    monkeypatch.setattr(timing, "_FAST", {})
    q = gen.curved_trace(random.Random(4), decimals=3)
    run = optimize(gen.samples_cell(q, gen.grid_ceil(3 * len(q) * H_S)), tmp_path)
    assert run.code == 0, run.stderr
    rep = run.report
    assert rep["fastest_cycle_solved"] is False
    assert rep["robots"]["R1"]["fastest_cycle_solved"] is False
    assert rep["fastest_cycle_s"] >= rep["fastest_cycle_bound_s"]
    assert "at most" in run.stdout


def test_the_working_set_solve_is_the_whole_problem_solve(tmp_path: Path) -> None:
    """The cost solve of a curve holds only the limit rows near their bound (a working set,
    grown until the solution holds every row): at a generous and at a tight record count it
    ends where the solve with every row ends, and its records hold every limit."""
    from cellplan import model
    from cellplan.plan import robot_problems
    from cellplan.retime import grid, timing

    q = gen.curved_trace(random.Random(11), decimals=3)
    path = gen.dump_cell(gen.samples_cell(q), tmp_path / "cell.yaml")
    _, (rp,) = robot_problems(model.load_cell(path))
    rg = timing.robot_grid(rp, "full")
    timing.fastest_curves(rg)
    curve = max((m for m in rg.motions.values() if not m.straight), key=lambda m: m.n_floor)
    for n in (curve.n_floor + 2, 2 * curve.n_floor):
        kept = grid.solve_motion(curve.path, n, rp.limits, rp.weights)
        rounds = grid.WORKING_ROUNDS
        try:
            grid.WORKING_ROUNDS = 0  # no working set: every row from the start
            whole = grid.solve_motion(curve.path, n, rp.limits, rp.weights)
        finally:
            grid.WORKING_ROUNDS = rounds
        assert kept.ok and whole.ok
        assert grid.holds(kept.postures, rp.limits)
        assert kept.cost == pytest.approx(whole.cost, rel=1e-4)
