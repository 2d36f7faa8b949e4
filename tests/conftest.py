"""Shared fixtures. Keep each one small and documented; append new ones at the end."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from cellplan import model
from tests.synthetic import quintic_move

if os.environ.get("CI", "") not in ("", "0", "false"):
    # Under CI the property tests' draws are fixed: what lands has passed that very draw. A
    # developer's run draws afresh, which is how new hard cases are found (hard_flyby.json was).
    settings.register_profile("ci", derandomize=True)
    settings.load_profile("ci")

REPO = Path(__file__).resolve().parents[1]
AREUS_DIR = Path(__file__).resolve().parents[2] / "shared" / "data" / "areus"
"""The lab's real data (BRIEF.md §6), next to the checkout; never copied into the repository."""


@pytest.fixture(scope="session")
def areus_dir() -> Path:
    """``../shared/data/areus`` with the R30 files; the test is skipped when it is absent."""
    if not (AREUS_DIR / "R30_original.emi").is_file():
        pytest.skip(f"real data not available at {AREUS_DIR}")
    return AREUS_DIR


@pytest.fixture(scope="session")
def examples_dir() -> Path:
    return REPO / "examples" / "cells"


@pytest.fixture
def write_file(tmp_path: Path) -> Callable[[str, str], Path]:
    """``write_file(name, text)`` writes ``text`` under ``tmp_path`` and returns the path."""

    def write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8", newline="")
        return path

    return write


@pytest.fixture(scope="session")
def kr30() -> model.Robot:
    """A KR30-3 with the preset limits (its source is a placeholder)."""
    return model.Robot(id="KR30", model="KR30-3", source=model.SamplesSource(samples=[[0.0] * 6]))


@pytest.fixture
def smooth_cycle() -> np.ndarray:
    """A 6-joint cycle on the 12 ms grid: two smooth moves with a 0.24 s standstill between."""
    a = [-160.0, -90.0, 90.0, 0.0, -90.0, 0.0]
    b = [-100.0, -70.0, 60.0, 30.0, -60.0, 20.0]
    c = [-130.0, -95.0, 100.0, -10.0, -90.0, 5.0]
    first = quintic_move(a, b, 1.2)
    rest = np.repeat(first[-1:], 20, axis=0)
    second = quintic_move(b, c, 0.9)[1:]
    return np.vstack([first, rest, second])
