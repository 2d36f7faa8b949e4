"""Zone orders by increasing lower bound: a best-first branch and bound over pair precedences.

The order MILP (``milp.OrderMilp``) joins the orders of each pair of visits to a zone by big-M
rows; its root bound is that of the cell with the zones ignored, and HiGHS cannot tighten the
cost lines of the block model (``blockmodel``) inside its own tree. Here the tree is ours:

- a *node* fixes some pair precedences (1: the pair's first visit enters after the second
  leaves, 0: the reverse, −1: free); its bound is the relaxation with those binaries fixed (an
  LP over the block durations), tightened where its solution lands, so it is a lower bound of
  every order that agrees with the node;
- a node whose LP is infeasible holds no order that can be timed (a deadlock cycle, or waits that
  do not fit in the cycle time): it is dropped with that proof;
- a node whose LP solution already keeps every zone exclusive is a *leaf*: the order its times
  imply costs at least the node's bound, and no order of the node costs less; the order is listed
  and the node splits into the orders that differ from it (one child per free pair);
- otherwise the node branches on the pair that overlaps most.

Nodes are taken by least bound, children evaluated when taken (lazily), so orders come out by
increasing bound and the least bound in the heap (``rest_bound``) bounds every order not listed
yet. ``OrderTree`` has ``OrderMilp``'s listing interface (``next``, ``order_bound``,
``rest_bound``, ``exhausted``, ``n_solves``).
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cellplan.sequencing.milp import OrderMilp, order_from_pairs
from cellplan.sequencing.orders import ZoneOrder, visits_by_zone

TOL_S = 1e-6
"""A pair's side holds when its gap is at least −``TOL_S`` (the LP's feasibility tolerance)."""
NODE_ROUNDS = 1
"""Tightening rounds of the cost lines at a leaf's LP (8x4 bench cell, 20 s of tree: rest
bound 8.29e6 with 2 rounds, 8.56e6 with 1, 7.92e6 with none)."""


@dataclass(order=True)
class _Node:
    bound: float
    seq: int
    fixed: np.ndarray = field(compare=False)
    evaluated: bool = field(default=False, compare=False)
    order: ZoneOrder | None = field(default=None, compare=False)
    y: np.ndarray | None = field(default=None, compare=False)
    branch: int = field(default=-1, compare=False)
    version: int = field(default=-1, compare=False)
    basis: Any = field(default=None, compare=False)
    """The parent's simplex basis (this node's LP differs from the parent's in one bound: the
    dual simplex restarts close to its optimum), then this node's own."""


