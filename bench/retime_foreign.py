"""Foreign logs (issue 10): EMI files written without cellplan, planned through the CLI and
checked by tests/emi_check.py.

    .venv/bin/python bench/retime_foreign.py 0 40 [jobs]                   # trapezoidal PTP
    PROFILE=smooth .venv/bin/python bench/retime_foreign.py 100 130 [jobs]  # limit-holding

Case ``seed``: 3–8 points on a KR30-3 (large, small, sub-degree and wrist-led moves), each move
a synchronous straight move with a trapezoidal speed (unbounded jerk; ``PROFILE=smooth``: a
quintic within 50–99.9 % of the limits, so the original holds them), 40 % of the programs with
fly-by (the next move starts at 60–95 % of the one before), dwells of 0–2 s, printed to 6, 4 or
3 decimals; random per-joint limits (0.4–1.8× the data-sheet speeds, 300–3000 °/s²,
2000–60000 °/s³). Each is planned at its own duration, at 3× and at 1.02× the fastest cycle
the first plan reports. A refusal at the original duration is accepted when it names a bound
(the trapezoid's jerk may make it infeasible), and counted apart ("undecided") when it names
both a timing known and a bound below which none exists; anything else not planned, or any EMI
that breaks a limit, the path (0.03°) or the duration, is a problem. Prints one JSON line per
case and a summary table.
"""

import json
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
import itertools  # noqa: E402

from tests import emi_check  # noqa: E402
from tests.programs import joint_ranges  # noqa: E402

H = 0.012


def trap(d, vmax, amax):
    """1-D rest-to-rest trapezoid (infinite jerk) over distance d; returns s(t) sampler, T."""
    d = abs(d)
    if d == 0:
        return (lambda t: 0 * t), 0.0
    ta = vmax / amax
    if amax * ta * ta >= d:
        ta = np.sqrt(d / amax)
        vmax = amax * ta
        tc = 0.0
    else:
        tc = (d - amax * ta * ta) / vmax
    T = 2 * ta + tc

    def s(t):
        t = np.clip(t, 0, T)
        out = np.where(
            t < ta,
            0.5 * amax * t**2,
            np.where(
                t < ta + tc, 0.5 * amax * ta**2 + vmax * (t - ta), d - 0.5 * amax * (T - t) ** 2
            ),
        )
        return out

    return s, T


def quintic(d, vmax, amax, jmax):
    """Rest-to-rest quintic over ``d`` whose peak speed, acceleration and jerk stay within."""
    d = abs(d)
    T = max(1.875 * d / vmax, np.sqrt(5.7735 * d / amax), np.cbrt(60 * d / jmax), 0.05)

    def s(t):
        tau = np.clip(t / T, 0, 1)
        return d * tau**3 * (10 - 15 * tau + 6 * tau**2)

    return s, T


PROFILE = "trapezoid"


def make_case(rng):
    ranges = joint_ranges(5.0)
    J = 6
    from cellplan import presets

    sheet = [j.max_velocity_deg_s for j in presets.preset("KR30-3").joints]
    vel = [rng.uniform(0.4, 1.8) * sheet[j] for j in range(J)]
    acc = [rng.uniform(300, 3000) for _ in range(J)]
    jerk = [rng.uniform(2000, 60000) for _ in range(J)]
    npts = rng.randint(3, 8)
    pts = [[rng.uniform(lo, hi) for lo, hi in ranges]]
    for _ in range(npts - 1):
        kind = rng.choice(["big", "small", "sub", "wrist"])
        p = list(pts[-1])
        for j in range(J):
            lo, hi = ranges[j]
            if kind == "big":
                dj = rng.uniform(-90, 90)
            elif kind == "small":
                dj = rng.uniform(-5, 5)
            elif kind == "sub":
                dj = rng.uniform(-0.5, 0.5)
            else:
                dj = rng.uniform(-1, 1) if j < 3 else rng.uniform(-120, 120)
            p[j] = float(np.clip(p[j] + dj, lo, hi))
        pts.append(p)
    speed = rng.uniform(0.3, 1.0)
    accp = rng.uniform(0.3, 1.0) if PROFILE != "smooth" else rng.uniform(0.5, 0.999)
    flyby = rng.random() < 0.4
    decimals = rng.choice([6, 4, 3])
    # timed moves: the synchronous trapezoid with the slowest joint at speed*vel, accp*acc
    segs = []  # (t0, a, b, s, T)
    t = 0.0
    for a, b in itertools.pairwise(pts):
        d = np.subtract(b, a)
        L = np.linalg.norm(d)
        if L == 0:
            continue
        u = np.abs(d) / L
        on = u > 1e-12
        vm = min(speed * vel[j] / u[j] for j in range(J) if on[j])
        am = min(accp * acc[j] / u[j] for j in range(J) if on[j])
        if PROFILE == "smooth":
            jm = min(accp * jerk[j] / u[j] for j in range(J) if on[j])
            s, T = quintic(L, vm, am, jm)
        else:
            s, T = trap(L, vm, am)
        segs.append((t, np.array(a), d / L, s, T))
        if flyby and rng.random() < 0.7:
            t += T * rng.uniform(0.6, 0.95)  # next move starts before this one ends: a blend
        else:
            t += T + (rng.choice([0, 0, rng.uniform(0.1, 2.0)]))
    end = max(t0 + T for t0, _, _, _, T in segs) + rng.choice([0.0, 0.5])
    n = int(np.ceil(end / H)) + 1
    tt = np.arange(n) * H
    q = np.tile(np.array(pts[0], dtype=float), (n, 1))
    for t0, _a, u, s, _T in segs:
        q += np.outer(s(tt - t0), u)
    q = np.round(q, decimals)
    lim = emi_check.Limits(vel, acc, jerk)
    return (
        q,
        lim,
        dict(
            profile=PROFILE,
            npts=npts,
            speed=round(speed, 2),
            accp=round(accp, 2),
            flyby=flyby,
            decimals=decimals,
        ),
    )


