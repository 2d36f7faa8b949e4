"""Trajectories: finite differences, cost, segments, limit check, resampling, path deviation."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pytest

from cellplan.retime.resample import resample_timing
from cellplan.trajectory import (
    H_S,
    STANDSTILL_TOL_DEG,
    Limits,
    Trajectory,
    acceleration_cost,
    check_limits,
    differences,
    path_deviation_deg,
    split_segments,
)
from tests.synthetic import quintic_move


def test_differences_of_a_parabola() -> None:
    t = np.arange(50) * H_S
    q = np.column_stack([100 * t**2, 3 * t])  # 200 °/s², 3 °/s
    d = differences(q, at_rest=False)
    np.testing.assert_allclose(d.velocity[:, 1], 3)
    np.testing.assert_allclose(d.acceleration[:, 0], 200)
    np.testing.assert_allclose(d.jerk, 0, atol=1e-6)
    assert d.velocity.shape == (49, 2) and d.jerk.shape == (47, 2)


def test_differences_at_rest_show_a_jump_into_motion() -> None:
    q = np.column_stack([np.arange(10) * 0.5])  # moves at 41.7 °/s from the first record on
    d = differences(q)  # padded with rest before and after
    assert d.velocity[:3].max() == 0
    assert np.abs(d.acceleration).max() == pytest.approx(0.5 / H_S**2)
    assert d.max_abs()["max_abs_velocity"] == [pytest.approx(0.5 / H_S)]


def test_acceleration_cost_follows_the_design_definition() -> None:
    t = np.arange(11) * H_S
    q = np.column_stack([50 * t**2, 25 * t**2])  # 100 and 50 °/s² over 9 second differences
    cost = acceleration_cost(q, np.array([2.0, 4.0]))
    assert cost == pytest.approx(H_S * 9 * (2 * 100**2 + 4 * 50**2))
    assert acceleration_cost(q[:2], np.ones(2)) == 0


def test_split_segments_motions_and_dwells_share_boundaries(smooth_cycle: np.ndarray) -> None:
    segs = split_segments(Trajectory.on_grid(smooth_cycle))
    # The smooth moves creep off and onto their rest postures with steps below the standstill
    # tolerance: those records may count as (short) dwells, the 20-record stop certainly does.
    long = [s.kind for s in segs if s.kind == "motion" or s.n_steps >= 2]
    assert long == ["motion", "dwell", "motion"]
    assert segs[0].start == 0 and segs[-1].stop == len(smooth_cycle) - 1
    for a, b in itertools.pairwise(segs):
        assert a.stop == b.start
    stop = max((s for s in segs if s.kind == "dwell"), key=lambda s: s.n_steps)
    assert 20 <= stop.n_steps <= 24
    motions = [s for s in segs if s.kind == "motion"]
    assert motions[0].duration_s == pytest.approx(1.2, abs=3 * H_S)
    assert sum(s.duration_s for s in segs) == pytest.approx((len(smooth_cycle) - 1) * H_S)


def test_split_segments_of_a_robot_that_never_moves() -> None:
    segs = split_segments(Trajectory.on_grid(np.zeros((30, 6))))
    assert [(s.kind, s.start, s.stop) for s in segs] == [("dwell", 0, 29)]
    assert split_segments(Trajectory.on_grid(np.zeros((1, 6))))[0].kind == "dwell"


def test_a_duplicated_record_inside_a_motion_is_not_a_dwell() -> None:
    q = quintic_move([0.0] * 6, [30.0] * 6, 1.0)
    q = np.insert(q, 40, q[40], axis=0)
    kinds = [s.kind for s in split_segments(Trajectory.on_grid(q)) if s.n_steps >= 2]
    assert kinds == ["motion"]


def test_check_limits_names_joint_record_and_value() -> None:
    q = quintic_move([0.0, 0.0], [60.0, 5.0], 0.6)  # peak 187.5 °/s on joint 1
    loose = Limits(np.full(2, 1000.0), np.full(2, 1e5), np.full(2, 1e7))
    assert check_limits(q, loose) == []
    tight = Limits(np.array([150.0, 1000.0]), np.full(2, 1e5), np.full(2, 1e7))
    (v,) = check_limits(q, tight)
    assert (v.quantity, v.joint, v.limit) == ("velocity", 0, 150.0)
    assert v.value == pytest.approx(187.5, rel=0.01)
    assert "joint 1 velocity" in str(v)


@dataclass(frozen=True)
class TimedPath:
    times_s: np.ndarray
    positions_deg: np.ndarray
    motions: list[tuple[int, int]]


def resample(path: TimedPath, duration_s: float | None = None) -> np.ndarray:
    """The product's resampling with every posture a knot."""
    end = float(path.times_s[-1]) if duration_s is None else duration_s
    knots = np.arange(len(path.positions_deg))
    return resample_timing(path.positions_deg, knots, path.times_s, path.motions, end)


