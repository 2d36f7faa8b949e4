"""CVXPY models over the surrogate: the order MILP (HiGHS) and the exact convex score of one order.

The MILP has a binary per pair of visits of two robots to one zone (1: the first of the pair
goes first) and big-M time constraints between their bookings; each robot's C/T³ terms are
replaced by tangent lines (``z_p ≥ c_p (4/T_k³ − 3 T_p/T_k⁴)``), which lie below the convex curve,
so the MILP optimum is a lower bound of the surrogate over all orders not yet excluded. Solving,
excluding the answer with a no-good cut and solving again lists orders by increasing bound.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cellplan.retime.problem import CellProblem
from cellplan.sequencing.orders import VisitKey, ZoneOrder, visits_by_zone
from cellplan.sequencing.surrogate import RobotPieces, cell_pieces
from cellplan.zones import ZoneVisit

N_TANGENTS = 24
MIP_REL_GAP = 1e-7


def _cvxpy() -> Any:
    """CVXPY, imported on first use (its typing is partial: treat it as ``Any``)."""
    import importlib

    _silence_highs_banner()
    return importlib.import_module("cvxpy")


_BANNER_DONE = False


def _silence_highs_banner() -> None:
    """HiGHS prints a banner on stdout at its first use in a process; swallow it once, so that
    the CLI's output (and a JSON on stdout) stays clean."""
    global _BANNER_DONE
    if _BANNER_DONE:
        return
    import importlib
    import os
    import sys

    highspy: Any = importlib.import_module("highspy")
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)
    _BANNER_DONE = True


@dataclass(frozen=True)
class _Layout:
    """All robots' piece durations as one vector; event time rows over it."""

    pieces: list[RobotPieces]
    offset: dict[str, int]
    n: int

    def time_row(self, robot: str, index: int) -> np.ndarray:
        """Row r with r @ T = time at which ``robot`` passes posture ``index`` (a cut)."""
        rp = next(p for p in self.pieces if p.robot_id == robot)
        k = rp.cut_position(index)
        row = np.zeros(self.n)
        row[self.offset[robot] : self.offset[robot] + k] = 1.0
        return row


def _layout(problem: CellProblem, visits: Sequence[ZoneVisit]) -> _Layout:
    cuts: dict[str, set[int]] = {}
    for v in visits:
        cuts.setdefault(v.robot, set()).update({v.enter_guard_index, v.leave_guard_index})
    pieces = cell_pieces(problem, cuts)
    offset: dict[str, int] = {}
    n = 0
    for p in pieces:
        offset[p.robot_id] = n
        n += p.n_pieces
    return _Layout(pieces, offset, n)


def _timing_constraints(lay: _Layout, t_var: Any, cycle_time_s: float) -> list[Any]:
    """Bounds of pieces and operations, and every robot done within the cycle time."""
    lo = np.concatenate([p.min_s for p in lay.pieces])
    hi = np.minimum(np.concatenate([p.max_s for p in lay.pieces]), cycle_time_s)
    cons: list[Any] = [t_var >= lo, t_var <= hi]
    rows, op_lo, op_hi = [], [], []
    for p in lay.pieces:
        off = lay.offset[p.robot_id]
        total = np.zeros(lay.n)
        total[off : off + p.n_pieces] = 1.0
        rows.append(total)
        op_lo.append(0.0)
        op_hi.append(cycle_time_s)
        for (a, b), olo, ohi in zip(p.op_pieces, p.op_min_s, p.op_max_s, strict=True):
            if b <= a:
                continue
            row = np.zeros(lay.n)
            row[off + a : off + b] = 1.0
            rows.append(row)
            op_lo.append(float(olo))
            op_hi.append(float(min(ohi, cycle_time_s)))
    a_mat = np.array(rows)
    cons += [a_mat @ t_var >= np.array(op_lo), a_mat @ t_var <= np.array(op_hi)]
    return cons


def _pairs(visits: Sequence[ZoneVisit]) -> list[tuple[ZoneVisit, ZoneVisit]]:
    out = []
    for vs in visits_by_zone(visits).values():
        for a, b in itertools.combinations(vs, 2):
            if a.robot != b.robot:
                out.append((a, b))
    return out


def order_from_pairs(
    visits: Sequence[ZoneVisit], first: dict[tuple[VisitKey, VisitKey], bool]
) -> ZoneOrder:
    """The zone order where ``first[(a, b)]`` says a enters before b (same robot: path order)."""
    zones = []
    for zone, vs in sorted(visits_by_zone(visits).items()):
        def before(a: ZoneVisit, b: ZoneVisit) -> bool:
            if a.robot == b.robot:
                return a.visit < b.visit
            if (a.key, b.key) in first:
                return first[(a.key, b.key)]
            return not first[(b.key, a.key)]

        ranked = sorted(vs, key=lambda v: sum(before(o, v) for o in vs if o is not v))
        zones.append((zone, tuple(v.key for v in ranked)))
    return ZoneOrder(tuple(zones))