def write_emi(path, q):
    lines = [f"{i * H:.3f} " + " ".join(f"{x:.6f}" for x in row) for i, row in enumerate(q)]
    body = "\n".join(lines) + "\n"
    crc = emi_check.emi_crc(body)
    path.write_text(
        "[HEADER]\nGEAR_NOMINAL_VEL = 1.0\nNUM_ROB_JOINTS = 6\n"
        f"CRC = {crc}\n[RECORDS]\n{body}[END]\n"
    )


def cell_yaml(emi, lim, cycle):
    joints = "\n".join(
        f"      {j + 1}: {{max_velocity_deg_s: {lim.velocity[j]:.3f}, "
        f"max_acceleration_deg_s2: {lim.acceleration[j]:.3f}, "
        f"max_jerk_deg_s3: {lim.jerk[j]:.3f}}}"
        for j in range(6)
    )
    ct = f"cycle_time_s: {cycle}\n" if cycle else ""
    return (
        f"name: foreign\n{ct}robots:\n  - id: R1\n    model: KR30-3\n"
        f"    source: {{emi: {emi.name}}}\n    velocity_allowance: 1.0\n"
        f"    joints:\n{joints}\nzones: []\n"
    )


def run(seed):
    rng = random.Random(seed)
    q, lim, info = make_case(rng)
    orig_ok = not emi_check.limit_violations(q, lim)
    res = {"seed": seed, **info, "orig_ok": orig_ok, "records": len(q)}
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        write_emi(d / "in.emi", q)
        dur = (len(q) - 1) * H
        outcomes = []
        fastest = None
        for label, ct in (
            ("orig", None),
            ("3x", round(np.ceil(3 * dur / H) * H, 3)),
            ("1.02f", "F"),
        ):
            if ct == "F":
                if fastest is None:
                    break
                ct = round(np.ceil(1.02 * fastest / H) * H, 3)
            (d / "cell.yaml").write_text(cell_yaml(d / "in.emi", lim, ct))
            t0 = time.perf_counter()
            p = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "cellplan",
                    "optimize",
                    str(d / "cell.yaml"),
                    "--out",
                    str(d / "out"),
                    "--no-plots",
                    "-q",
                ],
                capture_output=True,
                text=True,
                cwd=str(ROOT),
            )
            w = time.perf_counter() - t0
            if p.returncode == 0:
                rep = json.loads((d / "out" / "report.json").read_text())
                fastest = fastest or rep.get("fastest_cycle_s")
                f = emi_check.check_emi(d / "out" / "R1.emi", lim, original=q)
                probs = f.problems
                if f.path_deviation_deg is not None and f.path_deviation_deg > 0.03:
                    probs = [*list(probs), f"path {f.path_deviation_deg:.4f}"]
                want = ct if ct else dur
                if abs(f.duration_s - round(want / H) * H) > 1e-6:
                    probs = [*list(probs), f"duration {f.duration_s} != {want}"]
                outcomes.append(
                    (label, "ok" if not probs else "BAD", round(w, 1), "; ".join(probs)[:200])
                )
            else:
                msg = (p.stderr.strip().splitlines() or ["?"])[-1][:300]
                outcomes.append(
                    (
                        label,
                        "refused" if p.returncode in (1, 2) else f"rc{p.returncode}",
                        round(w, 1),
                        msg,
                    )
                )
        res["out"] = outcomes
    return res


if __name__ == "__main__":
    from concurrent.futures import ProcessPoolExecutor

    seeds = range(int(sys.argv[1]), int(sys.argv[2]))
    import os

    PROFILE = os.environ.get("PROFILE", "trapezoid")
    globals()["PROFILE"] = PROFILE
    counts = {"planned": 0, "refused with a bound": 0, "undecided (both numbers)": 0,
              "problem": 0}
    with ProcessPoolExecutor(int(sys.argv[3]) if len(sys.argv) > 3 else 1) as ex:
        for r in ex.map(run, seeds):
            print(json.dumps(r), flush=True)
            for label, status, _wall, msg in r["out"]:
                if status == "ok":
                    counts["planned"] += 1
                elif label == "orig" and ("needs at least" in msg or "timing found" in msg):
                    counts["refused with a bound"] += 1
                elif label == "orig" and "a timing is known at" in msg and "none exists" in msg:
                    counts["undecided (both numbers)"] += 1  # neither planned nor proven
                else:
                    counts["problem"] += 1
            if len(r["out"]) < 3 and not any(o[0] == "1.02f" for o in r["out"]):
                counts["problem"] += 1  # no fastest cycle to plan at 1.02x
    print(f"\n{PROFILE} cases {len(seeds)}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    sys.exit(1 if counts["problem"] else 0)
