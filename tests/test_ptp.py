"""The PTP generator: synchronised moves, the KR30 timings of BRIEF.md §5, limits held."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellplan import model, ptp
from cellplan.trajectory import H_S, differences

START = [-180.0, -90.0, 90.0, 0.0, -90.0, 0.0]
END = [-70.0, -90.0, 90.0, 0.0, -90.0, 0.0]


def program(*steps: dict[str, object], start: list[float] | None = START) -> model.ProgramSource:
    return model.ProgramSource.model_validate({"start": start, "program": list(steps)})


@pytest.fixture(scope="module")
def axes() -> list[ptp.PtpAxis]:
    robot = model.Robot(id="R", model="KR30-3", source=model.SamplesSource(samples=[[0.0] * 6]))
    return ptp.axes_for(robot)


@pytest.mark.parametrize(
    ("velocity_pct", "controller_s"), [(100, 1.164), (90, 1.224), (70, 1.428), (50, 1.836)]
)
def test_joint1_rotation_takes_the_controllers_time(
    axes: list[ptp.PtpAxis], velocity_pct: float, controller_s: float
) -> None:
    traj = ptp.generate(program({"ptp": END, "velocity_pct": velocity_pct}), axes)
    assert traj.duration_s == pytest.approx(controller_s, abs=H_S / 2)
    d = differences(traj.positions_deg)
    # The measured peak acceleration was about 600 °/s²; the cruise speed is 140 °/s × override.
    assert 500 <= np.abs(d.acceleration[:, 0]).max() <= 650
    assert np.abs(d.velocity[:, 0]).max() == pytest.approx(1.40 * velocity_pct, rel=0.02)


def test_velocity_comes_from_the_data_sheet_without_allowance() -> None:
    base = {"id": "R", "model": "KR30-3", "source": {"samples": [[0.0] * 6]}}
    default = ptp.axes_for(model.Robot.model_validate(base))
    lab = ptp.axes_for(model.Robot.model_validate(
        {**base, "velocity_allowance": 1.0, "joints": {1: {"max_velocity_deg_s": 200}}}))
    assert [a.max_velocity_deg_s for a in default] == [140, 126, 140, 260, 245, 322]
    assert lab[0].max_velocity_deg_s == 200
    # Acceleration: every joint reaches full speed in the same time, capped by the limit.
    assert default[0].max_acceleration_deg_s2 == pytest.approx(620)
    assert default[5].max_acceleration_deg_s2 == pytest.approx(322 * 620 / 140)
    kr16 = ptp.axes_for(model.Robot.model_validate({**base, "model": "KR16"}))
    assert kr16[5].max_acceleration_deg_s2 == 2000  # the KR16 wrist would need 2724


def test_all_joints_start_and_stop_together(axes: list[ptp.PtpAxis]) -> None:
    target = [-100.0, -60.0, 40.0, 90.0, -30.0, 200.0]
    traj = ptp.generate(program({"ptp": target}), axes)
    q = traj.positions_deg
    progress = (q - np.array(START)) / (np.array(target) - np.array(START))
    # Every joint is at the same fraction of its way at every record: one synchronised profile.
    np.testing.assert_allclose(progress, progress[:, :1].repeat(6, axis=1), atol=1e-12)
    assert (progress[1:, 0] > 0).all()  # all start moving at the first step
    assert (progress[:-1, 0] < 1).all() and progress[-1, 0] == 1  # and arrive at the last
    assert (np.diff(progress[:, 0]) >= 0).all()
    np.testing.assert_array_equal(q[-1], target)


def test_the_slowest_joint_sets_the_time(axes: list[ptp.PtpAxis]) -> None:
    alone = ptp.generate(program({"ptp": END}), axes)
    with_wrist = ptp.generate(program({"ptp": [-70, -90, 90, 30, -80, 40]}), axes)
    assert with_wrist.n_records == alone.n_records
    wrist_leads = ptp.generate(program({"ptp": [-175, -90, 90, 300, -90, 0]}), axes)
    only_wrist = ptp.generate(program({"ptp": [-180, -90, 90, 300, -90, 0]}), axes)
    assert wrist_leads.n_records == only_wrist.n_records


def test_acceleration_override_slows_the_ramps(axes: list[ptp.PtpAxis]) -> None:
    full = ptp.generate(program({"ptp": END}), axes)
    half = ptp.generate(program({"ptp": END, "acceleration_pct": 50}), axes)
    assert half.duration_s > full.duration_s + 0.1
    a = np.abs(differences(half.positions_deg).acceleration[:, 0]).max()
    assert a <= 0.5 * 620 * (1 + 1e-9)


moves = st.lists(st.floats(-170, 170, allow_nan=False), min_size=6, max_size=6)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(moves, st.floats(1, 100), st.floats(1, 100)), min_size=1, max_size=4))
def test_property_limits_hold_on_every_record(
    steps: list[tuple[list[float], float, float]],
) -> None:
    robot = model.Robot(id="R", model="KR30-3", source=model.SamplesSource(samples=[[0.0] * 6]),
                        joints={2: model.JointOverride(min_deg=-180, max_deg=180),
                                3: model.JointOverride(min_deg=-180, max_deg=180),
                                5: model.JointOverride(min_deg=-180, max_deg=180)})
    axes = ptp.axes_for(robot)
    prog = [{"ptp": q, "velocity_pct": v, "acceleration_pct": a} for q, v, a in steps]
    traj = ptp.generate(program(*prog, start=[0.0] * 6), axes)
    d = differences(traj.positions_deg)
    vmax = max(v for _, v, _ in steps) / 100
    amax = max(a for _, _, a in steps) / 100
    for j, ax in enumerate(axes):
        assert np.abs(d.velocity[:, j]).max() <= ax.max_velocity_deg_s * vmax * (1 + 1e-9)
        assert np.abs(d.acceleration[:, j]).max() <= ax.max_acceleration_deg_s2 * amax * (1 + 1e-9)
        assert np.abs(d.jerk[:, j]).max() <= ax.max_jerk_deg_s3 * amax * (1 + 1e-9)
    np.testing.assert_allclose(traj.positions_deg[-1], steps[-1][0], atol=1e-9)


def test_profile_is_smooth_and_exact() -> None:
    for limits in [(1.0, 3.0, 20.0), (10.0, 3.0, 20.0), (10.0, 100.0, 20.0), (0.5, 100, 1000)]:
        prof = ptp.profile(*limits)
        t = np.linspace(0, prof.duration_s, 20001)
        s = prof.position(t)
        v = np.gradient(s, t)
        assert s[0] == 0 and s[-1] == pytest.approx(1, abs=1e-12)
        assert np.abs(np.diff(s)).max() < 2 * limits[0] * (t[1] - t[0])  # no jumps
        assert v.max() <= limits[0] * (1 + 1e-6)
        np.testing.assert_allclose(s, 1 - s[::-1], atol=1e-9)  # braking mirrors accelerating


def test_dwells_zero_moves_and_the_default_start(axes: list[ptp.PtpAxis]) -> None:
    prog = model.ProgramSource.model_validate(
        {"program": [{"ptp": START}, {"wait_s": 0.1}, {"ptp": START}, {"ptp": END}]})
    traj = ptp.generate(prog, axes)
    np.testing.assert_array_equal(traj.positions_deg[0], START)
    n_dwell = round(0.1 / H_S)
    np.testing.assert_array_equal(traj.positions_deg[: n_dwell + 1], [START] * (n_dwell + 1))
    assert traj.n_records == 1 + n_dwell + round(1.164 / H_S)


@pytest.mark.parametrize(
    ("prog", "step", "field", "message"),
    [
        (program({"ptp": [0, 0, 0]}), 0, "ptp", "posture has 3 values"),
        (program({"wait_s": 1}, {"ptp": [-190, -90, 90, 0, -90, 0]}), 1, "ptp",
         "joint 1 at -190° is outside its range [-185, 185]"),
        (program({"ptp": END}, start=[0, 0, 200, 0, 0, 0]), None, "start", "joint 3 at 200°"),
        (program({"wait_s": 1}, start=None), None, "start", "dwells only"),
    ],
)
def test_program_errors_name_the_step(
    axes: list[ptp.PtpAxis], prog: model.ProgramSource, step: int | None, field: str, message: str
) -> None:
    with pytest.raises(ptp.ProgramError) as info:
        ptp.generate(prog, axes)
    assert (info.value.step, info.value.field) == (step, field)
    assert message in info.value.message
