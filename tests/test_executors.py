"""The executor abstraction: spec parsing, the local process pool, clear errors."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import sys
import time
from pathlib import Path

import executor_tasks
import pytest
from executor_tasks import burn_cpu, marked_sleep, starts_of

from cellplan.errors import CellError
from cellplan.executors import (
    DEFAULT_DASK_PORT,
    ExecutorSpec,
    LocalExecutor,
    executor_from_spec,
    parse_executor_spec,
)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (None, ExecutorSpec("local")),
        ("local", ExecutorSpec("local")),
        (" local ", ExecutorSpec("local")),
        ("local:3", ExecutorSpec("local", max_workers=3)),
        ("dask://10.0.0.5:9000", ExecutorSpec("dask", address="tcp://10.0.0.5:9000")),
        (
            "dask://sched.plant",
            ExecutorSpec("dask", address=f"tcp://sched.plant:{DEFAULT_DASK_PORT}"),
        ),
        ("tcp://127.0.0.1:8786", ExecutorSpec("dask", address="tcp://127.0.0.1:8786")),
        ("dask://[::1]:8786", ExecutorSpec("dask", address="tcp://[::1]:8786")),
    ],
)
def test_parse_accepts_the_documented_forms(text: str | None, expected: ExecutorSpec) -> None:
    assert parse_executor_spec(text) == expected


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("remote", "unknown executor 'remote'"),
        ("local:0", "whole number >= 1"),
        ("local:two", "whole number >= 1"),
        ("http://host:8786", "unknown executor scheme 'http'"),
        ("dask://host:notaport", "bad Dask scheduler address"),
        ("dask://:8786", "bad Dask scheduler address"),
        ("dask://host:8786/path", "bad Dask scheduler address"),
        ("tcp://host", "has no port"),
    ],
)
def test_parse_rejects_bad_text_with_a_hint(text: str, says: str) -> None:
    with pytest.raises(CellError) as info:
        parse_executor_spec(text)
    err = info.value
    assert says in str(err)
    assert err.field == "executor"
    assert err.hint  # says what to write instead


def test_local_pool_spawns_and_matches_a_plain_loop() -> None:
    seeds = list(range(8))
    with executor_from_spec(None, max_workers=2) as ex:
        assert isinstance(ex, LocalExecutor)
        assert isinstance(ex, cf.Executor)
        assert ex.worker_count == 2
        assert "2 workers" in ex.label
        # spawned, never forked (CasADi is not fork-safe next to threads): a worker does not
        # inherit this process's memory
        executor_tasks.PARENT_STATE = "set in the test process"
        assert ex.submit(executor_tasks.parent_state).result() is None
        # one BLAS thread per worker process, as on a Dask worker started by a nanny
        assert ex.submit(executor_tasks.env_var, "OPENBLAS_NUM_THREADS").result() == "1"
        results = list(ex.map(burn_cpu, seeds))
        futures = [ex.submit(burn_cpu, s, rounds=1000) for s in seeds]
        single = [f.result() for f in futures]
    assert results == [burn_cpu(s) for s in seeds]
    assert single == [burn_cpu(s, rounds=1000) for s in seeds]


def test_local_count_in_spec_wins_over_max_workers() -> None:
    with executor_from_spec("local:1", max_workers=4) as ex:
        assert ex.worker_count == 1
        assert ex.submit(burn_cpu, 5, 10).result() == burn_cpu(5, 10)


def test_local_default_width_is_the_usable_cpus() -> None:
    ex = executor_from_spec("local")
    try:
        assert 1 <= ex.worker_count <= (multiprocessing.cpu_count() or 1)
    finally:
        ex.shutdown()


def test_local_cancel_stops_tasks_that_have_not_started(tmp_path: Path) -> None:
    marker_dir = str(tmp_path)
    ex = executor_from_spec("local:1")
    try:
        futures = [ex.submit(marked_sleep, marker_dir, f"t{i}", 0.5) for i in range(10)]
        deadline = time.monotonic() + 60
        while not starts_of(marker_dir, "t0") and time.monotonic() < deadline:
            time.sleep(0.05)
        assert starts_of(marker_dir, "t0"), "the first task never started"
        cancelled = [f.cancel() for f in futures]
        # the running task and the one already queued to the process cannot be cancelled
        assert sum(cancelled) >= 7
    finally:
        ex.shutdown(wait=True)
    never_ran = [i for i, c in enumerate(cancelled) if c]
    assert all(starts_of(marker_dir, f"t{i}") == [] for i in never_ran)
    assert all(futures[i].cancelled() for i in never_ran)


def test_dask_executor_without_the_extra_says_how_to_install(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails as if not installed
    with pytest.raises(CellError) as info:
        executor_from_spec("dask://127.0.0.1:8786")
    assert "needs Dask" in str(info.value)
    assert "tcp://127.0.0.1:8786" in str(info.value)
    assert "cellplan[dask]" in str(info.value)


def test_importing_the_executors_does_not_import_dask() -> None:
    import subprocess

    code = (
        "import sys, cellplan.executors; "
        "print(sorted(m for m in ('dask', 'distributed', 'casadi') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
