"""Order-scoring throughput: the local process pool against 1 and 2 local Dask workers.

    .venv/bin/python bench/executors.py [--cell examples/cells/four_robots_three_zones.yaml]
                                        [--orders N] [--local-workers 2]

Builds every zone order of the cell that does not deadlock (as ``plan()`` does), then scores
all of them with ``cellplan.sequencing.score_order`` (the re-timing NLP, the worker function
``plan()`` ships) on each executor:

- ``local:1`` and ``local:W`` (W = ``--local-workers``, default the CPU count):
  ``cellplan.executors.LocalExecutor`` with that many spawned processes;
- ``dask, K worker(s)``: a ``dask scheduler`` and K ``dask worker --nthreads 1`` processes
  (with their nannies, as deployed) started here on loopback, reached through
  ``executor_from_spec("dask://...")``.

Per executor: time to open it (processes, connection), a warm-up (one order per worker slot:
process start, CasADi import, first build; not counted), then the timed pass over every
order: wall time, orders per second, speed-up against the widest local pool, and whether every
result (status, cost, posture times) is bit-identical to that pool's. Not a test.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from cellplan import load_cell
from cellplan.executors import CellExecutor, executor_from_spec
from cellplan.plan import cycle_time_of, robot_problems
from cellplan.retime.problem import CellProblem, RetimeResult
from cellplan.sequencing import all_orders, find_deadlock, problem_for, robot_graph, score_order
from cellplan.sequencing.pipeline import search_inputs

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CELL = ROOT / "examples" / "cells" / "four_robots_three_zones.yaml"
DASK = Path(sys.executable).parent / "dask"


def candidate_problems(cell: Path) -> list[tuple[str, CellProblem]]:
    """(order label, cell problem with that order's zone constraints) for every order of
    ``cell`` that does not deadlock, built the way ``sequencing.plan_zones`` builds them."""
    loaded = load_cell(cell)
    cycles, problems = robot_problems(loaded)
    base, shared, _ = search_inputs(loaded, cycles, problems, cycle_time_of(loaded, cycles))
    opts = loaded.cell.options
    graph = robot_graph(shared)
    return [
        (order.label, problem_for(base, order, shared, opts.zone_margin_s))
        for order in all_orders(shared)
        if find_deadlock(shared, order, graph) is None
    ]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@contextmanager
def loopback_dask(n_workers: int, tmp: Path) -> Iterator[str]:
    """A scheduler and ``n_workers`` single-thread worker processes on 127.0.0.1; yields the
    ``dask://`` spec and stops them afterwards."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = (tmp / "dask.log").open("ab")
    procs = [
        subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
             "--no-dashboard"],
            stdout=logs, stderr=subprocess.STDOUT,
        )
    ]  # fmt: skip
    try:
        for i in range(n_workers):
            procs.append(
                subprocess.Popen(
                    [str(DASK), "worker", address, "--nthreads", "1", "--no-dashboard",
                     "--host", "127.0.0.1", "--name", f"bench-{i}",
                     "--local-directory", str(tmp / f"w{i}"), "--death-timeout", "60"],
                    stdout=logs, stderr=subprocess.STDOUT,
                )
            )  # fmt: skip
        _wait_for_workers(address, n_workers)
        yield f"dask://127.0.0.1:{port}"
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        logs.close()


def _wait_for_workers(address: str, n: int, timeout_s: float = 120) -> None:
    from distributed import Client

    client_class: Any = Client
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with client_class(address, timeout=5, set_as_default=False) as client:
                client.wait_for_workers(n, timeout=max(deadline - time.monotonic(), 1))
                return
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.3)


@dataclasses.dataclass
class Run:
    name: str
    workers: int
    open_s: float
    warmup_s: float
    score_s: float
    results: list[RetimeResult]


def score_all(name: str, spec: str, problems: list[CellProblem]) -> Run:
    """Open ``spec``, warm it up with one order per worker slot, then time every order."""
    t0 = time.perf_counter()
    executor: CellExecutor = executor_from_spec(spec)
    with executor:
        t1 = time.perf_counter()
        width = executor.worker_count
        warm = [executor.submit(score_order, p) for p in problems[:width]]
        for f in warm:
            f.result()
        t2 = time.perf_counter()
        futures = [executor.submit(score_order, p) for p in problems]
        results = [f.result() for f in futures]
        t3 = time.perf_counter()
    return Run(name, width, t1 - t0, t2 - t1, t3 - t2, results)


def identical(a: RetimeResult, b: RetimeResult) -> bool:
    """Same status, same cost, same posture times, bit for bit."""
    same_cost = a.cost == b.cost or (np.isnan(a.cost) and np.isnan(b.cost))
    if a.status != b.status or not same_cost or a.timings.keys() != b.timings.keys():
        return False
    return all(np.array_equal(a.timings[k], b.timings[k]) for k in a.timings)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cell", type=Path, default=DEFAULT_CELL)
    parser.add_argument("--orders", type=int, default=None, help="score only the first N")
    parser.add_argument("--local-workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()

    t = time.perf_counter()
    candidates = candidate_problems(args.cell)[: args.orders]
    problems = [p for _, p in candidates]
    print(f"cell {args.cell.name}: {len(problems)} orders to score (deadlocks pruned), "
          f"built in {time.perf_counter() - t:.2f} s; {os.cpu_count()} CPUs here")  # fmt: skip

    load_before = os.getloadavg()[0]
    widths = sorted({1, args.local_workers})
    runs = [score_all(f"local:{w}", f"local:{w}", problems) for w in widths]
    with tempfile.TemporaryDirectory() as tmp:
        for k in (1, 2):
            (Path(tmp) / str(k)).mkdir()
            with loopback_dask(k, Path(tmp) / str(k)) as spec:
                name = f"dask, {k} worker{'s' if k > 1 else ''}"
                runs.append(score_all(name, spec, problems))

    reference = runs[len(widths) - 1]  # the widest local pool: what `optimize` uses by default
    statuses: dict[str, int] = {}
    for result in reference.results:
        statuses[result.status.value] = statuses.get(result.status.value, 0) + 1
    print(f"local results: {statuses}; load average {load_before:.1f} before, "
          f"{os.getloadavg()[0]:.1f} after (other processes share these CPUs)")  # fmt: skip
    print()
    print("| executor | slots | open s | warm-up s | score s | orders/s | speed-up "
          "| identical to local |")  # fmt: skip
    print("|" + "---|" * 8)
    for r in runs:
        same = sum(identical(a, b) for a, b in zip(reference.results, r.results, strict=True))
        print(
            f"| {r.name} | {r.workers} | {r.open_s:.2f} | {r.warmup_s:.2f} | {r.score_s:.2f} "
            f"| {len(problems) / r.score_s:.2f} | {reference.score_s / r.score_s:.2f} "
            f"| {same}/{len(problems)} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
