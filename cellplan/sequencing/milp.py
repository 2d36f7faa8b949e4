"""Models over the surrogate: the order MILP (highspy) and the exact convex score of one order
(CVXPY + Clarabel).

The MILP has a binary per pair of visits of two robots to one zone (1: the first of the pair
goes first) and big-M time constraints between their bookings; each robot's C/T³ terms are
replaced by tangent lines (``z_p ≥ c_p (4/T_k³ − 3 T_p/T_k⁴)``), which lie below the convex curve,
so the MILP optimum is a lower bound of the surrogate over all orders not yet excluded. Solving,
excluding the answer with a no-good cut and solving again lists orders by increasing bound.
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cellplan import iterations
from cellplan.retime.problem import CellProblem
from cellplan.sequencing.orders import VisitKey, ZoneOrder, visits_by_zone
from cellplan.sequencing.surrogate import RobotPieces, cell_pieces
from cellplan.zones import ZoneVisit

N_TANGENTS = 24
CAPACITY_SUBSETS_UP_TO = 8
"""Zones with at most this many visits get a capacity row for every subset of visits (else
for the pairs and the whole set)."""
MIP_REL_GAP = 1e-4
"""HiGHS stops within this of the optimum; the bound used is its dual bound (a valid lower bound
of every order not excluded yet), so a looser gap only lists orders less strictly by bound."""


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


Row = tuple[float, float, np.ndarray, np.ndarray]
"""A linear row over the duration columns: (lower, upper, column indices, values)."""


@dataclass
class TimingModel:
    """Durations as columns, linear rows over them, and per costed column a convex
    piecewise-linear lower bound of its cost (``cost ≥ alpha_k + beta_k · T``).

    Built from the convex surrogate (``surrogate_model``: pieces, ``c/T³`` tangents) or from
    the re-timing NLP's own value functions per solver block (``blockmodel``: ``exact`` then,
    a lower bound of the joint NLP itself). ``event(robot, index, late)`` is the time of a zone
    event as ``(columns, values, constant)``; ``None`` when the model has no such time.
    """

    lo: np.ndarray
    hi: np.ndarray
    rows: list[Row]
    lines: dict[int, tuple[np.ndarray, np.ndarray]]
    constant: float
    events: dict[tuple[str, int, bool], tuple[np.ndarray, np.ndarray, float]]
    exact: bool = False

    @property
    def n(self) -> int:
        return len(self.lo)

    def event(self, robot: str, index: int, late: bool) -> tuple[np.ndarray, np.ndarray, float]:
        return self.events[(robot, index, late)]


def surrogate_model(problem: CellProblem, visits: Sequence[ZoneVisit],
                    n_tangents: int = N_TANGENTS) -> TimingModel:
    """The convex surrogate (``surrogate``) as a ``TimingModel``: ``n_tangents`` tangents of each
    piece's ``c/T³`` between its shortest duration and the cycle time."""
    lay = _layout(problem, visits)
    cycle = problem.cycle_time_s
    coef = np.concatenate([p.coef for p in lay.pieces])
    lo = np.concatenate([p.min_s for p in lay.pieces])
    hi = np.minimum(np.concatenate([p.max_s for p in lay.pieces]), cycle)
    rows: list[Row] = []
    for p in lay.pieces:
        off = lay.offset[p.robot_id]
        rows.append((0.0, cycle, np.arange(off, off + p.n_pieces, dtype=np.int32),
                     np.ones(p.n_pieces)))
        for (a, b), olo, ohi in zip(p.op_pieces, p.op_min_s, p.op_max_s, strict=True):
            if b > a:
                rows.append((float(olo), float(min(ohi, cycle)),
                             np.arange(off + a, off + b, dtype=np.int32), np.ones(b - a)))
    lines: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    moving = np.flatnonzero(coef > 0)
    if len(moving):
        grid = np.geomspace(np.maximum(lo[moving], 1e-3), cycle, n_tangents, axis=1)
        alpha = coef[moving, None] * 4.0 / grid**3
        beta = -coef[moving, None] * 3.0 / grid**4
        for i, col in enumerate(moving):
            lines[int(col)] = (alpha[i], beta[i])
    events: dict[tuple[str, int, bool], tuple[np.ndarray, np.ndarray, float]] = {}
    for v in visits:
        for index in (v.enter_guard_index, v.leave_guard_index):
            row = lay.time_row(v.robot, index)
            nz = np.flatnonzero(row).astype(np.int32)
            for late in (False, True):
                events[(v.robot, index, late)] = (nz, row[nz], 0.0)
    return TimingModel(lo, hi, rows, lines, float(sum(p.constant for p in lay.pieces)), events)


