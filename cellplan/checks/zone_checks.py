"""Checks of the shared zones against the recorded paths: unused zones, orders that deadlock.

The visits are read from the original paths as the pipeline reads them (``cellplan.zones``).
An order of the zones is impossible when its precedence graph has a cycle (a deadlock,
``cellplan.sequencing.graph``) or when it puts a visit after another robot's although that visit
starts at t = 0 (the robot's cycle starts inside the zone: nobody can be there before it).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Mapping, Sequence

from cellplan import model
from cellplan.checks.cycles import LoadedRobot
from cellplan.checks.problem import Problem, at
from cellplan.zones import ZoneVisit, robot_visits, shared_visits

MAX_ORDERS = 2000
"""Orders tried before giving up on proving that all of them deadlock (then: no finding)."""


def zone_visits(
    loaded: model.LoadedCell, robots: Sequence[LoadedRobot]
) -> dict[str, list[ZoneVisit]]:
    """Robot id -> its visits on the original path (robots whose boxes are broken: none)."""
    out: dict[str, list[ZoneVisit]] = {}
    for lr in robots:
        traj = lr.cycle.trajectory
        try:
            out[lr.cycle.robot_id] = robot_visits(
                lr.cycle.robot_id, traj.times_s, traj.positions_deg, loaded.cell.zones
            )
        except ValueError:
            out[lr.cycle.robot_id] = []  # a box static checks reported (bad joint or min > max)
    return out


def check_zones(
    loaded: model.LoadedCell,
    robots: Sequence[LoadedRobot],
    visits: Mapping[str, Sequence[ZoneVisit]],
) -> Iterator[Problem]:
    loaded_ids = {lr.cycle.robot_id for lr in robots}
    if len(loaded_ids) < len(loaded.cell.robots):
        return  # a robot's data did not load: its visits are unknown
    yield from _unused(loaded, visits)
    yield from _deadlocks(loaded, [v for vs in visits.values() for v in vs])


def _unused(
    loaded: model.LoadedCell, visits: Mapping[str, Sequence[ZoneVisit]]
) -> Iterator[Problem]:
    for k, zone in enumerate(loaded.cell.zones):
        entering = {rid for rid, vs in visits.items() if any(v.zone == zone.name for v in vs)}
        if not entering:
            yield at(loaded, ("zones", k), "zone-unused",
                     f"no robot ever enters zone '{zone.name}': it constrains nothing",
                     severity="warning", hint="check its box against the robots' paths")
            continue
        for rid in zone.robots or {}:
            if rid in visits and rid not in entering:
                yield at(loaded, ("zones", k, "robots", rid), "zone-not-entered",
                         f"robot '{rid}' has a box in zone '{zone.name}' but never enters it",
                         severity="warning")


def starts_inside_conflicts(visits: Sequence[ZoneVisit]) -> dict[str, list[str]]:
    """Zone -> robots whose cycle starts inside it, for zones where two or more do."""
    by_zone: dict[str, set[str]] = {}
    for v in visits:
        if v.enter_index == 0:
            by_zone.setdefault(v.zone, set()).add(v.robot)
    return {z: sorted(rs) for z, rs in by_zone.items() if len(rs) > 1}


def order_possible(visits: Sequence[ZoneVisit], order: object, base: object) -> str | None:
    """None when ``order`` can be timed, else the reason."""
    from cellplan.sequencing.graph import find_deadlock
    from cellplan.sequencing.orders import ZoneOrder

    assert isinstance(order, ZoneOrder)
    starts = {v.key for v in visits if v.enter_index == 0}
    for zone, keys in order.zones:
        for i, key in enumerate(keys):
            if key in starts and any(k[0] != key[0] for k in keys[:i]):
                return f"{key[0]} starts inside {zone} but is not first there"
    dead = find_deadlock(visits, order, base)
    return dead.reason if dead is not None else None


def _deadlocks(loaded: model.LoadedCell, all_visits: Sequence[ZoneVisit]) -> Iterator[Problem]:
    from cellplan.sequencing.graph import robot_graph
    from cellplan.sequencing.orders import all_orders, count_orders, original_order

    visits = shared_visits(all_visits)
    if not visits:
        return
    zone_index = {z.name: k for k, z in enumerate(loaded.cell.zones)}
    for zone, rids in sorted(starts_inside_conflicts(visits).items()):
        yield at(loaded, ("zones", zone_index[zone]), "zone-deadlock",
                 f"robots {', '.join(rids)} all start their cycle inside zone '{zone}': every "
                 "order of the zone is impossible",
                 hint="a cycle must start outside the shared zones, or the box is wrong")
    if starts_inside_conflicts(visits):
        return
    if count_orders(visits) > MAX_ORDERS:
        return
    base = robot_graph(visits)
    first = original_order(visits)
    reason = order_possible(visits, first, base)
    if reason is None:
        return
    for order in itertools.islice(all_orders(visits), MAX_ORDERS):
        if order_possible(visits, order, base) is None:
            return
    zones = sorted({v.zone for v in visits}, key=lambda z: zone_index[z])
    yield at(loaded, ("zones", zone_index[zones[0]]), "zone-deadlock",
             f"every order of the shared zones {', '.join(zones)} deadlocks "
             f"({count_orders(visits)} tried), e.g. {first.label}: {reason}",
             hint="check the zone boxes: a robot holding one zone while it waits for another")
