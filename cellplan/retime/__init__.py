"""Re-timing: given fixed paths, find when each posture is reached (CasADi + IPOPT).

``solve(CellProblem) -> RetimeResult`` is the one entry point; it never raises for solver
trouble: the result's status says what happened and which limit binds when the budget is too short.
CasADi is imported inside the solve, so this package is cheap to import.
"""

from __future__ import annotations

import numpy as np

from cellplan.retime.blocks import blocks_of, minimum_motion_time
from cellplan.retime.problem import (
    CellProblem,
    RetimeResult,
    RobotProblem,
    Status,
    ZoneConstraint,
    original_timing,
)

__all__ = [
    "CellProblem",
    "RetimeResult",
    "RobotProblem",
    "Status",
    "ZoneConstraint",
    "original_timing",
    "precheck",
    "solve",
]


def precheck(problem: CellProblem) -> RetimeResult | None:
    """An INFEASIBLE result when some robot's motions cannot fit its time, else ``None``.

    Uses lower bounds on each motion's time (velocity over the path, acceleration and jerk over
    the net displacement): cheap, and it names the limit that binds.
    """
    for rp in problem.robots:
        blocks = blocks_of(rp, problem.mode)
        need = 0.0
        worst: dict[str, float] = {}
        for b in blocks:
            if b.kind == "free":
                steps = np.diff(rp.positions_deg[b.knots], axis=0)
                t, name = minimum_motion_time(
                    steps, rp.limits.velocity, rp.limits.acceleration, rp.limits.jerk
                )
                worst[name] = worst.get(name, 0.0) + t
                if problem.mode == "sequential" and t > b.original_s + 1e-9:
                    return RetimeResult(
                        Status.INFEASIBLE,
                        message=(
                            f"robot {rp.robot_id}: motion at records {b.start}-{b.stop} needs "
                            f"at least {t:.3f} s under the {name} limit but has "
                            f"{b.original_s:.3f} s in sequential mode"
                        ),
                        binding=name,
                    )
                need += t
            else:
                need += b.min_s
        if need > problem.cycle_time_s + 1e-9:
            name = max(worst, key=lambda k: worst[k]) if worst else "dwell"
            return RetimeResult(
                Status.INFEASIBLE,
                message=(
                    f"robot {rp.robot_id}: its motions need at least {need:.3f} s "
                    f"(mostly the {name} limit) but the cycle time is "
                    f"{problem.cycle_time_s:.3f} s; raise cycle_time_s or the {name} limit"
                ),
                binding=name,
            )
    return None


def solve(problem: CellProblem, warm_start: RetimeResult | None = None) -> RetimeResult:
    """Re-time every robot of ``problem`` jointly; see ``nlp.py`` for the model.

    ``warm_start``: a result of the same problem with other limit factors (a re-solve after a
    tightening), whose solution starts the solver.
    """
    early = precheck(problem)
    if early is not None:
        return early
    from cellplan.retime.nlp import solve_nlp

    x0 = warm_start.x if warm_start is not None and warm_start.ok else None
    result = solve_nlp(problem, x0)
    if result.status is Status.INFEASIBLE and not result.binding:
        return RetimeResult(
            result.status,
            timings=result.timings,
            motions=result.motions,
            knots=result.knots,
            message=(
                "IPOPT found no timing within the limits and the cycle time "
                f"({result.message}); the acceleration or jerk limit is probably too tight for "
                "the time available: raise cycle_time_s or the limits"
            ),
            binding="acceleration or jerk",
            build_s=result.build_s,
            solve_s=result.solve_s,
        )
    return result
