"""Energy models: features, bounded ridge, alignment, fitting on synthetic runs, I/O, savings."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cellplan.energy import load_model, predict_trajectory, save_model
from cellplan.energy.analysis import combined_heat_saving, savings
from cellplan.energy.features import current_features, power_features
from cellplan.energy.fit import fit_power_model, ridge_fit
from cellplan.energy.fit_current import fit_current_model
from cellplan.energy.lag import Alignment, align_motions, as_run_index
from cellplan.energy.power_trace import FirFilter, PowerTrace, read_power_csv
from cellplan.energy.predict import summarise
from cellplan.errors import FormatError
from cellplan.trajectory import Trajectory
from tests.test_energy_synth import (
    measured_trace,
    original_cycle,
    retimed_cycle,
    trace_csv,
    true_power_w,
)


def test_dissipative_terms_are_bounded_and_gravity_power_cancels_over_a_cycle() -> None:
    q = original_cycle()  # starts and ends at the same posture
    f = power_features(q)
    for name, lo in zip(f.names, f.lower, strict=True):
        if name.startswith(("|vel", "holding cos²")) or name.endswith("^2"):
            assert lo == 0.0, name
    for name in ("d/dt sin(q2)", "d/dt cos(q2)", "d/dt sin(q2+q3)", "d/dt cos(q2+q3)"):
        col = f.values[:, f.names.index(name)]
        assert abs(col.sum() * 0.012) < 1e-3 * np.abs(col).sum() * 0.012


def test_ridge_fit_keeps_friction_non_negative() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(400, 2))
    y = a @ np.array([3.0, -2.0]) + rng.normal(0, 0.01, 400)
    free = ridge_fit(a, y, np.array([-np.inf, -np.inf]), np.full(2, np.inf), 1e-8)
    bounded = ridge_fit(a, y, np.array([-np.inf, 0.0]), np.full(2, np.inf), 1e-8)
    assert free == pytest.approx([3.0, -2.0], abs=0.01)
    assert bounded[1] == 0.0 and bounded[0] == pytest.approx(3.0, abs=0.2)


def test_as_run_index_shifts_a_motion_into_its_standstills() -> None:
    motions = [(2, 5), (8, 10)]
    base = as_run_index(12, motions, Alignment(1, [0, 0]), 14)
    assert base is not None
    assert list(base) == [0, 0, 0, 2, 3, 4, 5, 5, 5, 8, 9, 10, 10, 10]
    moved = as_run_index(12, motions, Alignment(1, [0, 2]), 14)
    assert moved is not None
    # The second motion starts two samples later; the standstill before it is longer.
    assert list(moved[9:14]) == [5, 5, 8, 9, 10]
    assert as_run_index(12, motions, Alignment(1, [0, -3]), 14) is not None  # no standstill
    assert as_run_index(12, motions, Alignment(1, [0, -4]), 14) is None  # would overlap


def test_align_motions_finds_a_motion_that_ran_late() -> None:
    q = original_cycle()
    power = true_power_w(q)
    trace = measured_trace(q, 37, noise_w=0.0, move_motion=(130, 260, 25))
    from cellplan.trajectory import split_segments

    motions = [(s.start, s.stop) for s in split_segments(Trajectory.on_grid(q))
               if s.kind == "motion"]
    found = align_motions(trace, power, motions, Alignment(37, [0] * len(motions)), FirFilter(),
                          50)
    assert found.motion_shifts == [0, 25, 0, 0, 0]


@pytest.fixture(scope="module")
def synthetic_fit():  # type: ignore[no-untyped-def]
    q = original_cycle()
    return q, fit_power_model(q, PowerTrace(measured_trace(q, 37)))


def test_fit_finds_the_lag_and_reports_its_quality(synthetic_fit) -> None:  # type: ignore[no-untyped-def]
    _, fit = synthetic_fit
    q = fit.model.quality
    assert q["lag_samples"] == 37
    assert q["r2"] > 0.99
    assert abs(q["energy_error_pct"]) < 0.5
    assert q["cv"]["folds"] == 5 and q["cv"]["r2"] > 0.6


def test_fit_generalises_to_a_slower_timing_of_the_same_path(synthetic_fit) -> None:  # type: ignore[no-untyped-def]
    q, fit = synthetic_fit
    slow = retimed_cycle()
    truth = summarise(true_power_w(slow))
    pred = predict_trajectory(fit.model, slow)
    assert pred.energy_kJ == pytest.approx(truth.energy_kJ, rel=0.05)
    assert pred.peak_power_kW == pytest.approx(truth.peak_power_kW, rel=0.1)
    assert pred.energy_kJ < predict_trajectory(fit.model, q).energy_kJ


def test_model_round_trips_through_json(synthetic_fit, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    q, fit = synthetic_fit
    path = tmp_path / "M.json"
    save_model(fit.model, path)
    again = load_model(path)
    assert predict_trajectory(again, q) == predict_trajectory(fit.model, q)
    data = json.loads(path.read_text())
    data["features"][0] = "acc1*jerk1"
    path.write_text(json.dumps(data))
    with pytest.raises(FormatError, match="features"):
        load_model(path)
    path.write_text('{"format": "cellplan-energy-model",\n "version": 1,\n')
    with pytest.raises(FormatError, match=r"M.json:\d"):
        load_model(path)


def test_standstill_costs_holding_power_only(synthetic_fit) -> None:  # type: ignore[no-untyped-def]
    _, fit = synthetic_fit
    still = np.repeat(original_cycle()[:1], 1001, axis=0)
    pred = predict_trajectory(fit.model, still)
    assert pred.regenerated_kJ == 0.0
    assert pred.energy_kJ == pytest.approx(pred.peak_power_kW * 1001 * 0.012)
    with pytest.raises(ValueError, match="6 joints"):
        predict_trajectory(fit.model, still[:, :3])


def test_power_csv_reader_parses_summary_and_names_bad_lines(tmp_path: Path) -> None:
    p = tmp_path / "p.csv"
    p.write_text(trace_csv(np.array([1.0, 2.0, 3.0]), "net_energy_kJ=70.6 peak_power_kW=22.9"))
    t = read_power_csv(p)
    assert list(t.power_w) == [1.0, 2.0, 3.0] and t.summary["peak_power_kW"] == 22.9
    cases = {
        "sample,power_W\n0,1\n1,abc\n": r"p.csv:3: 'abc' is not a number",
        "sample,power_W\n0,1\n1,nan\n": r"p.csv:3: NaN",
        "sample,power_W\n0,1\n1\n": r"p.csv:3: row has 1 columns",
        "sample,watts\n0,1\n": r"p.csv:1: header",
        "# nothing\n": r"no power samples",
    }
    for text, msg in cases.items():
        p.write_text(text)
        with pytest.raises(FormatError, match=msg):
            read_power_csv(p)


def _logged(q: np.ndarray, gain: float) -> Trajectory:
    """A log whose current (percent of 32 A) is inertia ``gain·acc`` + friction + gravity."""
    cols = []
    for j in range(q.shape[1]):
        f = current_features(q, j)
        coef = np.zeros(len(f.names))
        coef[f.names.index(f"acc{j + 1}")] = 0.05 * gain
        coef[f.names.index(f"vel{j + 1}")] = 1.0
        coef[f.names.index(f"sign(vel{j + 1})")] = 0.5
        if "sin(q2+q3)" in f.names:
            coef[f.names.index("sin(q2+q3)")] = 3.0
        cols.append(f.values @ coef / 32 * 100)
    return Trajectory(np.arange(len(q)) * 0.012, q, np.column_stack(cols))


def test_savings_follow_the_thesis_formulas() -> None:
    q = original_cycle()
    org = _logged(q, 1.0)
    opt = _logged(q, 0.5)  # same path, same angles, half the inertial current
    rows = savings(org, opt, [32.0] * 6)
    i_org = org.currents_pct[:, 0] / 100 * 32  # type: ignore[index]
    i_opt = opt.currents_pct[:, 0] / 100 * 32  # type: ignore[index]
    expected = 100 * (1 - (i_opt**2).sum() / (i_org**2).sum())
    assert rows[0].heat_saving_pct == pytest.approx(expected)
    assert rows[0].heat_saving_pct > 0
    w = np.gradient(np.radians(q[:, 0]), 0.012)
    mech = 100 * (1 - (i_opt * w).sum() / (i_org * w).sum())
    assert rows[0].mechanical_saving_pct == pytest.approx(mech, abs=1e-6)  # inertia: no net work
    assert combined_heat_saving(rows, [1, 2, 3]) is not None
    flat = Trajectory(org.times_s, org.positions_deg, np.zeros_like(q))
    assert savings(flat, flat, [32] * 6)[0].heat_saving_pct is None


def test_current_model_recovers_a_logged_current() -> None:
    q = original_cycle()
    run = _logged(q, 1.0)
    model = fit_current_model(run, [32.0] * 6)
    for j in model.quality["joints"][:3]:
        assert j["r2"] > 0.98 and abs(j["heat_error_pct"]) < 3
    pred = predict_trajectory(model, q)
    assert pred.energy_kJ is None and len(pred.per_joint["heat_A2s"]) == 6