class OrderTree:
    """Best-first branch and bound on ``milp``'s model (made an LP, ``OrderMilp.relax``)."""

    def __init__(self, milp: OrderMilp, node_rounds: int = NODE_ROUNDS) -> None:
        self.milp = milp
        milp.relax()
        self.node_rounds = node_rounds
        self.warm = True
        """Each node's LP starts from its parent's basis."""
        self.visits = milp.visits
        self.n_pairs = len(milp.pairs)
        self._heap: list[_Node] = []
        self._seq = 0
        self.n_nodes = 0
        self.n_pruned = 0
        """Nodes dropped as infeasible (their LP has no timing: deadlocks among them)."""
        self.stopped = False
        self._stuck: list[float] = []
        self.version: Callable[[], int] = lambda: 0
        """How many times the cost lines' samples grew (``BlockBound.version``): a node
        evaluated before the last growth is evaluated again when taken."""
        md = milp.model
        self._enter = []
        for v in self.visits:
            cols, vals, const = md.event(v.robot, v.enter_guard_index, False)
            self._enter.append((cols, vals, const))
        self._push(-math.inf, np.full(self.n_pairs, -1, dtype=np.int8))

    @property
    def n_solves(self) -> int:
        return self.milp.n_solves

    @property
    def exhausted(self) -> bool:
        return not self._heap and not self._stuck

    @property
    def rest_bound(self) -> float:
        """A lower bound of every order not listed yet (``inf`` when none is left)."""
        bounds = list(self._stuck)
        if self._heap:
            bounds.append(self._heap[0].bound)
        return min(bounds, default=math.inf)

    @property
    def deadline(self) -> float | None:
        return self.milp.deadline

    def order_bound(self, order: ZoneOrder) -> float:
        return self.milp.order_bound(order)

    def _push(self, bound: float, fixed: np.ndarray, basis: Any = None) -> None:
        self._seq += 1
        heapq.heappush(self._heap, _Node(bound, self._seq, fixed, basis=basis))

    def _late(self) -> bool:
        d = self.milp.deadline
        return d is not None and time.perf_counter() >= d

    def _evaluate(self, node: _Node, rounds: int = 0, push: bool = True) -> bool:
        """Solve the node's LP; False when it is infeasible (dropped) or the deadline cut it
        (then it is pushed back unchanged and ``stopped`` is set). The cost lines are tightened
        only where a node's solution is a leaf (``node_rounds`` times; tightening every node
        costs 8x more time for about the same tree)."""
        if self.warm and node.basis is not None:
            self.milp.set_basis(node.basis)
        value = self.milp.solve_fixed(node.fixed, rounds)
        self.n_nodes += 1
        if value is None:
            self.n_pruned += 1
            return False
        if math.isnan(value):
            if self._late():
                self.stopped = True
                heapq.heappush(self._heap, node)
            else:  # HiGHS gave no answer: the node keeps its bound, set aside unexpanded
                self._stuck.append(node.bound)
            return False
        node.bound = max(node.bound, value)
        node.evaluated = True
        if self.warm:
            node.basis = self.milp.basis()
        node.version = self.version()
        node.order, node.y, node.branch = None, None, -1
        durations = self.milp.durations()
        gaps = self.milp.pair_gaps(durations)
        holds = gaps.max(axis=1)
        free = node.fixed < 0
        worst = np.where(free, holds, np.inf)
        if len(worst) and worst.min() < -TOL_S:
            node.branch = int(np.argmin(worst))
        elif not free.any():
            node.y = node.fixed.copy()
            node.order = order_from_pairs(self.visits, {
                (a.key, b.key): bool(yi) for (a, b), yi in zip(self.milp.pairs, node.y,
                                                                  strict=True)})
        else:
            order, y, bad = self._implied(durations, gaps)
            if order is None:
                node.branch = int(np.flatnonzero(free & bad)[0] if (free & bad).any()
                                  else np.flatnonzero(free)[0])
            else:
                node.order, node.y = order, y
        if node.order is not None and rounds == 0 and self.node_rounds > 0:
            return self._evaluate(node, self.node_rounds, push)
        if push:
            heapq.heappush(self._heap, node)
        return True

    def _implied(self, durations: np.ndarray, gaps: np.ndarray
                 ) -> tuple[ZoneOrder | None, np.ndarray, np.ndarray]:
        """The order of the visits' entry times, with its pair binaries, or ``None`` where a
        pair's side in that order does not hold (ties)."""
        enter = {}
        for v, (cols, vals, const) in zip(self.visits, self._enter, strict=True):
            enter[v.key] = float(vals @ durations[cols]) + const
        rank: dict[tuple[str, str, int], int] = {}
        zones = []
        for zone, vs in sorted(visits_by_zone(self.visits).items()):
            ranked = sorted(vs, key=lambda v: (enter[v.key], v.robot, v.visit))
            rank.update({v.key: i for i, v in enumerate(ranked)})
            zones.append((zone, tuple(v.key for v in ranked)))
        y = np.array([1 if rank[a.key] < rank[b.key] else 0 for a, b in self.milp.pairs],
                     dtype=np.int8)
        bad = gaps[np.arange(self.n_pairs), 1 - y] < -TOL_S
        if bad.any():
            return None, y, bad
        return ZoneOrder(tuple(zones)), y, bad

    def ready(self) -> bool:
        """The next order by bound is known (``next`` returns it without expanding a node)."""
        if not self._heap or self._late():
            return False
        top = self._heap[0]
        return top.evaluated and top.order is not None and top.version == self.version()

    def can_advance(self) -> bool:
        """More nodes can be expanded before the next order is known."""
        if not self._heap or self._late():
            return False
        top = self._heap[0]
        return not (top.evaluated and top.order is not None and top.version == self.version())

    def advance(self, until: float) -> None:
        """Expand nodes until ``until`` (``time.perf_counter``), the deadline, or until the least
        node is a leaf (the next order is known)."""
        while self._heap and time.perf_counter() < until and not self._late():
            top = self._heap[0]
            if top.evaluated and top.order is not None and top.version == self.version():
                return
            self._step()
            if self.stopped:
                return

    def _step(self) -> None:
        node = heapq.heappop(self._heap)
        if not node.evaluated or node.version != self.version():
            self._evaluate(node)
            return
        for side in (1, 0):
            fixed = node.fixed.copy()
            fixed[node.branch] = side
            self._push(node.bound, fixed, node.basis)

    def dive(self) -> tuple[ZoneOrder, float] | None:
        """A good order soon, for an incumbent: from the least node down, always into the child
        of lesser bound, to a leaf (the other children stay in the tree, and so does the leaf:
        it is listed again by ``next`` in its turn). ``None`` if the dive ends infeasible or at
        the deadline."""
        if not self._heap:
            return None
        node = heapq.heappop(self._heap)
        while True:
            if self._late():
                heapq.heappush(self._heap, node)
                return None
            if (not node.evaluated or node.version != self.version()) and not self._evaluate(
                    node, push=False):
                return None  # dropped as infeasible, or set aside (no answer)
            if node.order is not None:
                heapq.heappush(self._heap, node)
                return node.order, node.bound
            kids = []
            for side in (1, 0):
                fixed = node.fixed.copy()
                fixed[node.branch] = side
                self._seq += 1
                kid = _Node(node.bound, self._seq, fixed, basis=node.basis)
                if self._evaluate(kid, push=False):
                    kids.append(kid)
            if not kids:
                return None
            kids.sort()
            for other in kids[1:]:
                heapq.heappush(self._heap, other)
            node = kids[0]

    def next(self, until: float | None = None) -> tuple[ZoneOrder, float] | None:
        """The order of least bound not yet listed, then excluded from the tree; ``None`` when
        none is left, the deadline passed (``stopped``) or, with ``until``
        (``time.perf_counter``), when the next order is not known by then."""
        while self._heap:
            if self._late():
                self.stopped = True
                return None
            if until is not None and time.perf_counter() >= until:
                return None
            top = self._heap[0]
            if not (top.evaluated and top.order is not None and top.version == self.version()):
                self._step()
                if self.stopped:
                    return None
                continue
            node = heapq.heappop(self._heap)
            assert node.order is not None and node.y is not None
            # Every other order of this node differs from this one in some free pair: the
            # first such pair (in pair order) splits them into disjoint children.
            fixed = node.fixed.copy()
            for i in np.flatnonzero(node.fixed < 0):
                child = fixed.copy()
                child[i] = 1 - node.y[i]
                self._push(node.bound, child, node.basis)
                fixed[i] = node.y[i]
            return node.order, node.bound
        return None


__all__ = ["OrderTree"]
