"""Sequencing: orders, deadlock pruning on hand-made graphs, MILP search = exhaustive search,
and no output ever puts two robots in one zone (scored with the convex surrogate: fast)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cellplan import zones
from cellplan.sequencing import (
    all_orders,
    constraints_of,
    count_orders,
    find_deadlock,
    order_from_sequence,
    score_surrogate,
    search,
    synthetic,
)
from cellplan.trajectory import H_S
from cellplan.zones import ZoneVisit


def visit(robot: str, zone: str, enter: int, leave: int, k: int = 0) -> ZoneVisit:
    return ZoneVisit(robot, zone, k, enter, leave, enter * H_S, leave * H_S, enter - 1, leave + 1)


# R1 holds X while it enters Y; R2 holds Y while it enters X (the classic deadlock pattern).
HOLD = [visit("R1", "X", 10, 50), visit("R1", "Y", 30, 70),
        visit("R2", "Y", 10, 50), visit("R2", "X", 30, 70)]
# The same zones, visited one after the other (no holding).
SWAP = [visit("R1", "X", 10, 20), visit("R1", "Y", 30, 40),
        visit("R2", "Y", 10, 20), visit("R2", "X", 30, 40)]


def test_all_orders_is_every_combination_of_per_zone_permutations() -> None:
    three = [visit(r, "X", 10, 20) for r in ("A", "B", "C")] + [visit("A", "Y", 30, 40),
                                                                visit("B", "Y", 30, 40)]
    orders = list(all_orders(three))
    assert len(orders) == count_orders(three) == 12
    assert len({o.label for o in orders}) == 12


def test_hold_and_wait_in_opposite_orders_is_a_deadlock_with_its_cycle() -> None:
    dead = find_deadlock(HOLD, order_from_sequence(HOLD, {"X": ["R1", "R2"], "Y": ["R2", "R1"]}))
    assert dead is not None and dead.kind == "deadlock"
    assert set(dead.cycle) >= {"R1 leaves X", "R2 enters X", "R2 leaves Y", "R1 enters Y"}
    assert dead.reason.startswith("deadlock: ")
    ok = order_from_sequence(HOLD, {"X": ["R1", "R2"], "Y": ["R1", "R2"]})
    assert find_deadlock(HOLD, ok) is None


def test_swapping_zones_without_holding_is_no_deadlock() -> None:
    swap = order_from_sequence(SWAP, {"X": ["R1", "R2"], "Y": ["R2", "R1"]})
    assert find_deadlock(SWAP, swap) is None
    # R2 first in X and R1 first in Y: each would need the other's second visit first.
    assert find_deadlock(SWAP, order_from_sequence(SWAP, {"X": ["R2", "R1"],
                                                          "Y": ["R1", "R2"]})) is not None


def test_an_order_against_a_robots_own_visit_order_is_pruned() -> None:
    twice = [visit("R1", "X", 10, 20, 0), visit("R1", "X", 40, 50, 1), visit("R2", "X", 30, 35)]
    bad = order_from_sequence(twice, {"X": ["R1#1", "R2", "R1"]})
    dead = find_deadlock(twice, bad)
    assert dead is not None and dead.kind == "contradicts visit order"
    good = order_from_sequence(twice, {"X": ["R1", "R2", "R1#1"]})
    assert find_deadlock(twice, good) is None
    cons = constraints_of(good, twice)
    assert [(c.first[0], c.first_leave_index, c.second[0], c.second_enter_index)
            for c in cons] == [("R1", 21, "R2", 29), ("R2", 36, "R1", 39)]


def test_order_from_sequence_refuses_a_wrong_list() -> None:
    with pytest.raises(ValueError, match="zone X"):
        order_from_sequence(HOLD, {"X": ["R1"], "Y": ["R1", "R2"]})


@pytest.mark.parametrize("seed", range(4))
def test_milp_search_equals_exhaustive_search_on_random_small_cells(seed: int) -> None:
    cell = synthetic.random_cell(3, 2, 2, seed, hold_probability=0.5)
    ex = search(cell.problem, cell.visits, margin_s=0.1, scorer=score_surrogate,
                strategy="exhaustive")
    mi = search(cell.problem, cell.visits, margin_s=0.1, scorer=score_surrogate,
                strategy="milp", bound_scale=1.0)
    assert ex.proven and mi.proven
    assert ex.best is not None and mi.best is not None
    assert mi.best.cost == pytest.approx(ex.best.cost, rel=1e-5)
    assert mi.n_scored <= ex.n_scored
    pruned = [c for c in ex.candidates if c.cycle is not None]
    assert ex.n_pruned == len(pruned) and all(c.cost is None for c in pruned)
    # every order the graph pruned is also impossible for the timing model
    for c in pruned[:3]:
        from cellplan.sequencing import problem_for

        p = problem_for(cell.problem, c.order, cell.visits, 0.1)
        assert score_surrogate(p).status.value == "infeasible"


def records_of(times_s: np.ndarray, positions_deg: np.ndarray, end_s: float) -> np.ndarray:
    """12 ms records of a timed path (straight between postures, held after the end)."""
    grid = np.arange(round(end_s / H_S) + 1) * H_S
    t = np.maximum.accumulate(times_s)
    idx = np.arange(len(t), dtype=float)
    # times may repeat at dwells; interpolate the posture index over time
    keep = np.concatenate([[True], np.diff(t) > 1e-12])
    s = np.interp(grid, t[keep], idx[keep])
    lo = np.floor(s).astype(int)
    hi = np.minimum(lo + 1, len(t) - 1)
    f = (s - lo)[:, None]
    return positions_deg[lo] * (1 - f) + positions_deg[hi] * f


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(robots=st.integers(2, 3), n_zones=st.integers(1, 3), seed=st.integers(0, 10_000),
       hold=st.floats(0.0, 1.0))
def test_no_output_ever_puts_two_robots_in_one_zone(robots: int, n_zones: int, seed: int,
                                                    hold: float) -> None:
    cell = synthetic.random_cell(robots, n_zones, 2, seed, hold_probability=hold)
    found = search(cell.problem, cell.visits, margin_s=0.1, scorer=score_surrogate,
                   max_exhaustive=8)
    if found.best is None:  # nothing fits the cycle time: nothing is output
        assert all(c.cost is None for c in found.candidates)
        return
    result = found.best.result
    assert result is not None
    records = {rp.robot_id: records_of(result.timings[rp.robot_id], rp.positions_deg,
                                       cell.problem.cycle_time_s)
               for rp in cell.problem.robots}
    assert zones.check_occupancy(records, cell.zones, margin_s=0.1 - 1e-6) == []
