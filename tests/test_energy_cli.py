"""``cellplan analyze`` and ``cellplan energy fit|predict`` end to end, on synthetic files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cellplan.cli import main
from cellplan.io import emi, logger
from cellplan.trajectory import Trajectory
from tests.test_energy import _logged
from tests.test_energy_synth import measured_trace, original_cycle, retimed_cycle, trace_csv


def _logs(tmp_path: Path) -> tuple[Path, Path]:
    q = original_cycle()
    org, opt = tmp_path / "org.log", tmp_path / "opt.log"
    logger.write(org, _logged(q, 1.0))
    logger.write(opt, _logged(q, 0.5))
    return org, opt


def test_analyze_prints_per_joint_savings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    org, opt = _logs(tmp_path)
    assert main(["analyze", str(org), str(opt), "--model", "KR30-3"]) == 0
    out = capsys.readouterr().out
    assert "S_Wd" in out and "joints 1-3 together" in out and len(out.splitlines()) == 8
    assert main(["analyze", str(org), str(opt), "--model", "KR30-3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [j["joint"] for j in data["joints"]] == [1, 2, 3, 4, 5, 6]
    assert data["joints"][0]["heat_saving_pct"] > 0


def test_analyze_rejects_an_emi_file_and_an_unknown_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    org, _ = _logs(tmp_path)
    path = tmp_path / "a.emi"
    emi.write(path, Trajectory.on_grid(original_cycle()))
    assert main(["analyze", str(path), str(org)]) == 1
    assert "no motor currents" in capsys.readouterr().err
    assert main(["analyze", str(org), str(org), "--model", "KR99"]) == 1
    assert "KR99" in capsys.readouterr().err


def test_energy_fit_power_then_predict_json(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    q = original_cycle()
    traj, csv, model = tmp_path / "run.emi", tmp_path / "p.csv", tmp_path / "M.json"
    emi.write(traj, Trajectory.on_grid(q))
    csv.write_text(trace_csv(measured_trace(q, 20)))
    assert main(["energy", "fit", "--trajectory", str(traj), "--power", str(csv),
                 "--out", str(model)]) == 0
    out = capsys.readouterr().out
    assert "R²" in out and "cross-validation over 5 motions" in out
    slow = tmp_path / "slow.emi"
    emi.write(slow, Trajectory.on_grid(retimed_cycle()))
    assert main(["energy", "predict", "--model", str(model), "--trajectory", str(slow),
                 "--json"]) == 0
    pred = json.loads(capsys.readouterr().out)
    assert {"energy_kJ", "consumed_kJ", "regenerated_kJ", "peak_power_kW"} <= set(pred)
    assert pred["regenerated_kJ"] <= 0 <= pred["energy_kJ"] <= pred["consumed_kJ"]


def test_energy_fit_log_then_predict(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    org, _ = _logs(tmp_path)
    model = tmp_path / "C.json"
    assert main(["energy", "fit", "--log", str(org), "--out", str(model),
                 "--resistance-ohm", "1,1,1,2,2,2", "--back-emf", "3,3,3,1,1,1"]) == 0
    assert "CV R²" in capsys.readouterr().out
    assert main(["energy", "predict", "--model", str(model), "--trajectory", str(org),
                 "--json"]) == 0
    pred = json.loads(capsys.readouterr().out)
    assert pred["energy_kJ"] is not None and len(pred["per_joint"]["heat_A2s"]) == 6


def test_energy_fit_names_the_bad_line_of_a_trace(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    traj, csv = tmp_path / "run.emi", tmp_path / "p.csv"
    emi.write(traj, Trajectory.on_grid(original_cycle()))
    csv.write_text("# x\nsample,power_W\n0,1\n1,2,3\n")
    code = main(["energy", "fit", "--trajectory", str(traj), "--power", str(csv),
                 "--out", str(tmp_path / "M.json")])
    assert code == 1
    assert f"{csv}:4:" in capsys.readouterr().err
    assert main(["energy", "fit", "--power", str(csv), "--out", "x.json"]) == 1
    assert "--trajectory" in capsys.readouterr().err
