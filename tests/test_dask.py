"""The Dask executor against a real cluster: a scheduler and worker processes on loopback.

The test starts ``dask scheduler`` and ``dask worker`` (``.venv/bin/dask``) as subprocesses on
free ports and stops them afterwards. Workers run without a nanny, one thread each, so that a
worker is one process the test can kill.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("distributed")

from executor_tasks import (
    burn_cpu,
    echo_kwargs,
    marked_sleep,
    same_result,
    search_inputs,
    starts_of,
)

from cellplan.errors import CellError
from cellplan.executors import SINGLE_THREAD_ENV, DaskExecutor, executor_from_spec

TESTS_DIR = Path(__file__).resolve().parent
CELLS = TESTS_DIR.parent / "examples" / "cells"
DASK = Path(sys.executable).parent / "dask"
pytestmark = pytest.mark.skipif(
    not DASK.exists() and shutil.which("dask") is None, reason="no dask command line"
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


class LoopbackCluster:
    """A Dask scheduler and ``n_workers`` single-threaded worker processes on 127.0.0.1."""

    def __init__(self, tmp: Path, n_workers: int) -> None:
        self.tmp = tmp
        tmp.mkdir(parents=True, exist_ok=True)
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.spec = f"dask://127.0.0.1:{self.port}"
        env = dict(os.environ)
        # workers unpickle test functions by reference: let them import tests/executor_tasks.py
        paths = [str(TESTS_DIR), str(TESTS_DIR.parent), env.get("PYTHONPATH", "")]
        env["PYTHONPATH"] = os.pathsep.join(p for p in paths if p)
        env.update(SINGLE_THREAD_ENV)  # what a nanny would set for its worker
        self.env = env
        self.logs: list[Path] = []
        self.scheduler = self._start(
            "scheduler",
            ["scheduler", "--host", "127.0.0.1", "--port", str(self.port), "--no-dashboard"],
        )
        self.workers = [self.add_worker(f"w{i}") for i in range(n_workers)]
        self.wait_for_workers(n_workers)

    def _start(self, name: str, args: list[str]) -> subprocess.Popen[bytes]:
        log = self.tmp / f"{name}.log"
        self.logs.append(log)
        with log.open("wb") as out:
            return subprocess.Popen(
                [str(DASK), *args], stdout=out, stderr=subprocess.STDOUT, env=self.env
            )

    def add_worker(self, name: str) -> subprocess.Popen[bytes]:
        directory = self.tmp / name
        directory.mkdir(exist_ok=True)
        args = [
            "worker", self.address, "--name", name, "--host", "127.0.0.1", "--nthreads", "1",
            "--no-nanny", "--no-dashboard", "--local-directory", str(directory),
            "--death-timeout", "60",
        ]  # fmt: skip
        return self._start(name, args)

    def inspect(self, fn: Any) -> Any:
        """Run ``fn(dask_scheduler)`` on the scheduler through a short-lived client."""
        from distributed import Client

        client_class: Any = Client
        for attempt in range(3):
            try:
                with client_class(self.address, timeout=30, set_as_default=False) as client:
                    return client.run_on_scheduler(fn)
            except AssertionError:
                # distributed's handshake asserts the scheduler's first reply is one message;
                # a scheduler busy with a search's tasks sent two (seen once in CI): connect again
                if attempt == 2:
                    raise
        return None

    def worker_pids(self) -> set[int]:
        return {w.pid for w in self.workers if w.poll() is None}

    def wait_for_workers(self, n: int, timeout_s: float = 90) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.scheduler.poll() is not None:
                break
            try:
                if self.inspect(_worker_count) >= n:
                    return
            except OSError:
                pass  # scheduler not listening yet
            time.sleep(0.3)
        self.stop()
        logs = "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in self.logs)
        raise RuntimeError(f"the Dask cluster did not come up with {n} workers\n{logs}")

    def stop(self) -> None:
        """Workers first (they say goodbye to a live scheduler), then the scheduler."""
        for group in (self.workers, [self.scheduler]):
            for proc in group:
                if proc.poll() is None:
                    proc.terminate()
            for proc in group:
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()


def _worker_count(dask_scheduler: Any) -> int:
    return len(dask_scheduler.workers)


def _task_count(dask_scheduler: Any) -> int:
    return len(dask_scheduler.tasks)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LoopbackCluster]:
    c = LoopbackCluster(tmp_path_factory.mktemp("dask"), n_workers=2)
    yield c
    c.stop()


def _wait_until(check: Any, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not check():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def test_dask_results_equal_the_local_pool(cluster: LoopbackCluster) -> None:
    seeds = list(range(24))
    with executor_from_spec("local:2") as local:
        expected = list(local.map(burn_cpu, seeds))
    with executor_from_spec(cluster.spec) as ex:
        assert isinstance(ex, DaskExecutor)
        assert isinstance(ex, cf.Executor)
        assert ex.worker_count == 2
        assert ex.label == f"dask {cluster.address}"
        mapped = list(ex.map(burn_cpu, seeds))
        futures = [ex.submit(burn_cpu, s) for s in seeds]
        submitted = [f.result(timeout=60) for f in futures]
        # keyword arguments go to the function, even names that Client.submit also takes
        echoed = ex.submit(echo_kwargs, key="k", workers=2, pure=True).result(timeout=60)
        ran_on = {f.result(timeout=60) for f in [ex.submit(os.getpid)]}
    assert mapped == expected
    assert submitted == expected
    assert echoed == {"key": "k", "workers": 2, "pure": True}
    assert ran_on <= cluster.worker_pids()  # ran on the cluster, not here
    assert os.getpid() not in ran_on


def _search_on(spec: str, cell: Path) -> Any:
    from cellplan.sequencing import search

    base, shared, margin_s = search_inputs(cell)
    with executor_from_spec(spec) as ex:
        # every order scored on the executor, none inline
        return search(base, shared, margin_s=margin_s, executor=ex, strategy="exhaustive",
                      inline_below=0)  # fmt: skip


def _assert_same_search(local: Any, remote: Any) -> None:
    assert remote.n_scored == local.n_scored > 0
    assert [c.order.label for c in remote.candidates] == [c.order.label for c in local.candidates]
    assert [c.status for c in remote.candidates] == [c.status for c in local.candidates]
    assert [c.cost for c in remote.candidates] == [c.cost for c in local.candidates]
    for a, b in zip(local.candidates, remote.candidates, strict=True):
        assert (a.result is None) == (b.result is None)
        if a.result is not None:
            assert same_result(a.result, b.result), a.order.label
    assert remote.best is not None and local.best is not None
    assert remote.sequence() == local.sequence()


def test_real_order_scoring_on_dask_equals_the_local_pool(cluster: LoopbackCluster) -> None:
    cell = CELLS / "three_robots_two_zones.yaml"
    if not cell.exists():
        pytest.skip("example cell missing")
    _assert_same_search(_search_on("local:2", cell), _search_on(cluster.spec, cell))


@pytest.mark.slow
def test_plan_on_dask_equals_plan_on_the_local_pool(cluster: LoopbackCluster) -> None:
    from cellplan import load_cell
    from cellplan.plan import plan

    cell = CELLS / "three_robots_two_zones.yaml"
    if not cell.exists():
        pytest.skip("example cell missing")
    with executor_from_spec("local:2") as ex:
        local = plan(load_cell(cell), executor=ex)
    with executor_from_spec(cluster.spec) as ex:
        remote = plan(load_cell(cell), executor=ex)
    assert remote.sequence == local.sequence
    assert remote.orders == local.orders
    for a, b in zip(local.robots, remote.robots, strict=True):
        assert (a.robot_id, a.cost_optimized) == (b.robot_id, b.cost_optimized)
        assert np.array_equal(a.optimized_deg, b.optimized_deg)


@pytest.mark.slow
def test_four_robot_cell_scores_the_same_on_dask(cluster: LoopbackCluster) -> None:
    from cellplan.sequencing import (
        all_orders,
        find_deadlock,
        problem_for,
        robot_graph,
        score_order,
    )

    cell = CELLS / "four_robots_three_zones.yaml"
    if not cell.exists():
        pytest.skip("example cell missing")
    base, shared, margin_s = search_inputs(cell)
    graph = robot_graph(shared)
    orders = [o for o in all_orders(shared) if find_deadlock(shared, o, graph) is None][:8]
    problems = [problem_for(base, o, shared, margin_s) for o in orders]
    with executor_from_spec("local:2") as ex:
        local = list(ex.map(score_order, problems))
    with executor_from_spec(cluster.spec) as ex:
        remote = list(ex.map(score_order, problems))
    assert len(remote) == len(local) == 8
    assert any(r.ok for r in local)
    for order, a, b in zip(orders, local, remote, strict=True):
        assert same_result(a, b), order.label


def test_a_search_out_of_time_cancels_its_dask_tasks(cluster: LoopbackCluster) -> None:
    from cellplan.sequencing import search

    cell = CELLS / "four_robots_three_zones.yaml"
    if not cell.exists():
        pytest.skip("example cell missing")
    base, shared, margin_s = search_inputs(cell)
    started = time.monotonic()
    with executor_from_spec(cluster.spec) as ex:
        found = search(base, shared, margin_s=margin_s, executor=ex, strategy="exhaustive",
                       inline_below=0, time_limit_s=2.0)  # fmt: skip
        # the job is over: nothing of it is left queued or running on the cluster
        _wait_until(lambda: cluster.inspect(_task_count) == 0, 30, "the scheduler to drop tasks")
    assert time.monotonic() - started < 30  # did not wait for the ~30 orders of ~3 s each
    not_scored = [c for c in found.candidates if c.status == "not scored"]
    assert not_scored, "the time limit should have cut the search short"
    assert not found.proven


def test_cancelling_futures_cancels_the_dask_tasks(
    cluster: LoopbackCluster, tmp_path: Path
) -> None:
    marker_dir = str(tmp_path)
    n_tasks = 12
    with executor_from_spec(cluster.spec) as ex:
        futures = [ex.submit(marked_sleep, marker_dir, f"t{i}", 1.0) for i in range(n_tasks)]
        _wait_until(
            lambda: any(starts_of(marker_dir, f"t{i}") for i in range(n_tasks)), 60, "a start"
        )
        assert all(f.cancel() for f in futures)
        assert all(f.cancelled() for f in futures)
        # the scheduler forgets them: nothing queued, nothing left to run
        _wait_until(lambda: cluster.inspect(_task_count) == 0, 30, "the scheduler to drop tasks")
        started = sum(bool(starts_of(marker_dir, f"t{i}")) for i in range(n_tasks))
        time.sleep(2.5)  # long enough for two more rounds of 1 s tasks, had they been kept
        started_later = sum(bool(starts_of(marker_dir, f"t{i}")) for i in range(n_tasks))
        # the executor still works after a cancellation
        assert ex.submit(burn_cpu, 3, 100).result(timeout=60) == burn_cpu(3, 100)
    assert started_later == started
    assert started <= 4  # at most what the two single-thread workers had begun


_KILLED_JOB = """
import sys, time
from executor_tasks import marked_sleep
from cellplan.executors import executor_from_spec

