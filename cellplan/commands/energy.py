"""``cellplan energy fit|predict``: energy models fitted on measured runs, and their predictions.

``cellplan energy fit --trajectory FILE --power CSV --out MODEL.json`` fits a whole-robot power
model on a power-meter trace; ``--log FILE`` instead fits per-joint current models on a logged run
(the log carries the angles). ``cellplan energy predict --model MODEL.json --trajectory FILE``
prints the predicted net, consumed and regenerated energy and the peak power.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "energy", help="fit an energy model on a measured run; predict a trajectory's energy",
        description="Energy models fitted by least squares on measured runs.",
    )
    esub = p.add_subparsers(dest="energy_command", required=True, metavar="ACTION")

    f = esub.add_parser(
        "fit", help="fit a model on a run: a power trace (--power) or logged currents (--log)",
        description="Fit an energy model and write MODEL.json; prints R², the energy error on the "
        "run and the cross-validation over the run's motions.",
    )
    f.add_argument("--trajectory", type=Path, help="EMI, logger or CSV file of the measured run")
    src = f.add_mutually_exclusive_group(required=True)
    src.add_argument("--power", type=Path, help="power trace CSV (comment lines, sample,power_W)")
    src.add_argument("--log", type=Path, help="KUKA logger file with motor currents")
    f.add_argument("--out", type=Path, required=True, help="where to write MODEL.json")
    f.add_argument("--robot-model", default="KR30-3",
                   help="robot model for the maximum currents of --log (default KR30-3)")
    f.add_argument("--fir-taps", type=int, default=101,
                   help="taps of the FIR filter applied to the trace (lab: 101; 0: unfiltered)")
    f.add_argument("--fir-cutoff", type=float, default=0.1,
                   help="cutoff of that filter as a fraction of Nyquist (lab: 0.1)")
    f.add_argument("--max-lag-s", type=float, default=3.0,
                   help="largest offset between trace and trajectory searched (s)")
    f.add_argument("--no-align", action="store_true",
                   help="one lag for the whole run; do not let standstills stretch")
    f.add_argument("--max-shift-s", type=float, default=0.6,
                   help="largest shift of one motion against the recorded timing (s)")
    f.add_argument("--resistance-ohm", default=None,
                   help="--log: winding resistance per joint, comma-separated (gives kJ)")
    f.add_argument("--back-emf", default=None,
                   help="--log: back-EMF constant per joint, V·s/rad at the joint, comma-separated")
    f.add_argument("--json", action="store_true", help="print the fit quality as JSON")
    f.set_defaults(func=run_fit)

    pr = esub.add_parser(
        "predict", help="predicted energy and peak power of a trajectory",
        description="Predict net, consumed and regenerated energy (kJ) and peak power (kW).",
    )
    pr.add_argument("--model", type=Path, required=True, help="MODEL.json from `energy fit`")
    pr.add_argument("--trajectory", type=Path, required=True, help="EMI, logger or CSV file")
    pr.add_argument("--json", action="store_true",
                    help="print {energy_kJ, consumed_kJ, regenerated_kJ, peak_power_kW, ...}")
    pr.set_defaults(func=run_predict)


def _floats(text: str | None, field: str, n: int) -> list[float] | None:
    from cellplan.errors import CellError

    if text is None:
        return None
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise CellError(f"'{text}' is not a comma-separated list of numbers", field=field) from None
    if len(vals) != n:
        raise CellError(f"needs {n} values (one per joint), got {len(vals)}", field=field)
    return vals


def run_fit(args: argparse.Namespace) -> int:
    from cellplan.commands.analyze import max_currents
    from cellplan.energy import model_io
    from cellplan.energy.runs import read_run
    from cellplan.errors import CellError

    if args.power is not None:
        from cellplan.energy.fit import fit_power_model
        from cellplan.energy.power_trace import FirFilter, read_power_csv

        if args.trajectory is None:
            raise CellError("--power needs --trajectory (the run the trace was measured on)",
                            field="--trajectory")
        if args.fir_taps < 0 or not 0 < args.fir_cutoff < 1:
            raise CellError("taps must be >= 0 and the cutoff in (0, 1)", field="--fir-taps")
        traj = read_run(args.trajectory)
        trace = read_power_csv(args.power)
        fit = fit_power_model(traj.positions_deg, trace, FirFilter(args.fir_taps, args.fir_cutoff),
                              max_lag_s=args.max_lag_s, align=not args.no_align,
                              max_shift_s=args.max_shift_s)
        model: Any = fit.model
        source = dict(model.source, trajectory=str(args.trajectory))
        model = type(model)(model.feature_names, model.coefficients, model.h, model.n_joints,
                            model.fir, model.quality, source)
    else:
        from cellplan.energy.fit_current import fit_current_model

        run = read_run(args.log)
        if args.trajectory is not None:
            raise CellError("--log carries the angles; leave out --trajectory",
                            field="--trajectory")
        if run.currents_pct is None:
            raise CellError("no motor currents in this file", file=str(args.log))
        n = run.n_joints
        model = fit_current_model(
            run, max_currents(args.robot_model, None),
            resistance_ohm=_floats(args.resistance_ohm, "--resistance-ohm", n),
            back_emf_v_s_rad=_floats(args.back_emf, "--back-emf", n),
        )
    model_io.save(model, args.out)
    if args.json:
        print(json.dumps(model_io.to_dict(model)["quality"], indent=2))
    else:
        _print_quality(model.kind, model.quality)
        print(f"wrote {args.out}")
    return 0


def _print_quality(kind: str, q: dict[str, Any]) -> None:
    if kind == "power":
        cv = q["cv"]
        shifts = q["motion_shifts_s"]
        print(f"lag {q['lag_s']:.3f} s; motions shifted by up to "
              f"{max((abs(s) for s in shifts), default=0.0):.3f} s")
        print(f"R² {q['r2']:.3f} (one lag only: {q['r2_lag_only']:.3f}), RMSE {q['rmse_W']:.0f} W")
        print(f"energy on the run: fitted {q['fitted_energy_kJ']:.2f} kJ, measured "
              f"{q['measured_energy_kJ']:.2f} kJ ({q['energy_error_pct']:+.2f} %)")
        print(f"cross-validation over {cv['folds']} motions: R² {cv['r2']:.3f}, energy error "
              f"per motion {cv['energy_mae_kJ']:.2f} kJ mean, {cv['energy_max_abs_error_kJ']:.2f} "
              f"kJ max, sum {cv['energy_sum_error_pct']:+.1f} % (ridge {cv['lambda']:g})")
        return
    print(f"{'joint':>5}  {'R²':>6}  {'CV R²':>6}  {'heat err %':>10}  {'mech err %':>10}")
    for j in q["joints"]:
        he = j["heat_error_pct"]
        me = j["mechanical_error_pct"]
        print(f"{j['joint']:>5}  {j['r2']:>6.3f}  {j['cv_r2']:>6.3f}  "
              f"{'n/a' if he is None else f'{he:+.1f}':>10}  "
              f"{'n/a' if me is None else f'{me:+.1f}':>10}")


def run_predict(args: argparse.Namespace) -> int:
    from cellplan.energy import load_model, predict_trajectory
    from cellplan.energy.runs import read_run
    from cellplan.errors import CellError

    model = load_model(args.model)
    traj = read_run(args.trajectory)
    try:
        pred = predict_trajectory(model, traj.positions_deg, model.h)
    except ValueError as e:
        raise CellError(str(e), file=str(args.trajectory)) from None
    if args.json:
        print(json.dumps(dict(pred.as_dict(), model=str(args.model),
                              trajectory=str(args.trajectory)), indent=2))
        return 0
    if pred.energy_kJ is None:
        print("no motor constants in the model: kJ unknown; per-joint integrals:")
        for key, vals in pred.per_joint.items():
            print(f"  {key}: " + ", ".join(f"{v:.2f}" for v in vals))
        return 0
    print(f"{args.trajectory}: {pred.duration_s:.3f} s")
    print(f"  energy (net)  {pred.energy_kJ:9.2f} kJ")
    print(f"  consumed      {pred.consumed_kJ:9.2f} kJ")
    print(f"  regenerated   {pred.regenerated_kJ:9.2f} kJ")
    print(f"  peak power    {pred.peak_power_kW:9.2f} kW")
    return 0
