"""The last resort: the continuous knot NLP (``nlp.py``), resampled to 12 ms and checked, with
limits tightened locally where a record breaks one.

The grid formulation (``grid.py``, ``timing.py``) is the planner; this loop only runs for a
robot the grid could not plan (a curved path it could not follow within the path tolerance, or a
cell whose zone events it could not keep), and every record it returns is still checked.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Literal

import numpy as np

from cellplan.errors import InfeasibleError
from cellplan.retime import CellProblem, RetimeResult, Status, solve
from cellplan.retime.problem import DEFAULT_LIMIT_SCALE, LocalLimit
from cellplan.retime.resample import resample_timing
from cellplan.trajectory import H_S, Array, LimitViolation, check_limits

LIMIT_RETRIES = 6

def solve_checked(
    problem: CellProblem,
    result: RetimeResult | None = None,
    report: Callable[[str, int, int], None] | None = None,
) -> tuple[RetimeResult, dict[str, Array], CellProblem]:
    """Solve (unless ``result`` is given), resample to 12 ms and check every record's limits.

    When a resampled output breaks a limit, that robot's limit in the NLP is tightened by the
    excess and the cell is solved again (at most ``LIMIT_RETRIES`` times). Returns the result,
    the 12 ms records per robot and the problem finally solved. Raises ``InfeasibleError`` when
    there is no valid timing: no EMI that breaks a limit ever leaves this function.
    """
    if result is None:
        result = solve(problem)
    for attempt in range(LIMIT_RETRIES + 1):
        if not result.ok:
            raise InfeasibleError(
                f"no valid timing: {result.message}",
                field="cycle_time_s" if result.status is Status.INFEASIBLE else None,
                hint=f"binding limit: {result.binding}" if result.binding else None,
            )
        if report is not None:
            report("check", attempt, LIMIT_RETRIES + 1)
        outputs = {
            rp.robot_id: resample_timing(
                rp.positions_deg,
                result.knots[rp.robot_id],
                result.timings[rp.robot_id],
                result.motions[rp.robot_id],
                problem.cycle_time_s,
            )
            for rp in problem.robots
        }
        violations = {
            rp.robot_id: v
            for rp in problem.robots
            if (v := check_limits(outputs[rp.robot_id], rp.limits))
        }
        if not violations:
            return result, outputs, problem
        problem = _tightened(problem, result, violations)
        result = solve(problem, warm_start=result)
    rid, viols = next(iter(violations.items()))
    raise InfeasibleError(
        f"robot {rid}: the re-timed 12 ms records still break a limit after "
        f"{LIMIT_RETRIES} tighter solves: {viols[0]}",
        hint="raise that limit, give more cycle time, or lower options.knot_stride",
    )


def _tightened(
    problem: CellProblem, result: RetimeResult, violations: dict[str, list[LimitViolation]]
) -> CellProblem:
    """The problem with tighter limits where the 12 ms output broke one.

    Acceleration and jerk are tightened locally, on the postures within ±5 records of the
    violation, by the excess (and 3 % more); velocity is a bound on every step, tightened for the
    whole robot.
    """
    local = list(problem.local_limits)
    scale = dict(problem.limit_scale)
    for rid, viols in violations.items():
        knots, times = result.knots[rid], result.timings[rid]
        for viol in viols:
            f = 0.97 * viol.limit / abs(viol.value)
            if viol.quantity not in ("acceleration", "jerk"):
                v, a, j = scale.get(rid, DEFAULT_LIMIT_SCALE)
                scale[rid] = (v * f, a, j)
                continue
            quantity: Literal["acceleration", "jerk"] = (
                "acceleration" if viol.quantity == "acceleration" else "jerk"
            )
            # Record k of the differences lies about k - 2 records into the (rest-padded) output.
            t = (viol.record - 2) * H_S
            lo, hi = np.interp([t - 5 * H_S, t + 5 * H_S], times, knots)
            local.append(
                LocalLimit(rid, quantity, viol.joint, int(np.floor(lo)), int(np.ceil(hi)), f)
            )
    return replace(problem, limit_scale=scale, local_limits=tuple(local))