ex = executor_from_spec(sys.argv[1])
futures = [ex.submit(marked_sleep, sys.argv[2], f"j{i}", 1.0) for i in range(12)]
print("submitted", flush=True)
time.sleep(600)
"""


@pytest.mark.slow
def test_a_killed_job_process_releases_its_dask_tasks(
    cluster: LoopbackCluster, tmp_path: Path
) -> None:
    """The service cancels a job by killing its process: the scheduler drops the job's tasks
    when the client's connection dies, so the cluster does not keep working for nobody."""
    marker_dir = str(tmp_path)
    job = subprocess.Popen(
        [sys.executable, "-c", _KILLED_JOB, cluster.spec, marker_dir],
        stdout=subprocess.PIPE, env=cluster.env, text=True,
    )  # fmt: skip
    try:
        assert job.stdout is not None and job.stdout.readline().strip() == "submitted"
        _wait_until(lambda: any(starts_of(marker_dir, f"j{i}") for i in range(12)), 60, "a start")
        job.kill()
        job.wait(timeout=20)
    finally:
        if job.poll() is None:
            job.kill()
            job.wait()
        if job.stdout is not None:
            job.stdout.close()
    _wait_until(lambda: cluster.inspect(_task_count) == 0, 30, "the scheduler to drop tasks")
    started = sum(bool(starts_of(marker_dir, f"j{i}")) for i in range(12))
    time.sleep(2.5)
    assert sum(bool(starts_of(marker_dir, f"j{i}")) for i in range(12)) == started < 12


