"""A convex surrogate of the cell's cost as a function of the time each piece of path gets.

Each robot's path is cut into *pieces* at its operation boundaries and at every booking index of
its zone visits; a piece's duration ``T_p`` is the model's variable and the time of a cut is the
sum of the durations before it.

Cost of a motion. Parametrise a rest-to-rest motion by its weighted arc length s (weights w_j,
L the total). The squared weighted acceleration is at least s̈², and the least ∫ s̈² dt over a
duration T is 12 L²/T³ (a cubic time law), so ``C/T³`` with ``C = 12 L²`` bounds the motion's
acceleration cost from below, and is convex in T. A cut splits the motion at the fraction φ of
time the cubic law reaches it; piece p gets ``c_p = C φ_p⁴``, so that the pieces cost exactly
``C/T³`` when they keep those fractions and more when zone bookings force them off.

Durations follow the re-timing solver's rules (``cellplan.retime.blocks``): in ``full`` mode a
wait may shrink to zero, other dwells keep their time (or ``min_duration_s``), preserved motions
keep theirs; in ``sequential`` mode every operation keeps its duration. A motion piece is never
faster than the velocity limit allows. Every robot finishes within the cycle time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cellplan.retime.problem import CellProblem, RobotProblem
from cellplan.trajectory import H_S, Array, acceleration_cost

MIN_PIECE_S = 1e-4
"""Floor on a moving piece's duration, so that c/T³ stays finite."""


@dataclass(frozen=True)
class RobotPieces:
    """One robot's pieces: cut indices ``cuts`` (first 0, last n-1), per piece its coefficient,
    duration bounds; per operation the piece range and the bounds of its total duration."""

    robot_id: str
    cuts: np.ndarray  # int, increasing posture indices
    coef: Array  # c_p of c_p / T_p³
    min_s: Array
    max_s: Array
    original_s: Array
    op_pieces: list[tuple[int, int]]  # [first, last) piece of each operation
    op_min_s: Array
    op_max_s: Array
    constant: float  # cost of motions whose timing is kept

    @property
    def n_pieces(self) -> int:
        return len(self.coef)

    def cut_position(self, index: int) -> int:
        """Position of posture ``index`` in ``cuts``; ``KeyError`` if it is not a cut."""
        k = int(np.searchsorted(self.cuts, index))
        if k >= len(self.cuts) or self.cuts[k] != index:
            raise KeyError(index)
        return k


def _cubic_fraction(s: Array) -> Array:
    """τ in [0, 1] with 3τ² − 2τ³ = s (the cubic rest-to-rest law), for s in [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return np.asarray(0.5 - np.sin(np.arcsin(1.0 - 2.0 * s) / 3.0), dtype=float)


def robot_pieces(rp: RobotProblem, extra_cuts: Sequence[int], mode: str) -> RobotPieces:
    """Pieces of one robot, cut at its operation boundaries and at ``extra_cuts``."""
    q = rp.positions_deg
    n = len(q)
    w = np.asarray(rp.weights, dtype=float)
    vmax = np.asarray(rp.limits.velocity, dtype=float)
    cut_set = {0, n - 1} | {i for i in extra_cuts if 0 <= i < n}
    for op in rp.operations:
        cut_set |= {op.start, op.stop}
    cuts = np.array(sorted(cut_set), dtype=int)
    steps = np.diff(q, axis=0)  # step m goes from posture m to m+1
    step_len = np.sqrt((w * steps**2).sum(axis=1))
    step_min_s = (np.abs(steps) / vmax).max(axis=1) if len(steps) else np.zeros(0)
    m = len(cuts) - 1
    coef = np.zeros(m)
    min_s = np.zeros(m)
    max_s = np.full(m, np.inf)
    original_s = np.diff(cuts) * H_S
    op_pieces: list[tuple[int, int]] = []
    op_min = []
    op_max = []
    constant = 0.0
    for op in rp.operations:
        a = int(np.searchsorted(cuts, op.start))
        b = int(np.searchsorted(cuts, op.stop))
        op_pieces.append((a, b))
        dur = (op.stop - op.start) * H_S
        if op.kind == "motion":
            moving = float(step_len[op.start : op.stop].sum()) > 0
            if op.preserve or mode == "sequential":
                op_min.append(dur)
                op_max.append(dur)
            else:
                op_min.append(0.0)
                op_max.append(np.inf)
            if op.preserve:
                constant += acceleration_cost(q[op.start : op.stop + 1], w)
                continue
            if not moving:
                continue
            arc = np.concatenate([[0.0], np.cumsum(step_len[op.start : op.stop])])
            total = float(arc[-1])
            tau = _cubic_fraction(arc / total)
            phi = np.diff(tau[cuts[a : b + 1] - op.start])
            coef[a:b] = 12.0 * total**2 * phi**4
            for p in range(a, b):
                vmin = float(step_min_s[cuts[p] : cuts[p + 1]].sum())
                min_s[p] = max(vmin, MIN_PIECE_S) if coef[p] > 0 else vmin
        elif mode == "sequential":
            op_min.append(dur)
            op_max.append(dur)
        elif op.role == "wait":
            op_min.append(op.min_duration_s or 0.0)
            op_max.append(np.inf)
        else:
            op_min.append(dur if op.min_duration_s is None else op.min_duration_s)
            op_max.append(np.inf)
    return RobotPieces(rp.robot_id, cuts, coef, min_s, max_s, original_s, op_pieces,
                       np.array(op_min, dtype=float), np.array(op_max, dtype=float), constant)


def cell_pieces(problem: CellProblem, cuts_by_robot: dict[str, set[int]]) -> list[RobotPieces]:
    """Pieces of every robot of ``problem``, cut also at the indices its constraints use."""
    need = {rp.robot_id: set(cuts_by_robot.get(rp.robot_id, set())) for rp in problem.robots}
    for c in problem.constraints:
        need[c.first_robot].add(c.first_leave_index)
        need[c.second_robot].add(c.second_enter_index)
    return [robot_pieces(rp, sorted(need[rp.robot_id]), problem.mode) for rp in problem.robots]


def times_of_cuts(pieces: RobotPieces, durations_s: Array) -> Array:
    """Time of every cut given the piece durations (the robot starts at 0)."""
    return np.concatenate([[0.0], np.cumsum(durations_s)])


def posture_times(pieces: RobotPieces, durations_s: Array) -> Array:
    """Time of every posture: linear in the index inside each piece."""
    t_cuts = times_of_cuts(pieces, durations_s)
    idx = np.arange(int(pieces.cuts[-1]) + 1)
    return np.interp(idx, pieces.cuts, t_cuts)


def surrogate_cost(pieces: RobotPieces, durations_s: Array) -> float:
    """Σ c_p / T_p³ + the cost of kept motions."""
    moving = pieces.coef > 0
    return float((pieces.coef[moving] / durations_s[moving] ** 3).sum() + pieces.constant)


__all__ = [
    "RobotPieces",
    "cell_pieces",
    "posture_times",
    "robot_pieces",
    "surrogate_cost",
    "times_of_cuts",
]
