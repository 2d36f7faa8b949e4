"""From a robot's entry in the cell file to its recorded cycle: one trajectory on the 12 ms grid
and the list of operations (motions and dwells) it is made of.

A robot either has one ``source``, split automatically at standstills, or an explicit list of
``operations`` whose motions are concatenated (each starting where the previous one ended).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np

from cellplan import model
from cellplan.errors import CellError, FormatError
from cellplan.trajectory import H_S, Trajectory, split_segments

MAX_JUMP_DEG = 5.0
"""Largest posture change between two 12 ms records that we accept (≈ 420 °/s)."""


@dataclass(frozen=True)
class CycleOperation:
    """One operation of a robot's cycle, as indices into the cycle's trajectory (inclusive)."""

    kind: Literal["motion", "dwell"]
    start: int
    stop: int
    duration_s: float
    name: str | None = None
    preserve: bool = False
    min_duration_s: float | None = None
    role: Literal["process", "wait"] | None = None


@dataclass(frozen=True)
class RobotCycle:
    robot_id: str
    trajectory: Trajectory
    operations: list[CycleOperation]

    @property
    def duration_s(self) -> float:
        return self.trajectory.duration_s


def load_cycle(loaded: model.LoadedCell, index: int) -> RobotCycle:
    """The recorded cycle of ``loaded.cell.robots[index]``; ``CellError`` on bad data."""
    robot = loaded.cell.robots[index]
    loc: tuple[str | int, ...] = ("robots", index)
    tol = loaded.cell.options.standstill_tol_deg
    n_joints = len(model.joint_specs(robot))
    if robot.source is not None:
        traj = load_trajectory(loaded, robot.source, (*loc, "source"), n_joints)
        ops = [
            CycleOperation(s.kind, s.start, s.stop, s.duration_s)
            for s in split_segments(traj, tol)
        ]
        ops = _apply_roles(loaded, robot, ops, loc)
        return RobotCycle(robot.id, traj, ops)
    assert robot.operations is not None
    return _concatenate(loaded, robot, robot.operations, loc, n_joints, tol)


def _apply_roles(
    loaded: model.LoadedCell,
    robot: model.Robot,
    ops: list[CycleOperation],
    loc: tuple[str | int, ...],
) -> list[CycleOperation]:
    dwells = [i for i, op in enumerate(ops) if op.kind == "dwell"]
    out = list(ops)
    for k, dr in enumerate(robot.dwell_roles):
        if dr.index >= len(dwells):
            raise loaded.error(
                f"dwell {dr.index} does not exist: the cycle has {len(dwells)} dwells",
                (*loc, "dwell_roles", k, "index"),
            )
        i = dwells[dr.index]
        o = out[i]
        out[i] = CycleOperation(o.kind, o.start, o.stop, o.duration_s, o.name, o.preserve,
                                o.min_duration_s, dr.role)
    return out


def _concatenate(
    loaded: model.LoadedCell,
    robot: model.Robot,
    operations: list[model.MotionOperation | model.DwellOperation],
    loc: tuple[str | int, ...],
    n_joints: int,
    tol: float,
) -> RobotCycle:
    pieces: list[np.ndarray] = []
    ops: list[CycleOperation] = []
    last: np.ndarray | None = None
    index = 0
    for k, op in enumerate(operations):
        oloc = (*loc, "operations", k)
        if isinstance(op, model.DwellOperation):
            if last is None:
                raise loaded.error("a cycle cannot start with a dwell: put a motion first", oloc)
            n = int(round(op.dwell_s / H_S))
            pieces.append(np.repeat(last[None, :], n, axis=0))
            ops.append(CycleOperation("dwell", index, index + n, n * H_S, op.name, False,
                                      op.min_s, op.role))
            index += n
            continue
        traj = load_trajectory(loaded, op.source, (*oloc, "source"), n_joints)
        q = traj.positions_deg
        if last is not None:
            gap = float(np.abs(q[0] - last).max())
            if gap > tol * 10:
                raise loaded.error(
                    f"motion starts {gap:.3f}° away from where the previous operation ended",
                    (*oloc, "source"),
                    hint="each motion must start at the previous motion's last posture",
                )
            q = q[1:]
        pieces.append(q)
        start = max(index, 0)
        stop = start + len(q) - (1 if last is None else 0)
        ops.append(CycleOperation("motion", start, stop, (stop - start) * H_S, op.name,
                                  op.preserve))
        index = stop
        last = traj.positions_deg[-1]
    positions = np.vstack(pieces)
    traj = Trajectory.on_grid(positions, source=robot.id)
    return RobotCycle(robot.id, traj, ops)


def load_trajectory(
    loaded: model.LoadedCell,
    source: model.Source,
    loc: tuple[str | int, ...],
    n_joints: int,
) -> Trajectory:
    """Read one source; a problem names the data file and line, or the cell file's line."""
    if isinstance(source, model.SamplesSource):
        try:
            arr = np.array(source.samples, dtype=float)
        except ValueError:
            raise loaded.error("samples must all have the same number of joints", loc) from None
        traj = Trajectory.on_grid(arr, source=f"{loaded.label} (samples)")
        label = loaded.label
    elif isinstance(source, model.EmiSource):
        from cellplan.io import emi

        path = loaded.resolve(source.emi)
        label = str(path)
        if not path.exists():
            raise loaded.error(f"data file '{source.emi}' not found (looked at {path})",
                               (*loc, "emi"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", emi.CrcMismatchWarning)
            traj = emi.read(path).trajectory
    else:
        raise loaded.error(f"source type {type(source).__name__} is not supported yet", loc)
    _check_shape(traj, n_joints, label, loaded, loc)
    return traj


def _check_shape(
    traj: Trajectory,
    n_joints: int,
    label: str,
    loaded: model.LoadedCell,
    loc: tuple[str | int, ...],
) -> None:
    if traj.n_joints != n_joints:
        raise loaded.error(
            f"{label} has {traj.n_joints} joints but the robot model has {n_joints}", loc
        )
    if traj.n_records < 1:
        raise FormatError("no records", file=label)
    steps = np.abs(np.diff(traj.positions_deg, axis=0))
    if len(steps):
        k = int(np.argmax(steps.max(axis=1)))
        if steps[k].max() > MAX_JUMP_DEG:
            j = int(np.argmax(steps[k]))
            raise FormatError(
                f"joint {j + 1} jumps {steps[k, j]:.2f}° in one 12 ms step between records "
                f"{k} and {k + 1}: no robot can move like that (max {MAX_JUMP_DEG}°/step)",
                file=label,
            )


__all__ = ["CellError", "CycleOperation", "RobotCycle", "load_cycle", "load_trajectory"]
