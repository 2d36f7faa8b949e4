"""The page's energy-model form with a real server: a run and its power trace uploaded for a
robot id, the fit followed to its end and the stored model shown; bad uploads answered with the
server's problem (file, field) or the page's own check."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.api.test_api_energy_models import synthetic_run

pytestmark = pytest.mark.browser
FIT_TIMEOUT_MS = 240_000


def run_files(tmp_path: Path, power: str | None = None) -> tuple[Path, Path]:
    traj, trace = synthetic_run()
    t = tmp_path / "run.emi"
    t.write_text(traj, encoding="utf-8")
    p = tmp_path / "run_power.csv"
    p.write_text(trace if power is None else power, encoding="utf-8")
    return t, p


def test_fit_form_stores_a_model_for_the_robot(page: Any, server: str, tmp_path: Path) -> None:
    traj, power = run_files(tmp_path)
    page.goto(f"{server}/")
    page.fill("#fit-robot-id", "R7")
    page.set_input_files("#fit-trajectory", str(traj))
    page.set_input_files("#fit-power", str(power))
    page.uncheck("#fit-cross-validate")  # one fit, not the cross-validation's many
    page.click("#fit-button")
    page.wait_for_selector("#energy-fit[data-status=succeeded], #problem:not([hidden])",
                           timeout=FIT_TIMEOUT_MS)
    assert page.is_hidden("#problem"), page.inner_text("#problem")
    shown = page.inner_text("#fit-result")
    assert page.get_attribute("#fit-result", "data-robot") == "R7"
    assert "Calibrated" in shown and "yes" in shown
    assert "not measured" in shown  # no cross-validation asked for
    assert "kJ measured" in shown
    # The server stored it for the robot id: what later jobs will use.
    stored = httpx.get(f"{server}/api/v1/robots/R7/energy-model", timeout=10).json()
    assert stored["robot_id"] == "R7" and stored["source"]["power"] == "run_power.csv"
    href = page.get_attribute("#fit-model-link", "href")
    assert href is not None and href.endswith("/robots/R7/energy-model/model.json")


def test_fit_form_shows_the_servers_problem_for_a_bad_trace(
        page: Any, server: str, tmp_path: Path) -> None:
    traj, power = run_files(tmp_path, power="sample,power_W\n0,1.0\n1,nan\n")
    page.goto(f"{server}/")
    page.fill("#fit-robot-id", "R7")
    page.set_input_files("#fit-trajectory", str(traj))
    page.set_input_files("#fit-power", str(power))
    page.click("#fit-button")
    page.wait_for_selector("#problem:not([hidden])", timeout=FIT_TIMEOUT_MS)
    text = page.inner_text("#problem")
    assert "run_power.csv:3" in text and "field power" in text, text
    assert page.is_hidden("#fit-result")


def test_fit_form_asks_for_a_missing_file_before_uploading(
        page: Any, server: str, tmp_path: Path) -> None:
    traj, _ = run_files(tmp_path)
    page.goto(f"{server}/")
    page.fill("#fit-robot-id", "R7")
    page.set_input_files("#fit-trajectory", str(traj))
    page.click("#fit-button")
    page.wait_for_selector("#problem:not([hidden])")
    assert "No power trace" in page.inner_text("#problem")
    assert httpx.get(f"{server}/api/v1/robots", timeout=10).json()["energy_models"] == []


def test_fit_form_names_the_presets_for_an_unknown_robot_model(
        page: Any, server: str, tmp_path: Path) -> None:
    traj, power = run_files(tmp_path)
    page.goto(f"{server}/")
    page.fill("#fit-robot-id", "R7")
    page.fill("#fit-robot-model", "KR99")
    page.set_input_files("#fit-trajectory", str(traj))
    page.set_input_files("#fit-power", str(power))
    page.click("#fit-button")
    page.wait_for_selector("#problem:not([hidden])", timeout=FIT_TIMEOUT_MS)
    text = page.inner_text("#problem")
    assert "field robot_model" in text and "KR30-3" in text, text
