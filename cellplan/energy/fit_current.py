"""Per-joint motor current models fitted on a logged run (logger currents, BRIEF.md §4).

Each joint's current ``I_j`` (A) is regressed on ``features.current_features`` (acceleration,
velocity, smoothed sign of velocity, gravity terms, offset) by ridge least squares, the ridge
weight chosen by leave-one-motion-out cross-validation. Logged currents and angles are sampled
together, so there is no lag to estimate and no filter. The quality per joint: R², the error of
the run's ``∫I² dt`` (heat) and ``∫I·ω dt`` (mechanical), and the CV R².
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cellplan.energy.analysis import currents_a
from cellplan.energy.features import current_features, kinematics
from cellplan.energy.fit import LAMBDAS, BoolArray, r_squared, ridge_fit
from cellplan.energy.lag import IntArray
from cellplan.energy.models import CurrentModel, JointCurrentModel
from cellplan.errors import CellError
from cellplan.trajectory import Array, Trajectory, split_segments


def _pct_error(pred: float, meas: float) -> float | None:
    return 100.0 * (pred - meas) / meas if abs(meas) > 1e-12 else None


def fit_current_model(
    run: Trajectory,
    max_current_a: list[float],
    *,
    resistance_ohm: list[float] | None = None,
    back_emf_v_s_rad: list[float] | None = None,
    lambdas: tuple[float, ...] = LAMBDAS,
) -> CurrentModel:
    """Fit one current model per joint on a logged run with currents; ``CellError`` if too short."""
    current = currents_a(run, max_current_a)
    q = run.positions_deg
    h = float(np.median(np.diff(run.times_s))) if run.n_records > 1 else 0.012
    if run.n_records < 50:
        raise CellError(f"the run has {run.n_records} records, too few to fit a model",
                        file=run.source or None)
    segs = split_segments(run)
    starts = np.array([s.start for s in segs if s.kind == "motion"][1:], dtype=np.int64)
    blocks = np.searchsorted(starts, np.arange(run.n_records), side="right")
    _, vel, _ = kinematics(q, h)
    joints: list[JointCurrentModel] = []
    quality: dict[str, Any] = {"joints": []}
    for j in range(run.n_joints):
        feats = current_features(q, j, h)
        y = current[:, j]
        free = np.array([n == "offset" for n in feats.names])
        cv = {lam: _cv(feats.values, y, blocks, feats.lower, feats.upper, lam, free)
              for lam in lambdas}
        lam = min(cv, key=lambda k: cv[k][0])
        coef = ridge_fit(feats.values, y, feats.lower, feats.upper, lam, free)
        fitted = feats.values @ coef
        joints.append(JointCurrentModel(feats.names, coef))
        quality["joints"].append({
            "joint": j + 1,
            "r2": r_squared(y, fitted),
            "cv_r2": cv[lam][1],
            "lambda": lam,
            "heat_error_pct": _pct_error(float((fitted**2).sum()), float((y**2).sum())),
            "mechanical_error_pct": _pct_error(float((fitted * vel[:, j]).sum()),
                                               float((y * vel[:, j]).sum())),
            "coefficients": dict(zip(feats.names, map(float, coef), strict=True)),
        })
    return CurrentModel(joints, list(max_current_a[: run.n_joints]), h, resistance_ohm,
                        back_emf_v_s_rad, quality, {"log": run.source})


def _cv(x: Array, y: Array, blocks: IntArray, lower: Array, upper: Array, lam: float,
        free: BoolArray) -> tuple[float, float]:
    """Leave-one-block-out SSE and R² of one joint's current."""
    pred = np.full(len(y), np.nan)
    for k in np.unique(blocks):
        test = blocks == k
        if (~test).sum() < 3 * x.shape[1]:
            continue
        coef = ridge_fit(x[~test], y[~test], lower, upper, lam, free)
        pred[test] = x[test] @ coef
    ok = ~np.isnan(pred)
    if not ok.any():
        return np.inf, 0.0
    resid = y[ok] - pred[ok]
    return float(resid @ resid), r_squared(y[ok], pred[ok])
