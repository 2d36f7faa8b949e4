"""The power model on the lab's real R30 run (skipped when ../shared/data/areus is absent)."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from cellplan.energy import predict_trajectory
from cellplan.energy.fit import PowerFit, fit_power_model
from cellplan.energy.power_trace import read_power_csv
from cellplan.io import emi


def _read(path: Path) -> emi.EmiFile:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", emi.CrcMismatchWarning)  # the lab's stale CRCs
        return emi.read(path)


@pytest.fixture(scope="module")
def r30_fit(areus_dir: Path) -> PowerFit:
    q = _read(areus_dir / "R30_original.emi").trajectory.positions_deg
    return fit_power_model(q, read_power_csv(areus_dir / "R30_original_power.csv"))


def test_r30_fit_quality(r30_fit: PowerFit) -> None:
    q = r30_fit.model.quality
    assert 0.0 <= q["lag_s"] <= 2.0
    assert q["r2"] > 0.93 and q["r2"] >= q["r2_lag_only"]
    assert abs(q["energy_error_pct"]) < 1.0
    assert q["cv"]["folds"] == 20 and q["cv"]["r2"] > 0.9
    assert abs(q["cv"]["energy_sum_error_pct"]) < 5.0
    # Unfiltered prediction over the measured window against the raw 10 kHz summary.
    window = q["window_prediction"]
    summary = q["measured_summary"]
    assert window["energy_kJ"] == pytest.approx(summary["net_energy_kJ"], rel=0.01)
    assert window["consumed_kJ"] == pytest.approx(summary["consumed_kJ"], rel=0.1)


def test_r30_retimed_run_is_predicted_cheaper(r30_fit: PowerFit, areus_dir: Path) -> None:
    org = _read(areus_dir / "R30_original.emi").trajectory.positions_deg
    opt = _read(areus_dir / "R30_optimized.emi").trajectory.positions_deg
    e_org = predict_trajectory(r30_fit.model, org)
    e_opt = predict_trajectory(r30_fit.model, opt)
    assert e_opt.energy_kJ is not None and e_org.energy_kJ is not None
    assert e_opt.energy_kJ < 0.95 * e_org.energy_kJ
    assert e_opt.peak_power_kW is not None and e_org.peak_power_kW is not None
    assert e_opt.peak_power_kW < e_org.peak_power_kW
