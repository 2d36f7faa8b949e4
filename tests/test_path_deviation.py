"""``trajectory.path_deviation_deg`` against a brute-force distance to every segment (the
independent checker's, ``tests/emi_check.py``): the windowed search must agree on paths that
repeat (a program run many times), that turn back on themselves, and on postures far off."""

from __future__ import annotations

import numpy as np
import pytest

from cellplan.trajectory import path_deviation_deg
from tests import emi_check


def _walk(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.cumsum(rng.normal(0.0, 1.0, (n, 6)), axis=0)


def _along(ref: np.ndarray, per_segment: int, rng: np.random.Generator, noise: float
           ) -> np.ndarray:
    t = np.linspace(0.0, 1.0, per_segment, endpoint=False)
    pts = (ref[:-1, None, :] + t[None, :, None] * np.diff(ref, axis=0)[:, None, :]).reshape(-1, 6)
    return pts + rng.normal(0.0, noise, pts.shape)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("noise", [0.0, 0.004, 0.05])
def test_it_agrees_with_the_distance_to_every_segment(seed: int, noise: float) -> None:
    rng = np.random.default_rng(seed)
    loop = _walk(rng, 40)
    ref = np.vstack([loop, loop[::-1], loop, loop[::-1]])  # repeated, and turning back
    out = _along(ref, int(rng.integers(1, 6)), rng, noise)
    got = path_deviation_deg(ref, out)
    want = emi_check.path_deviation_deg(ref, out)
    assert got == pytest.approx(want, abs=1e-9)


def test_a_posture_off_the_path_is_found_anywhere() -> None:
    rng = np.random.default_rng(7)
    ref = _walk(rng, 3000)
    out = _along(ref, 3, rng, 0.0)
    out[len(out) // 2] += 0.2  # one posture off, mid-cycle
    assert path_deviation_deg(ref, out) == pytest.approx(emi_check.path_deviation_deg(ref, out))
    assert path_deviation_deg(ref, out) > 0.1
