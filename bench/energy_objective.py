"""Acceleration objective against the fitted energy objective on the R30 cycle, by predicted energy.

Both re-time examples/cells/r30_real.yaml (49.992 s, the lab's limits); the energy model is fitted
on the original run (R30_original_power.csv). The energy objective needs the retime NLP to accept a
model (``RobotProblem.energy_model``, see cellplan/retime/energy_objective.py); until it does, this
prints the acceleration objective's row only and says so.

    .venv/bin/python bench/energy_objective.py
"""

from __future__ import annotations

import dataclasses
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
    from cellplan.model import load_cell
    from cellplan.plan import plan
    from cellplan.retime.problem import RobotProblem
    from cellplan.trajectory import acceleration_cost

    if not (AREUS / "R30_original.emi").is_file():
        print(f"real data not found at {AREUS}")
        return 1
    warnings.simplefilter("ignore", emi.CrcMismatchWarning)
    org = emi.read(AREUS / "R30_original.emi").trajectory.positions_deg
    model = fit_power_model(org, read_power_csv(AREUS / "R30_original_power.csv")).model
    loaded = load_cell(REPO / "examples" / "cells" / "r30_real.yaml")
    weights = [20, 20, 20, 10, 7, 5]
    rows = []
    t0 = time.perf_counter()
    p = plan(loaded)
    rows.append(("acceleration", p.robots[0].optimized_deg, time.perf_counter() - t0))
    wired = "energy_model" in {f.name for f in dataclasses.fields(RobotProblem)}
    if wired:
        cell = loaded.cell.model_copy(update={"options": loaded.cell.options.model_copy(
            update={"objective": "energy"})})
        robots = [r.model_copy(update={"energy_model": str(Path("/tmp/r30_energy.json"))})
                  for r in cell.robots]
        from cellplan.energy import save_model

        save_model(model, "/tmp/r30_energy.json")
        loaded_e = dataclasses.replace(loaded, cell=cell.model_copy(update={"robots": robots}))
        t0 = time.perf_counter()
        pe = plan(loaded_e)
        rows.append(("energy", pe.robots[0].optimized_deg, time.perf_counter() - t0))
    print("| objective | plan s | predicted net kJ | consumed kJ | regenerated kJ | peak kW | "
          "acceleration cost |")
    print("|---|---|---|---|---|---|---|")
    lab = emi.read(AREUS / "R30_optimized.emi").trajectory.positions_deg
    for name, q, secs in [("original", org, 0.0), ("lab", lab, 0.0), *rows]:
        e = predict_trajectory(model, q)
        print(f"| {name} | {secs:.2f} | {e.energy_kJ:.2f} | {e.consumed_kJ:.2f} | "
              f"{e.regenerated_kJ:.2f} | {e.peak_power_kW:.2f} | "
              f"{acceleration_cost(q, weights):.3e} |")
    if not wired:
        print("\nenergy objective: not wired into cellplan/retime yet (RobotProblem.energy_model)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
