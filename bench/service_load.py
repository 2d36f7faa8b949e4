"""Load on the job service: N jobs submitted at once by concurrent clients, status latency while
the workers are busy.

Starts ``cellplan serve`` as a real process on a free port and a fresh data directory, submits
``--jobs`` jobs (an example cell, one click each) from as many concurrent clients, polls job
status from ``--pollers`` clients until every job has finished, and prints a table: submission
and status latencies (p50/p99/max), jobs completed, wall time.

    .venv/bin/python bench/service_load.py [--jobs 20] [--example joint1_rotation_90]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

TERMINAL = {"succeeded", "failed", "cancelled"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def start_server(data_dir: Path, port: int, workers: int) -> subprocess.Popen[bytes]:
    env = {**os.environ, "CELLPLAN_WORKERS": str(workers)}
    env.pop("CELLPLAN_API_TOKEN", None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "cellplan.cli", "serve", "--port", str(port), "--data-dir",
         str(data_dir), "--log-level", "warning"], env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise SystemExit("the server did not get ready")


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.array(values) * 1000, q)) if values else float("nan")


async def run(url: str, n_jobs: int, example: str, pollers: int) -> dict[str, object]:
    limits = httpx.Limits(max_connections=n_jobs + pollers)
    async with httpx.AsyncClient(base_url=url, timeout=60, limits=limits) as client:
        async def submit(k: int) -> tuple[str, float]:
            t0 = time.perf_counter()
            r = await client.post(f"/api/v1/examples/{example}/jobs",
                                  headers={"Idempotency-Key": f"load-{k}"})
            r.raise_for_status()
            return r.json()["id"], time.perf_counter() - t0

        t_start = time.perf_counter()
        submitted = await asyncio.gather(*(submit(k) for k in range(n_jobs)))
        ids = [i for i, _ in submitted]
        status_s: list[float] = []
        busy_status_s: list[float] = []
        final: dict[str, str] = {}

        async def poll(worker: int) -> None:
            k = worker
            while len(final) < len(ids):
                job_id = ids[k % len(ids)]
                k += 1
                t0 = time.perf_counter()
                r = await client.get(f"/api/v1/jobs/{job_id}")
                dt = time.perf_counter() - t0
                status_s.append(dt)
                job = r.json()
                if job["status"] in TERMINAL:
                    final[job_id] = job["status"]
                elif job["status"] == "running":
                    busy_status_s.append(dt)
                await asyncio.sleep(0.01)

        await asyncio.gather(*(poll(w) for w in range(pollers)))
        wall = time.perf_counter() - t_start
        events = await client.get(f"/api/v1/jobs/{ids[0]}/events")
    return {
        "submit_s": [s for _, s in submitted], "status_s": status_s,
        "busy_status_s": busy_status_s, "final": final, "wall_s": wall,
        "events_ok": "succeeded" in events.text,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=20)
    parser.add_argument("--example", default="joint1_rotation_90")
    parser.add_argument("--pollers", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    port = free_port()
    with tempfile.TemporaryDirectory(prefix="cellplan-load-") as tmp:
        proc = start_server(Path(tmp) / "data", port, args.workers)
        try:
            res = asyncio.run(run(f"http://127.0.0.1:{port}", args.jobs, args.example,
                                  args.pollers))
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=30)
    final = res["final"]
    assert isinstance(final, dict)
    ok = sum(1 for s in final.values() if s == "succeeded")
    print(f"service load: {args.jobs} jobs of examples/cells/{args.example}.yaml submitted at "
          f"once by {args.jobs} clients, {args.workers} workers, {os.cpu_count()} CPUs")
    print()
    print(f"| {'measure':<34} | {'n':>5} | {'p50 ms':>8} | {'p99 ms':>8} | {'max ms':>8} |")
    print(f"|{'-' * 36}|{'-' * 7}|{'-' * 10}|{'-' * 10}|{'-' * 10}|")
    for label, key in (("submit (POST, 202)", "submit_s"),
                       ("status (GET), whole run", "status_s"),
                       ("status (GET) of running jobs", "busy_status_s")):
        values = res[key]
        assert isinstance(values, list)
        print(f"| {label:<34} | {len(values):>5} | {pct(values, 50):>8.1f} | "
              f"{pct(values, 99):>8.1f} | {pct(values, 100):>8.1f} |")
    print()
    print(f"jobs succeeded: {ok}/{args.jobs}; wall time {res['wall_s']:.1f} s "
          f"({float(res['wall_s']) / args.jobs:.2f} s per job); events stream ok: "
          f"{res['events_ok']}")
    return 0 if ok == args.jobs else 1


if __name__ == "__main__":
    sys.exit(main())
