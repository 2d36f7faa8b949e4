"""Energy model on the real R30 run: fit quality and predicted energy of three timings.

Fits the power model on R30_original.emi + R30_original_power.csv (the original run only), then
predicts the original, the lab's re-timing (R30_optimized.emi) and cellplan's own re-timing of
examples/cells/r30_real.yaml (acceleration objective, 49.992 s budget). Prints tables.

    .venv/bin/python bench/energy_fit.py [--no-plan]
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
AREUS = REPO.parent / "shared" / "data" / "areus"


def main() -> int:
    from cellplan.energy import predict_trajectory
    from cellplan.energy.fit import fit_power_model
    from cellplan.energy.power_trace import read_power_csv
    from cellplan.io import emi

    if not (AREUS / "R30_original.emi").is_file():
        print(f"real data not found at {AREUS}")
        return 1
    warnings.simplefilter("ignore", emi.CrcMismatchWarning)
    org = emi.read(AREUS / "R30_original.emi").trajectory.positions_deg
    lab = emi.read(AREUS / "R30_optimized.emi").trajectory.positions_deg
    trace = read_power_csv(AREUS / "R30_original_power.csv")
    for align in (False, True):
        t0 = time.perf_counter()
        fit = fit_power_model(org, trace, align=align)
        q = fit.model.quality
        cv = q["cv"]
        print(f"\n## fit ({'per-motion alignment allowed' if align else 'one lag only'}), "
              f"{time.perf_counter() - t0:.2f} s")
        print("| lag s | max shift s | R² | energy err % | CV R² | CV MAE kJ/motion | "
              "CV max kJ | CV sum err % | ridge |")
        print("|---|---|---|---|---|---|---|---|---|")
        shift = max((abs(s) for s in q["motion_shifts_s"]), default=0.0)
        print(f"| {q['lag_s']:.3f} | {shift:.3f} | {q['r2']:.3f} | {q['energy_error_pct']:+.3f} | "
              f"{cv['r2']:.3f} | {cv['energy_mae_kJ']:.2f} | {cv['energy_max_abs_error_kJ']:.2f} "
              f"| {cv['energy_sum_error_pct']:+.1f} | {cv['lambda']:g} |")
        w, s = q["window_prediction"], q["measured_summary"]
        print(f"measured window: net {s.get('net_energy_kJ')} consumed {s.get('consumed_kJ')} "
              f"regenerated {s.get('regenerated_kJ')} peak {s.get('peak_power_kW')} (raw 10 kHz)")
        print(f"model, window:   net {w['energy_kJ']:.2f} consumed {w['consumed_kJ']:.2f} "
              f"regenerated {w['regenerated_kJ']:.2f} peak {w['peak_power_kW']:.2f}")
    timings = {"original (39.468 s)": org, "lab re-timing (49.992 s)": lab}
    if "--no-plan" not in sys.argv:
        from cellplan.model import load_cell
        from cellplan.plan import plan

        p = plan(load_cell(REPO / "examples" / "cells" / "r30_real.yaml"))
        timings["cellplan, acceleration objective"] = p.robots[0].optimized_deg
    print("\n## predicted energy (model fitted with alignment)")
    print("| timing | duration s | net kJ | consumed kJ | regenerated kJ | peak kW |")
    print("|---|---|---|---|---|---|")
    for name, q_deg in timings.items():
        e = predict_trajectory(fit.model, q_deg)
        print(f"| {name} | {e.duration_s:.3f} | {e.energy_kJ:.2f} | {e.consumed_kJ:.2f} | "
              f"{e.regenerated_kJ:.2f} | {e.peak_power_kW:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
