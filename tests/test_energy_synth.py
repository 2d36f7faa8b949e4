"""Synthetic measured runs for the energy tests (no tests here; imported by test_energy*.py).

A "true" robot is a power model with known coefficients; a measured trace is its power on an
as-run timeline (a lag, optionally stretched standstills), plus noise, filtered like the lab's.
"""

from __future__ import annotations

import numpy as np

from cellplan.energy.features import power_features
from cellplan.energy.power_trace import FirFilter
from cellplan.trajectory import Array
from tests.synthetic import cycle

WAYPOINTS = [
    [-10.0, -130.0, 80.0, 160.0, 25.0, 20.0],
    [-60.0, -90.0, 100.0, 120.0, 10.0, 60.0],
    [-60.0, -50.0, 60.0, 120.0, 40.0, 60.0],
    [40.0, -70.0, 90.0, 100.0, 0.0, -20.0],
    [40.0, -110.0, 110.0, 140.0, 30.0, 0.0],
    [-10.0, -130.0, 80.0, 160.0, 25.0, 20.0],
]
DWELLS_S = [0.5, 0.8, 0.3, 1.2, 0.4]

TRUE = {
    "acc1*vel1": 1200.0, "acc2*vel2": 1300.0, "acc3*vel3": 600.0,
    "acc1^2": 2.0, "acc2^2": 5.0, "acc3^2": 3.0,
    "vel1^2": 900.0, "vel2^2": 500.0, "vel3^2": 900.0,
    "|vel1|": 1000.0, "|vel2|": 900.0, "|vel3|": 300.0, "|vel4|": 150.0, "|vel5|": 250.0,
    "d/dt sin(q2)": 2000.0, "d/dt sin(q2+q3)": -2000.0, "d/dt cos(q2+q3)": 1000.0,
    "holding": 300.0, "holding cos²(q2)": 300.0, "holding sin²(q2+q3)": 300.0,
}


def true_coefficients() -> Array:
    names = power_features(np.zeros((1, 6))).names
    return np.array([TRUE.get(n, 0.0) for n in names])


def true_power_w(q: Array) -> Array:
    return np.asarray(power_features(q).values @ true_coefficients())


def original_cycle() -> Array:
    return cycle(WAYPOINTS, [1.4, 1.0, 1.8, 1.2, 1.6], DWELLS_S)


def retimed_cycle() -> Array:
    """The same path, every move slower (as an energy-optimised timing would be)."""
    return cycle(WAYPOINTS, [2.0, 1.5, 2.4, 1.8, 2.2], DWELLS_S)


def measured_trace(q: Array, lag: int, lead_out: int = 60, noise_w: float = 100.0,
                   move_motion: tuple[int, int, int] | None = None, seed: int = 1) -> Array:
    """The filtered power trace of ``q`` run with record 0 at raw sample ``lag``.

    ``move_motion = (before, after, n)``: the motion between the standstill records ``before``
    and ``after`` runs ``n`` samples late (the standstill before it is longer, the one after it
    shorter, as when a robot waits longer for another one).
    """
    run = np.asarray(q)
    if move_motion is not None:
        before, after, n = move_motion
        run = np.vstack([run[:before], np.repeat(run[before : before + 1], n, axis=0),
                         run[before:after], run[after + n :]])
    run = np.vstack([np.repeat(run[:1], lag, axis=0), run, np.repeat(run[-1:], lead_out, axis=0)])
    rng = np.random.default_rng(seed)
    raw = true_power_w(run) + rng.normal(0.0, noise_w, len(run))
    return FirFilter().apply(raw)


def trace_csv(power_w: Array, summary: str = "") -> str:
    lines = ["# synthetic power trace, 12 ms, FIR-filtered (101 taps)"]
    if summary:
        lines.append(f"# summary: {summary}")
    lines.append("sample,power_W")
    lines += [f"{i},{p:.6g}" for i, p in enumerate(power_w)]
    return "\n".join(lines) + "\n"