def warped(q: np.ndarray, stretch: float) -> TimedPath:
    """The postures of ``q`` at new, non-uniform times: each motion stretched and distorted."""
    segs = split_segments(Trajectory.on_grid(q))
    times = np.zeros(len(q))
    now = 0.0
    motions = []
    for s in segs:
        n = s.stop - s.start
        u = np.arange(1, n + 1) / n
        if s.kind == "motion":
            dur = round(s.duration_s * stretch / H_S) * H_S  # budgets are whole steps
            times[s.start + 1 : s.stop + 1] = now + dur * (u + 0.05 * np.sin(2 * np.pi * u) / np.pi)
            motions.append((s.start, s.stop))
        else:
            dur = s.duration_s
            times[s.start + 1 : s.stop + 1] = now + dur * u
        now += dur
    assert (np.diff(times) > 0).all()
    return TimedPath(times, q, motions)


@pytest.mark.parametrize("stretch", [0.8, 1.0, 1.37])
def test_resample_keeps_the_path(smooth_cycle: np.ndarray, stretch: float) -> None:
    path = warped(smooth_cycle, stretch)
    out = resample(path)
    assert len(out) == round(path.times_s[-1] / H_S) + 1
    np.testing.assert_array_equal(out[0], smooth_cycle[0])
    np.testing.assert_allclose(out[-1], smooth_cycle[-1], atol=STANDSTILL_TOL_DEG)
    assert path_deviation_deg(smooth_cycle, out) <= 0.01


def test_resample_holds_dwells_and_pads_to_a_duration(smooth_cycle: np.ndarray) -> None:
    path = warped(smooth_cycle, 1.0)
    out = resample(path, duration_s=float(path.times_s[-1]) + 0.24)
    np.testing.assert_allclose(out[-21:], np.repeat(smooth_cycle[-1:], 21, axis=0), atol=1e-9)
    segs = split_segments(Trajectory.on_grid(smooth_cycle))
    dwell = max((s for s in segs if s.kind == "dwell"), key=lambda s: s.n_steps)
    t_dwell = path.times_s[dwell.start : dwell.stop + 1]
    inside = np.nonzero((np.arange(len(out)) * H_S > t_dwell[0] + 1e-9)
                        & (np.arange(len(out)) * H_S < t_dwell[-1] - 1e-9))[0]
    assert len(inside) > 5
    middle = smooth_cycle[(dwell.start + dwell.stop) // 2]
    assert np.abs(out[inside] - middle).max() <= STANDSTILL_TOL_DEG  # the robot stands still


def test_path_deviation_measures_distance_to_the_polyline() -> None:
    ref = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    on = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 3.0], [10.0, 10.0]])
    assert path_deviation_deg(ref, on) == pytest.approx(0.0, abs=1e-12)
    off = np.array([[0.0, 0.0], [5.0, 0.02], [10.0, 10.0]])
    assert path_deviation_deg(ref, off) == pytest.approx(0.02)
    cut = np.array([[0.0, 0.0], [9.0, 1.0], [10.0, 10.0]])  # cutting the corner
    assert path_deviation_deg(ref, cut) == pytest.approx(1.0)


def test_path_deviation_of_a_subsampled_copy_is_zero_and_a_shift_is_seen(
    smooth_cycle: np.ndarray,
) -> None:
    assert path_deviation_deg(smooth_cycle, smooth_cycle[::7]) == pytest.approx(0, abs=1e-12)
    shifted = smooth_cycle + np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
    assert path_deviation_deg(smooth_cycle, shifted) == pytest.approx(0.05, rel=0.05)
    single = np.zeros((1, 6))
    assert path_deviation_deg(single, np.ones((2, 6))) == pytest.approx(np.sqrt(6))