def test_shutdown_without_waiting_cancels_and_releases(
    cluster: LoopbackCluster, tmp_path: Path
) -> None:
    marker_dir = str(tmp_path)
    ex = executor_from_spec(cluster.spec)
    futures = [ex.submit(marked_sleep, marker_dir, f"s{i}", 1.0) for i in range(8)]
    ex.shutdown(wait=False)
    assert all(f.cancelled() for f in futures)
    _wait_until(lambda: cluster.inspect(_task_count) == 0, 30, "the scheduler to drop tasks")
    with pytest.raises(RuntimeError):
        ex.submit(burn_cpu, 1)
    ex.shutdown()  # twice is fine


def test_unreachable_scheduler_names_the_address_and_the_fix() -> None:
    port = _free_port()  # nothing listens there
    started = time.monotonic()
    with pytest.raises(CellError) as info:
        executor_from_spec(f"dask://127.0.0.1:{port}", connect_timeout_s=1.0)
    text = str(info.value)
    assert f"tcp://127.0.0.1:{port}" in text
    assert "cannot reach the Dask scheduler" in text
    assert f"dask scheduler --port {port}" in text
    assert info.value.field == "executor"
    assert time.monotonic() - started < 15


@pytest.mark.slow
def test_scheduler_without_workers_is_a_clear_error(tmp_path: Path) -> None:
    c = LoopbackCluster(tmp_path, n_workers=0)
    try:
        with pytest.raises(CellError) as info:
            executor_from_spec(c.spec, connect_timeout_s=1.0)
        assert "has no workers" in str(info.value)
        assert f"dask worker {c.address}" in str(info.value)
    finally:
        c.stop()


@pytest.mark.slow
def test_a_killed_worker_has_its_task_rerun_and_the_job_completes(tmp_path: Path) -> None:
    c = LoopbackCluster(tmp_path / "cluster", n_workers=2)
    marker_dir = tmp_path / "markers"
    marker_dir.mkdir()
    try:
        seeds = list(range(16))
        with executor_from_spec(c.spec) as ex:
            victim_future = ex.submit(marked_sleep, str(marker_dir), "victim", 3.0)
            job = [ex.submit(burn_cpu, s, 200_000) for s in seeds]
            _wait_until(lambda: starts_of(str(marker_dir), "victim"), 60, "the task to start")
            (victim_pid,) = starts_of(str(marker_dir), "victim")
            assert victim_pid in c.worker_pids()
            os.kill(victim_pid, signal.SIGKILL)  # mid-task, no goodbye to the scheduler
            rerun_pid = victim_future.result(timeout=120)
            results = [f.result(timeout=120) for f in job]
        assert rerun_pid != victim_pid
        assert starts_of(str(marker_dir), "victim") == [victim_pid, rerun_pid]
        assert results == [burn_cpu(s, 200_000) for s in seeds]
    finally:
        c.stop()
