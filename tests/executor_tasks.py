"""Plain-data tasks for the executor tests, importable by local and Dask worker processes.

Dask pickles a module-level function by reference, so the worker processes started by the
tests get this directory on their PYTHONPATH (see ``tests/test_dask.py``).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

PARENT_STATE: str | None = None
"""Set by a test in its own process; a spawned worker starts from the module's default."""


def parent_state() -> str | None:
    """The worker's view of ``PARENT_STATE`` (``None`` unless the worker was forked)."""
    return PARENT_STATE


def env_var(name: str) -> str | None:
    """The worker's value of environment variable ``name``."""
    return os.environ.get(name)


def burn_cpu(seed: int, rounds: int = 20_000) -> float:
    """A deterministic CPU-bound float computation (a logistic-map walk); same bits everywhere."""
    x = (seed % 97 + 1) / 100.0
    total = 0.0
    for _ in range(rounds):
        x = 3.91 * x * (1.0 - x)
        total += x * x
    return total


def echo_kwargs(**kwargs: object) -> dict[str, object]:
    """Return the keyword arguments the task received."""
    return kwargs


def marked_sleep(marker_dir: str, name: str, seconds: float) -> int:
    """Append this process's pid to ``marker_dir/name`` when starting, sleep, return the pid.

    The marker file tells the test which process started the task and how many times.
    """
    pid = os.getpid()
    with (Path(marker_dir) / name).open("a") as f:
        f.write(f"{pid}\n")
    time.sleep(seconds)
    return pid


def starts_of(marker_dir: str, name: str) -> list[int]:
    """The pids that started task ``name`` so far (read by the test process)."""
    path = Path(marker_dir) / name
    if not path.exists():
        return []
    return [int(line) for line in path.read_text().split()]


def search_inputs(cell: Path) -> tuple[Any, list[Any], float]:
    """(base cell problem without zone constraints, shared zone visits, zone margin in s) of a
    cell file, built the way ``sequencing.plan_zones`` builds them, for ``sequencing.search``."""
    from cellplan import load_cell
    from cellplan.plan import cycle_time_of, robot_problems
    from cellplan.sequencing.pipeline import search_inputs

    loaded = load_cell(cell)
    cycles, problems = robot_problems(loaded)
    base, shared, _ = search_inputs(loaded, cycles, problems, cycle_time_of(loaded, cycles))
    opts = loaded.cell.options
    return base, shared, opts.zone_margin_s


def same_result(a: Any, b: Any) -> bool:
    """Two ``RetimeResult`` with the same status, cost and posture times, bit for bit."""
    import math

    import numpy as np

    same_cost = a.cost == b.cost or (math.isnan(a.cost) and math.isnan(b.cost))
    if a.status != b.status or not same_cost or a.timings.keys() != b.timings.keys():
        return False
    return all(np.array_equal(a.timings[k], b.timings[k]) for k in a.timings)