class OrderMilp:
    """Lists zone orders by increasing lower bound of their cost.

    In: the cell problem (robots, cycle time, mode; its constraints are ignored), the shared
    visits and the zone margin; ``model`` the timing model (default: the convex surrogate,
    ``surrogate_model``). ``next()`` returns ``(order, bound)`` or ``None`` when no remaining
    order can be timed at all (deadlocks and cycle-time misses are infeasible here).

    The model is built once, directly in HiGHS (``highspy``); each ``next()`` adds one no-good
    row and re-solves the same model (CVXPY rebuilt and recompiled the whole problem for every
    order). ``add_lines`` tightens a column's cost bound between solves: the bounds of orders
    listed later can only rise, so every bound stays a lower bound of the orders not listed yet.
    """

    def __init__(self, problem: CellProblem, visits: Sequence[ZoneVisit], margin_s: float,
                 n_tangents: int = N_TANGENTS, model: TimingModel | None = None) -> None:
        _silence_highs_banner()
        import importlib

        hs: Any = importlib.import_module("highspy")
        self._hs = hs
        self.visits = list(visits)
        self.model = model if model is not None else surrogate_model(problem, self.visits,
                                                                     n_tangents)
        self.pairs = _pairs(self.visits)
        self.margin_s = margin_s
        self.cycle_time_s = problem.cycle_time_s
        self.n_solves = 0
        self.solve_s = 0.0
        md = self.model
        cycle = problem.cycle_time_s
        self.constant = md.constant
        costed = sorted(md.lines)
        self._zcol = {c: md.n + i for i, c in enumerate(costed)}
        n_t, n_z, n_y = md.n, len(costed), len(self.pairs)
        self._y0 = n_t + n_z  # first y column
        inf = hs.kHighsInf
        h = hs.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("log_to_console", False)
        h.setOptionValue("mip_rel_gap", MIP_REL_GAP)
        col_lo = np.concatenate([md.lo, np.zeros(n_z), np.zeros(n_y)])
        col_hi = np.concatenate([np.minimum(md.hi, cycle), np.full(n_z, inf), np.ones(n_y)])
        cost = np.concatenate([np.zeros(n_t), np.ones(n_z), np.zeros(n_y)])
        h.addCols(n_t + n_z + n_y, cost, col_lo, col_hi, 0, np.zeros(0, dtype=np.int32),
                  np.zeros(0, dtype=np.int32), np.zeros(0))
        if n_y:
            idx = np.arange(self._y0, self._y0 + n_y, dtype=np.int32)
            h.changeColsIntegrality(n_y, idx, np.full(n_y, hs.HighsVarType.kInteger))
        self._h = h
        rows: list[Row] = list(md.rows)
        for col in costed:
            rows += self._line_rows(col, *md.lines[col])
        # Either a leaves before b enters, or b leaves before a enters (big M on y). Each M is
        # the least that makes its row void when not chosen: from the earliest and latest
        # time of each event (an LP each over the timing rows), far tighter than the cycle.
        window = self._windows()
        for i, (a, b) in enumerate(self.pairs):
            yc = self._y0 + i
            for first, second, on in ((a, b, 1), (b, a, 0)):
                row, const = self._between(first, second)
                lo_gap = (window[(second.robot, second.enter_guard_index, False)][0]
                          - window[(first.robot, first.leave_guard_index, True)][1])
                big_m = max(margin_s - lo_gap, 0.0) + 1e-3
                nz = np.flatnonzero(row)
                # on = 1: row ≥ margin − M(1 − y); on = 0: row ≥ margin − M·y
                m_coef, lower = (-big_m, margin_s - big_m) if on else (big_m, margin_s)
                rows.append((lower - const, inf, np.append(nz, yc).astype(np.int32),
                             np.append(row[nz], m_coef)))
        rows += self._transitivity()
        rows += self._capacity(window)
        self._add_rows(rows)
        self._cut_rows: list[int] = []
        self._cut_lower: list[float] = []
        self.exhausted = False

    def _windows(self) -> dict[tuple[str, int, bool], tuple[float, float]]:
        """Earliest and latest time of every zone event under the timing rows alone."""
        hs = self._hs
        md = self.model
        h = hs.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("log_to_console", False)
        n = md.n
        h.addCols(n, np.zeros(n), md.lo, np.minimum(md.hi, self.cycle_time_s), 0,
                  np.zeros(0, dtype=np.int32), np.zeros(0, dtype=np.int32), np.zeros(0))
        if md.rows:
            rows = md.rows
            starts = np.cumsum([0] + [len(r[2]) for r in rows[:-1]]).astype(np.int32)
            idx = np.concatenate([r[2] for r in rows]).astype(np.int32)
            val = np.concatenate([r[3] for r in rows]).astype(float)
            h.addRows(len(rows), np.array([r[0] for r in rows]), np.array([r[1] for r in rows]),
                      len(idx), starts, idx, val)
        out: dict[tuple[str, int, bool], tuple[float, float]] = {}
        all_cols = np.arange(n, dtype=np.int32)
        for key, (cols, vals, const) in md.events.items():
            ends = []
            for sense in (1.0, -1.0):
                cost = np.zeros(n)
                np.add.at(cost, cols, sense * vals)
                h.changeColsCost(n, all_cols, cost)
                h.run()
                iterations.count("HiGHS", int(h.getInfo().simplex_iteration_count))
                if h.getModelStatus() != hs.HighsModelStatus.kOptimal:
                    ends.append(0.0 if sense > 0 else self.cycle_time_s)
                    continue
                ends.append(sense * float(h.getInfo().objective_function_value) + const)
            out[key] = (ends[0] - 1e-6, ends[1] + 1e-6)
        return out

    def _transitivity(self) -> list[Row]:
        """Zone orders are total orders: for visits a, b, c of three robots to one zone,
        a before b before c means a before c (rows on the pair binaries, valid for every
        order, so the MILP's relaxation is tighter and no bound is lost)."""
        index = {(a.key, b.key): i for i, (a, b) in enumerate(self.pairs)}
        inf = self._hs.kHighsInf

        def y(p: ZoneVisit, q: ZoneVisit) -> tuple[int, float, float]:
            """Column and affine form of 'p before q' (coefficient, constant)."""
            if (p.key, q.key) in index:
                return self._y0 + index[(p.key, q.key)], 1.0, 0.0
            return self._y0 + index[(q.key, p.key)], -1.0, 1.0

        out: list[Row] = []
        for vs in visits_by_zone(self.visits).values():
            for a, b, c in itertools.permutations(vs, 3):
                if len({a.robot, b.robot, c.robot}) < 3 or not (a.key < c.key):
                    continue
                # before(a,b) + before(b,c) − before(a,c) ≤ 1, and with the order reversed
                for p, q, r in ((a, b, c), (c, b, a)):
                    terms = [y(p, q), y(q, r), y(p, r)]
                    signs = [1.0, 1.0, -1.0]
                    cols = np.array([t[0] for t in terms], dtype=np.int32)
                    vals = np.array([s_ * t[1] for s_, t in zip(signs, terms, strict=True)])
                    const = sum(s_ * t[2] for s_, t in zip(signs, terms, strict=True))
                    out.append((-inf, 1.0 - const, cols, vals))
        return out

    def _capacity(self, window: dict[tuple[str, int, bool], tuple[float, float]]) -> list[Row]:
        """A zone holds one robot at a time: for any set S of its visits, the stays of S and
        the margins between robots fit between the earliest entry and the latest exit,

            Σ_S (t_leave − t_enter) ≤ max_S latest leave − min_S earliest entry
                                       − (robots in S − 1)·margin.

        Valid for every order (no binaries), so it lifts the bound of every node; without it
        the relaxation lets all robots stay in a zone at once."""
        inf = self._hs.kHighsInf
        out: list[Row] = []
        for vs in visits_by_zone(self.visits).values():
            if len({v.robot for v in vs}) < 2:
                continue
            k = len(vs)
            sizes = range(2, k + 1) if k <= CAPACITY_SUBSETS_UP_TO else (2, k)
            for size in sizes:
                for sub in itertools.combinations(vs, size):
                    robots = len({v.robot for v in sub})
                    if robots < 2:
                        continue
                    row = np.zeros(self.model.n)
                    const = 0.0
                    for v in sub:
                        li, lv, lc = self.model.event(v.robot, v.leave_guard_index, True)
                        ei, ev, ec = self.model.event(v.robot, v.enter_guard_index, False)
                        np.add.at(row, li, lv)
                        np.add.at(row, ei, -ev)
                        const += lc - ec
                    first = min(window[(v.robot, v.enter_guard_index, False)][0] for v in sub)
                    last = max(window[(v.robot, v.leave_guard_index, True)][1] for v in sub)
                    room = last - first - (robots - 1) * self.margin_s
                    nz = np.flatnonzero(row).astype(np.int32)
                    out.append((-inf, room - const, nz, row[nz]))
        return out

    def _between(self, first: ZoneVisit, second: ZoneVisit) -> tuple[np.ndarray, float]:
        """Dense row and constant of t_enter(second) − t_leave(first)."""
        ei, ev, ec = self.model.event(second.robot, second.enter_guard_index, False)
        li, lv, lc = self.model.event(first.robot, first.leave_guard_index, True)
        row = np.zeros(self.model.n)
        np.add.at(row, ei, ev)
        np.add.at(row, li, -lv)
        return row, ec - lc

    def _line_rows(self, col: int, alpha: np.ndarray, beta: np.ndarray) -> list[Row]:
        """z_col − beta_k T_col ≥ alpha_k."""
        z = self._zcol[col]
        return [(float(a), self._hs.kHighsInf, np.array([z, col], dtype=np.int32),
                 np.array([1.0, -float(b)])) for a, b in zip(alpha, beta, strict=True)]

    def add_lines(self, col: int, alpha: np.ndarray, beta: np.ndarray) -> None:
        """More lower lines of column ``col``'s cost (each must lie below it everywhere)."""
        self._add_rows(self._line_rows(col, alpha, beta))

    def _add_rows(self, rows: list[Row]) -> None:
        if not rows:
            return
        starts = np.cumsum([0] + [len(r[2]) for r in rows[:-1]]).astype(np.int32)
        idx = np.concatenate([r[2] for r in rows]).astype(np.int32)
        val = np.concatenate([r[3] for r in rows]).astype(float)
        self._h.addRows(len(rows), np.array([r[0] for r in rows]),
                        np.array([r[1] for r in rows]), len(idx), starts, idx, val)

    def durations(self) -> np.ndarray:
        """The duration columns of the last solve."""
        return np.asarray(self._h.getSolution().col_value, dtype=float)[: self.model.n]

    refine: Callable[[np.ndarray], dict[int, tuple[np.ndarray, np.ndarray]]] | None = None
    """Given the durations of a solve, new lines below the costs (``BlockBound.refine``);
    empty when the lines are tight there. Used by ``next`` and ``order_bound``."""
    max_rounds = 2
    """Tightening rounds of ``order_bound``; ``next`` does ``next_rounds``."""
    next_rounds = 0
    deadline: float | None = None
    """``time.perf_counter()`` after which no more tightening is done (bounds stay valid)."""

    def _late(self) -> bool:
        return self.deadline is not None and time.perf_counter() >= self.deadline

    stopped = False
    """The last solve ran out of time (``deadline``): the orders left are bounded below by
    ``rest_bound`` only."""
    rest_bound = -math.inf
    """A lower bound of every order not listed yet (the last solve's dual bound)."""
    MIN_RUN_S = 0.1

    def _run(self) -> bool:
        """Solve; True when the solve has an order (optimal, or cut by the deadline with one)."""
        hs, h = self._hs, self._h
        if self.deadline is not None:
            left = self.deadline - time.perf_counter()
            # HiGHS compares its limit with the run time summed over every run of this model
            h.setOptionValue("time_limit", float(h.getRunTime() + max(left, self.MIN_RUN_S)))
        else:  # (the deadline may have been lifted: no plan yet)
            h.setOptionValue("time_limit", float(hs.kHighsInf))
        t0 = time.perf_counter()
        h.run()
        iterations.count("HiGHS", int(h.getInfo().simplex_iteration_count))
        self.n_solves += 1
        self.solve_s += time.perf_counter() - t0
        status = h.getModelStatus()
        self.stopped = status == hs.HighsModelStatus.kTimeLimit
        if status == hs.HighsModelStatus.kOptimal:
            return True
        return bool(self.stopped and h.getSolution().value_valid)

    def _dual(self) -> float:
        info = self._h.getInfo()
        dual = float(getattr(info, "mip_dual_bound", -math.inf))
        return dual + self.constant if math.isfinite(dual) else -math.inf

    def _bound(self) -> float:
        """A lower bound of the model over what the last solve searched: the MIP's dual bound
        (never above its incumbent)."""
        if self.stopped:
            return self._dual()
        info = self._h.getInfo()
        value = float(info.objective_function_value)
        dual = float(getattr(info, "mip_dual_bound", value))
        if not math.isfinite(dual) or (dual <= 0 < value):
            dual = value  # no dual bound reported: an optimal solve's value is the bound
        return min(value, dual) + self.constant

    def _y_of(self, order: ZoneOrder) -> np.ndarray:
        rank = {k: i for _, keys in order.zones for i, k in enumerate(keys)}
        return np.array([1.0 if rank[a.key] < rank[b.key] else 0.0 for a, b in self.pairs])

    def _tighten(self) -> bool:
        """One outer-approximation step at the last solve's durations; True if lines were added."""
        if self.refine is None or self._late():
            return False
        new = self.refine(self.durations())
        for col, (a, b) in new.items():
            self.add_lines(col, a, b)
        return bool(new)

    def relax(self) -> None:
        """The pair binaries become continuous in [0, 1]: the model is an LP from now on (the
        branch and bound of ``branch.OrderTree`` fixes binaries by their bounds)."""
        n_y = len(self.pairs)
        if n_y:
            idx = np.arange(self._y0, self._y0 + n_y, dtype=np.int32)
            self._h.changeColsIntegrality(n_y, idx, np.full(n_y, self._hs.HighsVarType.kContinuous))
        # Each node changes bounds and adds rows: the dual simplex restarts from the last basis
        # (presolve would discard it).
        self._h.setOptionValue("presolve", "off")
        self._h.setOptionValue("solver", "simplex")
        # Devex pricing: cheaper iterations than the default's dual steepest edge on these
        # LPs (8x4 bench cell, 20 s of tree: 2.9k -> 3.5k nodes, same bounds per node)
        self._h.setOptionValue("simplex_dual_edge_weight_strategy", 1)

    def basis(self) -> tuple[Any, int, int]:
        """The last solve's simplex basis and the model's rows and columns then (to start a
        neighbouring LP from, ``set_basis``)."""
        return self._h.getBasis(), int(self._h.getNumRow()), int(self._h.getNumCol())

    def set_basis(self, taken: tuple[Any, int, int]) -> None:
        """Start the next solve from a basis of ``basis``; rows added since it was taken start
        basic (a valid basis of the grown model)."""
        hs = self._hs
        basis, n_row, n_col = taken
        now = int(self._h.getNumRow())
        if not basis.valid or n_row > now or n_col != int(self._h.getNumCol()):
            return
        if n_row < now:
            grown = hs.HighsBasis()
            grown.col_status = basis.col_status
            grown.row_status = [*basis.row_status, *[hs.HighsBasisStatus.kBasic] * (now - n_row)]
            grown.valid = True
            basis = grown
        self._h.setBasis(basis)

    def solve_fixed(self, fixed: np.ndarray, rounds: int) -> float | None:
        """The relaxation with the pair binaries ``fixed`` (1: first before second, 0: after,
        −1: free in [0, 1]), tightened at its solution up to ``rounds`` times: a lower bound of
        every order that agrees with ``fixed``. ``None`` if infeasible (no such order can be
        timed); ``nan`` if cut by the deadline before a value was known."""
        n_y = len(self.pairs)
        if n_y:
            idx = np.arange(self._y0, self._y0 + n_y, dtype=np.int32)
            lo = np.where(fixed == 1, 1.0, 0.0)
            hi = np.where(fixed == 0, 0.0, 1.0)
            self._h.changeColsBounds(n_y, idx, lo, hi)
        value = math.nan
        infeasible = (self._hs.HighsModelStatus.kInfeasible,
                      self._hs.HighsModelStatus.kUnboundedOrInfeasible)
        for round_ in range(rounds + 1):
            ok = self._run()
            if not ok and not self.stopped and self._h.getModelStatus() not in infeasible:
                self._h.clearSolver()  # numerical trouble: once more from scratch
                ok = self._run()
            if not ok:
                if self.stopped or self._h.getModelStatus() not in infeasible:
                    return value if round_ else math.nan  # unknown: nothing is dropped
                return None
            if self.stopped:
                return value
            value = float(self._h.getInfo().objective_function_value) + self.constant
            if round_ == rounds or not self._tighten():
                break
        return value

    def pair_gaps(self, durations: np.ndarray) -> np.ndarray:
        """Per pair (first, second) of ``pairs``: [t_enter(second) − t_leave(first) − margin,
        t_enter(first) − t_leave(second) − margin] at ``durations`` (≥ 0: that side holds)."""
        if self._gaps is None:
            rows, consts = [], []
            for a, b in self.pairs:
                for first, second in ((a, b), (b, a)):
                    row, const = self._between(first, second)
                    rows.append(row)
                    consts.append(const - self.margin_s)
            self._gaps = (np.array(rows).reshape(-1, self.model.n), np.array(consts))
        g, c = self._gaps
        return np.asarray(g @ durations + c).reshape(-1, 2)

    _gaps: tuple[np.ndarray, np.ndarray] | None = None

    def order_bound(self, order: ZoneOrder) -> float:
        """A lower bound of one order's cost: the model with that order's binaries fixed (an
        LP), tightened at its solution up to ``max_rounds`` times; ``inf`` if infeasible."""
        n_y = len(self.pairs)
        idx = np.arange(self._y0, self._y0 + n_y, dtype=np.int32)
        y = self._y_of(order)
        cuts = np.array(self._cut_rows, dtype=np.int32)
        if n_y:
            self._h.changeColsBounds(n_y, idx, y, y)
        if len(cuts):  # the order may have been listed (and cut off) already
            self._h.changeRowsBounds(len(cuts), cuts, np.full(len(cuts), -self._hs.kHighsInf),
                                     np.full(len(cuts), self._hs.kHighsInf))
        try:
            value = math.inf
            for _ in range(self.max_rounds + 1):
                if not self._run():
                    return math.inf
                value = float(self._h.getInfo().objective_function_value) + self.constant
                if not self._tighten():
                    break
            if self.refine is not None and self._run():
                value = float(self._h.getInfo().objective_function_value) + self.constant
            return value
        finally:
            if n_y:
                self._h.changeColsBounds(n_y, idx, np.zeros(n_y), np.ones(n_y))
            if len(cuts):
                self._h.changeRowsBounds(len(cuts), cuts, np.array(self._cut_lower),
                                         np.full(len(cuts), self._hs.kHighsInf))

    def order_durations(self, order: ZoneOrder, floor: dict[int, float]) -> np.ndarray | None:
        """Durations of one order's timing model: the LP with that order's binaries fixed and
        column ``c`` at least ``floor[c]`` (a heuristic: a plan's durations, not a bound).
        ``None`` if that LP has no solution."""
        n_y = len(self.pairs)
        idx = np.arange(self._y0, self._y0 + n_y, dtype=np.int32)
        md = self.model
        cols = np.array(sorted(floor), dtype=np.int32)
        lo0 = md.lo[cols]
        hi0 = np.minimum(md.hi[cols], self.cycle_time_s)
        lo = np.minimum(np.maximum(lo0, [floor[int(c)] for c in cols]), hi0)
        cuts = np.array(self._cut_rows, dtype=np.int32)
        inf = self._hs.kHighsInf
        if n_y:
            y = self._y_of(order)
            self._h.changeColsBounds(n_y, idx, y, y)
        if len(cols):
            self._h.changeColsBounds(len(cols), cols, lo, hi0)
        if len(cuts):
            self._h.changeRowsBounds(len(cuts), cuts, np.full(len(cuts), -inf),
                                     np.full(len(cuts), inf))
        try:
            return self.durations() if self._run() and not self.stopped else None
        finally:
            if n_y:
                self._h.changeColsBounds(n_y, idx, np.zeros(n_y), np.ones(n_y))
            if len(cols):
                self._h.changeColsBounds(len(cols), cols, lo0, hi0)
            if len(cuts):
                self._h.changeRowsBounds(len(cuts), cuts, np.array(self._cut_lower),
                                         np.full(len(cuts), inf))

    def next(self) -> tuple[ZoneOrder, float] | None:
        """The order of least bound not yet returned, then excluded; ``None`` when none is left.

        With ``refine``, the lines are tightened at the solution and the MILP solved again, up
        to ``next_rounds`` times, before the order is taken."""
        if self.exhausted or (self.stopped and self._late()):
            return None
        hs = self._hs
        for round_ in range(self.next_rounds + 1):
            if not self._run():
                if self.stopped:  # out of time before any order: only the dual bound is known
                    self.rest_bound = max(self.rest_bound, self._dual())
                else:
                    self.exhausted = True
                return None
            if self.stopped or round_ == self.next_rounds or not self._tighten():
                break
        bound = self._bound()
        self.rest_bound = max(self.rest_bound, bound)
        if not self.pairs:
            self.exhausted = True  # a single order: nothing to choose
            return ZoneOrder(tuple((z, tuple(v.key for v in vs))
                             for z, vs in sorted(visits_by_zone(self.visits).items()))), bound
        col = np.asarray(self._h.getSolution().col_value, dtype=float)
        y = np.round(col[self._y0 : self._y0 + len(self.pairs)]).astype(int)
        first = {(a.key, b.key): bool(yi) for (a, b), yi in zip(self.pairs, y, strict=True)}
        # No-good cut: sum over y=1 of (1 - y) + sum over y=0 of y >= 1.
        ones = y == 1
        vals = np.where(ones, -1.0, 1.0)
        self._cut_rows.append(int(self._h.getNumRow()))
        self._cut_lower.append(1.0 - float(ones.sum()))
        self._add_rows([(1.0 - float(ones.sum()), hs.kHighsInf,
                         np.arange(self._y0, self._y0 + len(y), dtype=np.int32), vals)])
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
    iterations.count("Clarabel", int(getattr(prob.solver_stats, "num_iters", 0) or 0))
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or t_var.value is None:
        return None
    durations = np.maximum(np.asarray(t_var.value, dtype=float), 0.0)
    per_robot = [durations[lay.offset[p.robot_id] : lay.offset[p.robot_id] + p.n_pieces]
                 for p in lay.pieces]
    cost = float(prob.value) + sum(p.constant for p in lay.pieces)
    return cost, lay.pieces, per_robot


__all__ = ["OrderMilp", "TimingModel", "exact_surrogate", "order_from_pairs", "surrogate_model"]