class OrderMilp:
    """Lists zone orders by increasing surrogate lower bound.

    In: the cell problem (robots, cycle time, mode; its constraints are ignored), the shared
    visits and the zone margin. ``next()`` returns ``(order, bound)`` or ``None`` when no
    remaining order can be timed at all (deadlocks and cycle-time misses are infeasible here).
    """

    def __init__(self, problem: CellProblem, visits: Sequence[ZoneVisit], margin_s: float,
                 n_tangents: int = N_TANGENTS) -> None:
        cp = _cvxpy()

        self.visits = list(visits)
        self.lay = _layout(problem, self.visits)
        self.pairs = _pairs(self.visits)
        self.margin_s = margin_s
        self.cycle_time_s = problem.cycle_time_s
        self.n_solves = 0
        self.solve_s = 0.0
        lay = self.lay
        self.t_var = cp.Variable(lay.n, name="T")
        self.y_var = cp.Variable(len(self.pairs), boolean=True, name="y") if self.pairs else None
        cons = _timing_constraints(lay, self.t_var, problem.cycle_time_s)
        coef = np.concatenate([p.coef for p in lay.pieces])
        lo = np.concatenate([p.min_s for p in lay.pieces])
        moving = np.flatnonzero(coef > 0)
        self.constant = float(sum(p.constant for p in lay.pieces))
        obj: Any = 0.0
        if len(moving):
            z = cp.Variable(len(moving), name="z")
            grid = np.geomspace(np.maximum(lo[moving], 1e-3), problem.cycle_time_s, n_tangents,
                                axis=1)  # (pieces, K) tangent points
            alpha = coef[moving, None] * 4.0 / grid**3
            beta = coef[moving, None] * 3.0 / grid**4
            tm = self.t_var[moving]
            for k in range(n_tangents):
                cons.append(z >= alpha[:, k] - cp.multiply(beta[:, k], tm))
            cons.append(z >= 0)
            obj = cp.sum(z)
        if self.y_var is not None:
            big_m = problem.cycle_time_s + margin_s + 1.0
            ea = np.array([lay.time_row(a.robot, a.enter_guard_index) for a, _ in self.pairs])
            la = np.array([lay.time_row(a.robot, a.leave_guard_index) for a, _ in self.pairs])
            eb = np.array([lay.time_row(b.robot, b.enter_guard_index) for _, b in self.pairs])
            lb = np.array([lay.time_row(b.robot, b.leave_guard_index) for _, b in self.pairs])
            y = self.y_var
            cons.append((eb - la) @ self.t_var >= margin_s - big_m * (1 - y))
            cons.append((ea - lb) @ self.t_var >= margin_s - big_m * y)
        self.constraints = cons
        self.objective = cp.Minimize(obj)
        self.cuts: list[Any] = []
        self.exhausted = False

    def next(self) -> tuple[ZoneOrder, float] | None:
        """The order of least bound not yet returned, then excluded; ``None`` when none is left."""
        cp = _cvxpy()

        if self.exhausted:
            return None
        prob = cp.Problem(self.objective, self.constraints + self.cuts)
        prob.solve(solver=cp.HIGHS, mip_rel_gap=MIP_REL_GAP, output_flag=False,
                   log_to_console=False)
        self.n_solves += 1
        self.solve_s += float(prob.solver_stats.solve_time or 0.0)
        if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            self.exhausted = True
            return None
        bound = float(prob.value) + self.constant
        if self.y_var is None:
            self.exhausted = True  # a single order: nothing to choose
            return ZoneOrder(tuple((z, tuple(v.key for v in vs))
                             for z, vs in sorted(visits_by_zone(self.visits).items()))), bound
        y = np.round(np.asarray(self.y_var.value, dtype=float)).astype(int)
        first = {(a.key, b.key): bool(yi) for (a, b), yi in zip(self.pairs, y, strict=True)}
        ones = y == 1
        self.cuts.append(
            cp.sum(1 - self.y_var[np.flatnonzero(ones)]) + cp.sum(self.y_var[np.flatnonzero(~ones)])
            >= 1
        )
        return order_from_pairs(self.visits, first), bound


def exact_surrogate(
    problem: CellProblem,
) -> tuple[float, list[RobotPieces], list[np.ndarray]] | None:
    """Least surrogate cost of ``problem`` with its zone constraints (one fixed order).

    Out: the cost, the pieces and their optimal durations per robot; ``None`` if infeasible.
    Solved as a convex program (``cp.power(T, -3)``) with Clarabel.
    """
    cp = _cvxpy()

    lay = _layout(problem, [])
    t_var = cp.Variable(lay.n, name="T")
    cons = _timing_constraints(lay, t_var, problem.cycle_time_s)
    for c in problem.constraints:
        row = (lay.time_row(c.second_robot, c.second_enter_index)
               - lay.time_row(c.first_robot, c.first_leave_index))
        cons.append(row @ t_var >= c.margin_s)
    coef = np.concatenate([p.coef for p in lay.pieces])
    moving = np.flatnonzero(coef > 0)
    obj = cp.sum(cp.multiply(coef[moving], cp.power(t_var[moving], -3))) if len(moving) else 0.0
    prob = cp.Problem(cp.Minimize(obj), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate": status says so
        prob.solve(solver=cp.CLARABEL)
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or t_var.value is None:
        return None
    durations = np.maximum(np.asarray(t_var.value, dtype=float), 0.0)
    per_robot = [durations[lay.offset[p.robot_id] : lay.offset[p.robot_id] + p.n_pieces]
                 for p in lay.pieces]
    cost = float(prob.value) + sum(p.constant for p in lay.pieces)
    return cost, lay.pieces, per_robot


__all__ = ["OrderMilp", "exact_surrogate", "order_from_pairs"]
