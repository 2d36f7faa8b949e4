"""A primal heuristic for the order search: better orders near a good one, found cheaply.

The tree (``branch.OrderTree``) lists orders by increasing bound, which on a large cell takes
thousands of LPs per order, and its dives tend to end at the same leaf. Meanwhile the bound of
one given order (its timing LP with the order fixed, ``OrderMilp.order_bound``) costs a few
LPs and lies close to its joint NLP cost (within 0.2–2 % on the scored orders of the 8x4 and
12x6 bench cells). ``LocalSearch`` walks from an order to a neighbour of lower bound: two
visits of different robots that follow each other in one zone swap places. Orders it finds
are only candidates: they are composed and scored like any other; nothing is proven by them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence

from cellplan.sequencing.graph import find_deadlock, robot_graph
from cellplan.sequencing.orders import ZoneOrder
from cellplan.zones import ZoneVisit

GAIN = 1e-4
"""A neighbour is taken when its bound is at least this much (relative) lower."""


def neighbours(order: ZoneOrder) -> Iterator[ZoneOrder]:
    """Orders that differ from ``order`` by one swap of consecutive visits of two robots in
    one zone."""
    for z, (zone, keys) in enumerate(order.zones):
        for i in range(len(keys) - 1):
            if keys[i][0] == keys[i + 1][0]:
                continue  # one robot's own visits keep their path order
            swapped = (*keys[:i], keys[i + 1], keys[i], *keys[i + 2 :])
            yield ZoneOrder((*order.zones[:z], (zone, swapped), *order.zones[z + 1 :]))


class LocalSearch:
    """First-improvement descent over ``neighbours`` by ``bound`` (``inf``: cannot be timed)."""

    def __init__(self, visits: Sequence[ZoneVisit], bound: Callable[[ZoneOrder], float]
                 ) -> None:
        self.visits = list(visits)
        self.bound = bound
        self._graph = robot_graph(self.visits)
        self._seen: set[str] = set()
        self.at: tuple[ZoneOrder, float] | None = None
        self._todo: Iterator[ZoneOrder] | None = None
        self.n_bounds = 0

    def start(self, order: ZoneOrder, bound: float) -> None:
        """Walk on from ``order`` (whose bound is ``bound``)."""
        if self.at is not None and self.at[0] == order:
            return
        self.at = (order, bound)
        self._seen.add(order.label)
        self._todo = neighbours(order)

    @property
    def stuck(self) -> bool:
        """Every neighbour of the current order was tried: a local minimum."""
        return self._todo is None

    def step(self, until: float) -> tuple[ZoneOrder, float] | None:
        """The first neighbour of lower bound found by ``until`` (``time.perf_counter``), which
        becomes the current order; ``None`` when none was found by then."""
        if self.at is None or self._todo is None:
            return None
        bound = self.at[1]
        for nb in self._todo:
            if nb.label in self._seen:
                continue
            self._seen.add(nb.label)
            if find_deadlock(self.visits, nb, self._graph) is None:
                self.n_bounds += 1
                b = self.bound(nb)
                if math.isfinite(b) and b < bound * (1 - GAIN):
                    self.at = (nb, b)
                    self._todo = neighbours(nb)
                    return nb, b
            if time.perf_counter() >= until:
                return None
        self._todo = None
        return None


__all__ = ["LocalSearch", "neighbours"]
