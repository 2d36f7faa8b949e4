"""Corpus bench of issue 10: plan many random PTP programs, check every EMI independently.

    .venv/bin/python bench/retime_corpus.py            # 200 programs, seeds 0..199
    .venv/bin/python bench/retime_corpus.py --n 20     # quick
    .venv/bin/python bench/retime_corpus.py --factor 3 --jobs 2

Program ``i`` is ``tests.programs.random_cell(random.Random(seed0 + i), factor)`` (3–8 PTP
points on a KR30-3 with the lab limits; ordinary, wrist-led and sub-degree moves, dwells). Each
is planned in-process with ``cellplan.plan.plan``, written with ``cellplan.outputs.write_outputs``
(no plots) and its EMI checked by ``tests/emi_check.py`` (which does not import cellplan): limits
as finite differences of the records, 12 ms times, path deviation from the original postures,
duration against the cycle time. Prints a summary table and lists every refusal, crash and bad
output with its seed and message. Exit status 1 when any feasible program was refused, crashed or
gave a bad output (every generated program is feasible: its original holds the limits).
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

MAX_PATH_DEG = 0.03


@dataclass
class Outcome:
    seed: int
    status: str  # planned | refused | crashed
    wall_s: float
    records: int = 0
    message: str = ""
    problems: tuple[str, ...] = ()
    path_deviation_deg: float = 0.0

    @property
    def bad_output(self) -> bool:
        return self.status == "planned" and bool(self.problems)


def run_one(seed: int, factor: float | None) -> Outcome:
    from cellplan.errors import CellError
    from cellplan.model import load_cell
    from cellplan.outputs import write_outputs
    from cellplan.plan import plan
    from tests import emi_check
    from tests import programs as gen

    cell = gen.random_cell(random.Random(seed), factor)
    original = gen.original_positions(cell)
    expected = gen.expected_cycle_time_s(cell)
    robot = cell["robots"][0]
    limits = emi_check.Limits(
        *([robot["velocity_allowance"] * robot["joints"][j]["max_velocity_deg_s"]
           for j in range(1, 7)],
          [robot["joints"][j]["max_acceleration_deg_s2"] for j in range(1, 7)],
          [robot["joints"][j]["max_jerk_deg_s3"] for j in range(1, 7)]))
    with tempfile.TemporaryDirectory() as d:
        path = gen.dump_cell(cell, Path(d) / "cell.yaml")
        t0 = time.perf_counter()
        try:
            p = plan(load_cell(path))
            write_outputs(p, Path(d) / "out", plots=False)
        except CellError as e:
            return Outcome(seed, "refused", time.perf_counter() - t0, len(original), str(e))
        except Exception as e:  # a crash is a finding: report it and go on
            return Outcome(seed, "crashed", time.perf_counter() - t0, len(original),
                           f"{type(e).__name__}: {e}")
        wall = time.perf_counter() - t0
        f = emi_check.check_emi(Path(d) / "out" / f"{robot['id']}.emi", limits, original)
    problems = list(f.problems)
    dev = f.path_deviation_deg or 0.0
    if dev > MAX_PATH_DEG:
        problems.append(f"path deviation {dev:.4f}° > {MAX_PATH_DEG}°")
    if f.records - 1 != round(expected / emi_check.H_S):
        problems.append(f"lasts {f.duration_s:.3f} s, cycle time {expected:.3f} s")
    return Outcome(seed, "planned", wall, len(original), "", tuple(problems), dev)


def _run_star(args: tuple[int, float | None]) -> Outcome:
    return run_one(*args)


def table(header: list[str], rows: list[list[object]]) -> None:
    widths = [max(len(str(x)) for x in [h, *[r[i] for r in rows]]) for i, h in enumerate(header)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(str(x).ljust(w) for x, w in zip(r, widths, strict=True)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=200, help="number of programs (default 200)")
    ap.add_argument("--seed0", type=int, default=0, help="first seed (default 0)")
    ap.add_argument("--factor", type=float, default=None,
                    help="cycle time as a factor of the original (default: the original)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    args = ap.parse_args(argv)
    seeds = range(args.seed0, args.seed0 + args.n)
    t0 = time.perf_counter()
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            outcomes = list(pool.map(_run_star, [(s, args.factor) for s in seeds]))
    else:
        outcomes = [run_one(s, args.factor) for s in seeds]
    total = time.perf_counter() - t0
    planned = [o for o in outcomes if o.status == "planned"]
    refused = [o for o in outcomes if o.status == "refused"]
    crashed = [o for o in outcomes if o.status == "crashed"]
    bad = [o for o in planned if o.bad_output]
    walls = [o.wall_s for o in outcomes]
    cycle = "original" if args.factor is None else f"{args.factor:g} x original"
    print(f"\nRetime corpus: {len(outcomes)} random PTP programs (seeds {seeds.start}.."
          f"{seeds.stop - 1}), cycle time {cycle}, {total:.1f} s in all")
    table(
        ["programs", "planned", "refused", "crashed", "outputs breaking a limit/path/time",
         "median s", "max s", "max path dev deg", "original records (median)"],
        [[len(outcomes), len(planned), len(refused), len(crashed), len(bad),
          f"{statistics.median(walls):.3f}", f"{max(walls):.3f}",
          f"{max((o.path_deviation_deg for o in planned), default=0.0):.5f}",
          int(statistics.median(o.records for o in outcomes))]],
    )
    for title, group in (("Refused", refused), ("Crashed", crashed)):
        if group:
            print(f"\n{title}:")
            for o in group:
                print(f"  seed {o.seed} ({o.records} records): {o.message}")
    if bad:
        print("\nOutputs that break a limit, leave the path or miss the cycle time:")
        for o in bad:
            print(f"  seed {o.seed}: {'; '.join(o.problems)}")
    return 1 if refused or crashed or bad else 0


if __name__ == "__main__":
    sys.exit(main())
