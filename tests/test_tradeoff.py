"""`cellplan tradeoff`: the energy–cycle-time curve, its marks, and steps that cannot be planned."""

from __future__ import annotations

import concurrent.futures as cf
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from cellplan.cli import main
from cellplan.executors import LocalExecutor
from cellplan.model import load_cell
from cellplan.tradeoff import MIN_STEPS, cycle_times, plan_point, tradeoff
from cellplan.trajectory import H_S
from tests.conftest import REPO

CELLS = REPO / "examples" / "cells"
J1 = CELLS / "joint1_rotation_90.yaml"
PICK = CELLS / "pick_and_place.yaml"


def test_steps_run_from_the_fastest_cycle_to_one_and_a_half_times_the_given() -> None:
    ts, note = cycle_times(0.828, True, 1.224)
    assert len(ts) >= MIN_STEPS and note == ""
    assert ts[0] == pytest.approx(0.828) and ts[-1] == pytest.approx(1.836)
    assert any(abs(t - 1.224) < 1e-9 for t in ts)  # the given cycle time is a step
    assert any(abs(t - 1.2 * 1.224) < H_S for t in ts)  # and 1.2x it
    assert all(abs(t / H_S - round(t / H_S)) < 1e-6 for t in ts)  # on the 12 ms grid


def test_a_lower_bound_starts_the_curve_above_it_and_says_so() -> None:
    ts, note = cycle_times(10.0, False, 20.0, steps=12)
    assert ts[0] >= 10.5 - 1e-9 and "lower bound" in note and len(ts) >= 12


def test_joint1_curve_falls_with_time_and_marks_current_and_knee() -> None:
    t = tradeoff(load_cell(J1))
    assert t.fastest_cycle_exact and t.fastest_cycle_s == pytest.approx(0.804)
    assert len(t.points) >= MIN_STEPS and all(p.ok for p in t.points)
    energies = [p.energy_kJ for p in t.points]
    assert energies == sorted(energies, reverse=True)  # more time, less energy
    peaks = [p.peak_kW for p in t.points]
    assert peaks[0] > 3 * peaks[-1]
    current, knee = t.point("current"), t.point("knee")
    assert current is not None and current.cycle_time_s == pytest.approx(1.224)
    assert knee is not None and t.points[0].cycle_time_s < knee.cycle_time_s
    assert t.marginal["saved_kJ_per_s_more"] > 0 and t.marginal["cost_kJ_per_s_less"] > 0
    assert [m["cycle_time_s"] for m in t.power_modes] == pytest.approx([1.224, 1.464])


def test_a_step_below_the_fastest_cycle_is_reported_not_raised() -> None:
    p = plan_point(load_cell(J1), 0.5)
    assert p.status == "infeasible" and not p.ok and "0.804" in p.message


class _Dying(cf.Executor):
    """Every second task's worker dies."""

    def __init__(self) -> None:
        self.n = 0

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        self.n += 1
        f: cf.Future[Any] = cf.Future()
        if self.n % 2:
            f.set_exception(cf.process.BrokenProcessPool("worker died"))
        else:
            f.set_result(fn(*args, **kwargs))
        return f


def test_steps_run_on_an_executor_and_a_dead_worker_is_one_failed_step() -> None:
    t = tradeoff(load_cell(J1), executor=_Dying())
    failed = [p for p in t.points if p.status == "failed"]
    assert failed and all("worker died" in p.message for p in failed)
    assert any(p.ok for p in t.points)


def test_cli_json_and_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tradeoff", str(PICK), "--json", "--out", str(tmp_path)]) == 0
    points = json.loads(capsys.readouterr().out)["points"]
    assert len(points) >= MIN_STEPS
    assert {"cycle_time_s", "energy_kJ", "peak_kW", "cost"} <= set(points[0])
    assert sum(p["current"] for p in points) == 1 and sum(p["knee"] for p in points) == 1
    assert next(p for p in points if p["current"])["cycle_time_s"] == pytest.approx(6.912)
    assert (tmp_path / "tradeoff.png").stat().st_size > 10_000
    full = json.loads((tmp_path / "tradeoff.json").read_text())
    assert full["knee_s"] is not None and full["fastest_cycle_s"] == pytest.approx(4.536)


def test_cli_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tradeoff", str(J1), "--steps", "9"]) == 0
    out = capsys.readouterr().out
    assert "<- current" in out and "<- knee" in out and "one second more saves" in out


@pytest.mark.slow
def test_a_process_pool_gives_the_same_curve() -> None:
    inline = tradeoff(load_cell(PICK))
    with LocalExecutor(2) as pool:
        pooled = tradeoff(load_cell(PICK), executor=pool)
    assert [p.energy_kJ for p in pooled.points] == pytest.approx(
        [p.energy_kJ for p in inline.points])


def test_optimize_reports_the_curve_when_the_cell_asks(tmp_path: Path) -> None:
    from cellplan.service.runner import summarize

    cell = tmp_path / "j1.yaml"
    cell.write_text(J1.read_text().replace("zones: []", "zones: []\noptions: {tradeoff_steps: 8}"))
    out = tmp_path / "out"
    assert main(["optimize", str(cell), "--out", str(out), "--quiet"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert len(rep["tradeoff"]["points"]) >= MIN_STEPS
    assert rep["tradeoff"]["knee_s"] is not None
    assert {"tradeoff.png", "cell_power.png"} <= set(rep["plots"])
    summary = summarize(rep)
    assert sum(p["current"] for p in summary["tradeoff"]["points"]) == 1
    assert summary["energy"]["supplies"]["cell"] == rep["energy"]["peak_kW"]
