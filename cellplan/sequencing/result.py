"""What a sequencing search returns: every candidate order and the best one, as plain data."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cellplan.retime.problem import RetimeResult
from cellplan.sequencing.orders import ZoneOrder

DECOMPOSED = "decomposed"
"""``RetimeResult.message`` of a composed plan (``sequencing.compose``): every solver block
timed alone in the durations of the order's timing LP, not (yet) confirmed by the joint NLP."""
GRID_SCHEDULE = "grid_schedule"
"""``RetimeResult.message`` of an order timed from its schedule on the 12 ms grid
(``sequencing.pipeline.chained_candidate``), when the continuous model timed no order."""


@dataclass(frozen=True)
class Candidate:
    """One zone order and what became of it.

    ``status``: a solver status value (``ok``, ``infeasible``, ``solver_failed``, ``timeout``),
    ``deadlock`` / ``contradicts visit order`` (pruned on the precedence graph, ``cycle`` says
    why), ``bounded`` (not scored: its bound cannot beat the best) or ``not scored`` (time limit).
    ``lower_bound`` is the surrogate MILP bound when the MILP proposed the order.
    """

    order: ZoneOrder
    status: str
    cost: float | None
    lower_bound: float | None
    reason: str
    cycle: tuple[str, ...] | None
    result: RetimeResult | None

    @property
    def source(self) -> str | None:
        """What timed this order: ``joint_nlp``, ``decomposed`` (``sequencing.compose``: a
        safe timing whose cost is an upper bound of the order's joint optimum; for merged
        groups, when any group's is), ``grid_schedule`` (``GRID_SCHEDULE``), ``None`` without
        a timing."""
        if self.result is None or self.cost is None:
            return None
        tokens = self.result.message.split("; ")
        return (DECOMPOSED if DECOMPOSED in tokens else GRID_SCHEDULE if GRID_SCHEDULE in tokens
                else "joint_nlp")

    def to_dict(self) -> dict[str, object]:
        out: dict[str, object] = {
            "order": self.order.to_dict(),
            "label": self.order.label,
            "status": self.status,
            "cost": None if self.cost is None else round(self.cost, 6),
        }
        if self.source is not None:
            out["source"] = self.source
        if self.lower_bound is not None:
            out["lower_bound"] = round(self.lower_bound, 6)
        if self.reason:
            out["reason"] = self.reason
        if self.cycle is not None:
            out["cycle"] = list(self.cycle)
        return out


@dataclass(frozen=True)
class SearchResult:
    """The outcome of ``search``.

    ``proven``: no order left unscored could beat ``best``. ``gap`` is (best − lower bound)/best
    (0 when proven, ``inf`` when unknown). ``bound_scale`` is κ, the factor applied to surrogate
    bounds (MILP search only). ``timed_out``: the time limit stopped the search.
    ``bounds_valid``: the bounds are lower bounds of the objective the scorer minimises (false for
    the energy objective: the surrogate bounds its acceleration part only, so nothing is proven
    and no gap is stated). ``groups``: per zone-connected group (``sequencing.groups``) its robots,
    zones and search summary.
    """

    best: Candidate | None
    candidates: list[Candidate]
    strategy: str
    n_orders: int
    n_scored: int
    n_pruned: int
    lower_bound: float | None
    proven: bool
    gap: float | None
    elapsed_s: float
    bound_scale: float | None = None
    milp_solves: int = 0
    timed_out: bool = False
    bounds_valid: bool = True
    groups: list[dict[str, object]] = field(default_factory=list)
    first_plan_s: float | None = None
    """Seconds from the search's start to its first timed order (a safe plan); ``None`` when
    not recorded (exhaustive search, merged groups) or none was found."""

    @property
    def best_order(self) -> ZoneOrder | None:
        return None if self.best is None else self.best.order

    @property
    def best_result(self) -> RetimeResult | None:
        return None if self.best is None else self.best.result

    def sequence(self) -> dict[str, list[str]]:
        """Zone -> robot ids in entry order of the best order (empty without one)."""
        return {} if self.best is None else self.best.order.sequence()

    @property
    def gap_pct(self) -> float | None:
        """100 × ``gap``; ``None`` when no finite gap is known."""
        if self.gap is None or not math.isfinite(self.gap):
            return None
        return round(100 * self.gap, 4)

    def summary(self) -> dict[str, object]:
        """The figures a user reads: proven, best cost, best bound, gap."""
        def num(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else round(x, 6)

        return {
            "proven": self.proven,
            "best_cost": None if self.best is None else num(self.best.cost),
            "best_bound": num(self.lower_bound),
            "gap_pct": self.gap_pct,
            "best_source": None if self.best is None else self.best.source,
            "timed_out": self.timed_out,
            "n_scored": self.n_scored,
            "elapsed_s": round(self.elapsed_s, 3),
        }

    def to_dict(self) -> dict[str, object]:
        def num(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else round(x, 6)

        return {
            **self.summary(),
            "strategy": self.strategy,
            "n_orders": self.n_orders,
            "n_scored": self.n_scored,
            "n_pruned": self.n_pruned,
            "best": None if self.best is None else self.best.order.to_dict(),
            "best_cost": None if self.best is None else num(self.best.cost),
            "lower_bound": num(self.lower_bound),
            "proven": self.proven,
            "gap": num(self.gap) if self.gap is not None and math.isfinite(self.gap) else None,
            "bound_scale": num(self.bound_scale),
            "milp_solves": self.milp_solves,
            "elapsed_s": round(self.elapsed_s, 3),
            "bounds_valid": self.bounds_valid,
            "groups": self.groups,
        }


__all__ = ["DECOMPOSED", "Candidate", "SearchResult"]
