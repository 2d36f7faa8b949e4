"""Least-squares fitting of energy models, with their quality: R², energy error, cross-validation.

Power models are fitted in the trace's own (filtered) domain: the lab's FIR filter is linear, so
filtering every regressor column with it and regressing the trace on the filtered columns fits the
*unfiltered* coefficients exactly. We do not deconvolve the trace: the filter removes everything
above ~4 Hz and inverting it amplifies noise without bound. Predictions are then unfiltered power;
the filter keeps DC, so net energy is the same either way.

Each fit is a ridge regression on RMS-scaled columns (the holding constant is not penalised) with
the physical sign bounds of ``features.py`` (``scipy.optimize.lsq_linear``). The ridge weight is
chosen by leave-one-motion-out cross-validation: the run is cut into blocks (a motion with the
standstill after it), each block is predicted by a model fitted on the others (trace rows within a
filter half-width of the block are left out of training, so the filter cannot leak it back in).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cellplan.energy.features import power_features
from cellplan.energy.lag import Alignment, align_motions, as_run_index, cross_correlation_lag
from cellplan.energy.models import PowerModel
from cellplan.energy.power_trace import FirFilter, PowerTrace
from cellplan.errors import CellError
from cellplan.trajectory import Array, Trajectory, split_segments

ALIGN_ROUNDS = 2
LAMBDAS = (1e-5, 1e-4, 1e-3, 1e-2, 3e-2, 1e-1)
"""Ridge weights tried by cross-validation (relative to the scaled normal matrix per sample)."""

BoolArray = NDArray[np.bool_]


def ridge_fit(
    a: Array, y: Array, lower: Array, upper: Array, lam: float, unpenalised: BoolArray | None = None
) -> Array:
    """``argmin |A x - y|² + lam·n·|S x|²`` with ``x >= 0`` where ``lower`` is 0 (S: column RMS).

    Bounds are either ``[0, inf)`` or free (what ``features.py`` uses). The least-squares problem
    is reduced to its ``R`` factor, then solved by NNLS with free columns split into ``x⁺ - x⁻``.
    """
    from scipy.optimize import nnls

    n, m = a.shape
    if np.any(np.isfinite(upper)) or np.any((lower != 0) & np.isfinite(lower)):
        raise ValueError("ridge_fit supports only bounds [0, inf) and free coefficients")
    scale = np.sqrt((a**2).mean(axis=0))
    scale[scale <= 1e-12 * max(float(scale.max(initial=0.0)), 1e-300)] = 1.0
    pen = np.full(m, np.sqrt(lam * n))
    if unpenalised is not None:
        pen[unpenalised] = 0.0
    a_s = a / scale
    # Normal equations of the augmented system, factored: |R x - z|² = |A x - y|² + ridge + const.
    gram = a_s.T @ a_s + np.diag(pen**2)
    r_fac = np.linalg.cholesky(gram + 1e-12 * np.trace(gram) / m * np.eye(m)).T
    z = np.linalg.solve(r_fac.T, a_s.T @ y)
    free = ~np.isfinite(lower)
    cols = np.hstack([r_fac, -r_fac[:, free]])
    sol, _ = nnls(cols, z, maxiter=50 * cols.shape[1])
    x_s = sol[:m].copy()
    x_s[free] -= sol[m:]
    return np.asarray(x_s / scale, dtype=float)


def r_squared(y: Array, fitted: Array) -> float:
    resid = y - fitted
    total = float(((y - y.mean()) ** 2).sum())
    return 1.0 - float(resid @ resid) / total if total > 0 else 0.0


@dataclass(frozen=True)
class PowerFit:
    """A fitted power model, how the trace was aligned, and the filtered fit at every sample."""

    model: PowerModel
    alignment: Alignment
    fitted_trace_w: Array
    as_run_positions_deg: Array


def _motions(positions_deg: Array, h: float) -> list[tuple[int, int]]:
    segs = split_segments(Trajectory.on_grid(positions_deg, h))
    return [(s.start, s.stop) for s in segs if s.kind == "motion"]


class _Problem:
    """The trajectory, the trace and the filter, with the design matrix of an alignment."""

    def __init__(self, positions_deg: Array, trace: PowerTrace, fir: FirFilter) -> None:
        self.q = np.asarray(positions_deg, dtype=float)
        self.y = np.asarray(trace.power_w, dtype=float)
        self.fir = fir
        self.h = trace.h
        self.n_raw = len(self.y) - fir.extra_samples
        if self.n_raw < 2:
            raise CellError(
                f"the power trace has {len(self.y)} samples, fewer than its filter's "
                f"{fir.taps} taps",
                file=trace.source or None,
                hint="check --fir-taps or the trace file",
            )
        self.motions = _motions(self.q, self.h)
        self.record_feats = power_features(self.q, self.h)
        self.free = np.array([n == "holding" for n in self.record_feats.names])

    def design(self, al: Alignment) -> tuple[Array, Array, NDArray[np.int64]] | None:
        idx = as_run_index(len(self.q), self.motions, al, self.n_raw)
        if idx is None:
            return None
        # Features of the as-run timeline are those of the records it repeats: a standstill has
        # zero velocity and acceleration whichever record it holds, so no need to recompute them.
        a = self.fir.apply(self.record_feats.values[idx])
        return self.q[idx], a, idx

    def solve(self, a: Array, lam: float, rows: BoolArray | None = None) -> Array:
        f = self.record_feats
        if rows is None:
            return ridge_fit(a, self.y, f.lower, f.upper, lam, self.free)
        return ridge_fit(a[rows], self.y[rows], f.lower, f.upper, lam, self.free)


def fit_power_model(
    positions_deg: Array,
    trace: PowerTrace,
    fir: FirFilter | None = None,
    *,
    max_lag_s: float = 3.0,
    align: bool = True,
    max_shift_s: float = 0.6,
    lambdas: tuple[float, ...] = LAMBDAS,
) -> PowerFit:
    """Fit a whole-robot power model on one measured run.

    In: the run's postures (12 ms records, degrees), its power trace and the trace's filter.
    Steps: lag by least squares over ``±max_lag_s`` (seeded by cross-correlation); with
    ``align``, each motion shifted by up to ``max_shift_s`` (the standstills around it absorb it),
    shifts kept only if they lower the leave-one-motion-out CV error; ridge weight by the same
    CV; final fit on everything. ``CellError`` when the trace is too short to align.
    """
    fir = fir or FirFilter()
    prob = _Problem(positions_deg, trace, fir)
    h = prob.h
    max_lag = round(max_lag_s / h)
    lag0 = cross_correlation_lag(prob.y, prob.q, fir, max_lag, h)
    scan_lam = 1e-4
    shifts0 = [0] * len(prob.motions)
    scores: dict[int, float] = {}

    def score(lag: int) -> float:
        if lag not in scores:
            d = prob.design(Alignment(lag, shifts0))
            if d is None:
                scores[lag] = np.inf
            else:
                r = prob.y - d[1] @ prob.solve(d[1], scan_lam)
                scores[lag] = float(r @ r)
        return scores[lag]

    # The residual of a least-squares fit is the real criterion; the cross-correlation is only a
    # first guess (a proxy can miss when gravity dominates). Coarse over the range, then fine.
    hi = max(prob.n_raw - len(prob.q) + max_lag, -max_lag)
    coarse = [*range(-max_lag, hi + 1, 5), *range(lag0 - 4, lag0 + 5)]
    best_lag = min(coarse, key=score)
    best_lag = min(range(best_lag - 4, best_lag + 5), key=score)
    best = (score(best_lag), Alignment(best_lag, shifts0)) if np.isfinite(score(best_lag)) else None
    if best is None:
        raise CellError("could not line up the power trace with the trajectory",
                        file=trace.source or None)
    alignment = lag_only = best[1]
    d = prob.design(alignment)
    assert d is not None
    r2_lag_only = r_squared(prob.y, d[1] @ prob.solve(d[1], scan_lam))
    if align and prob.motions:
        max_shift = round(max_shift_s / h)
        for _ in range(ALIGN_ROUNDS):
            d = prob.design(alignment)
            assert d is not None
            per_motion = np.vstack([prob.record_feats.values @ c
                                    for c in leave_one_out_coefficients(prob, d[1], d[2],
                                                                        scan_lam)])
            alignment = align_motions(prob.y, per_motion, prob.motions, alignment, fir,
                                      max_shift)
    # Keep the per-motion shifts only if they predict held-out motions better than one lag.
    candidates = [alignment] if alignment == lag_only else [lag_only, alignment]
    scored = []
    for al in candidates:
        d = prob.design(al)
        assert d is not None
        cvs = {lam: cross_validate(prob, d[1], d[2], lam) for lam in lambdas}
        lam = min(cvs, key=lambda k: cvs[k]["sse"])
        scored.append((cvs[lam]["sse"], al, d, lam, cvs[lam]))
    _, alignment, (run, a, _), lam_best, cv_best = min(scored, key=lambda t: t[0])
    coef = prob.solve(a, lam_best)
    fitted = a @ coef
    model = PowerModel(prob.record_feats.names, coef, h, prob.q.shape[1], fir)
    quality = _quality(prob, model, fitted, run, alignment, r2_lag_only, lam_best, cv_best,
                       trace)
    model = PowerModel(model.feature_names, coef, h, prob.q.shape[1], fir, quality,
                       {"trace": trace.source, "trace_summary": dict(trace.summary)})
    return PowerFit(model, alignment, fitted, run)


def _blocks(prob: _Problem, idx: NDArray[np.int64]) -> NDArray[np.int64]:
    """Block (motion number) of every trace row, by the record at the row's filter centre."""
    starts = np.array([m[0] for m in prob.motions[1:]], dtype=np.int64)
    block_of_record = np.searchsorted(starts, np.arange(len(prob.q)), side="right")
    half = prob.fir.extra_samples // 2
    centre = np.clip(np.arange(len(prob.y)) - half, 0, prob.n_raw - 1)
    return np.asarray(block_of_record[idx[centre]], dtype=np.int64)


def leave_one_out_coefficients(
    prob: _Problem, a: Array, idx: NDArray[np.int64], lam: float
) -> list[Array]:
    """Per motion, the coefficients fitted without the trace rows of that motion's block."""
    blocks = _blocks(prob, idx)
    out = []
    for k in range(len(prob.motions)):
        train = _training_rows(blocks == k, prob.fir.extra_samples // 2)
        enough = train.sum() >= a.shape[1] * 3
        out.append(prob.solve(a, lam, train) if enough else prob.solve(a, lam))
    return out


def _training_rows(test: BoolArray, half: int) -> BoolArray:
    """Rows farther than a filter half-width from every test row."""
    near = np.convolve(test.astype(float), np.ones(2 * half + 1), mode="same") > 0
    return np.asarray(~near)


def cross_validate(
    prob: _Problem, a: Array, idx: NDArray[np.int64], lam: float
) -> dict[str, Any]:
    """Leave-one-motion-out predictions of the trace; pooled R² and per-block energy errors."""
    blocks = _blocks(prob, idx)
    half = prob.fir.extra_samples // 2
    pred = np.full(len(prob.y), np.nan)
    errors_kj: list[float] = []
    measured_kj: list[float] = []
    for k in np.unique(blocks):
        test = blocks == k
        train = _training_rows(test, half)
        if train.sum() < a.shape[1] * 3:
            continue
        coef = prob.solve(a, lam, train)
        pred[test] = a[test] @ coef
        errors_kj.append(float((pred[test] - prob.y[test]).sum() * prob.h / 1000))
        measured_kj.append(float(prob.y[test].sum() * prob.h / 1000))
    ok = ~np.isnan(pred)
    resid = prob.y[ok] - pred[ok]
    err = np.abs(np.array(errors_kj)) if errors_kj else np.zeros(1)
    total = float(np.abs(np.array(measured_kj)).sum()) if measured_kj else 0.0
    return {
        "folds": len(errors_kj),
        "lambda": lam,
        "sse": float(resid @ resid) if len(resid) else np.inf,
        "r2": r_squared(prob.y[ok], pred[ok]) if ok.any() else 0.0,
        "energy_mae_kJ": float(err.mean()),
        "energy_max_abs_error_kJ": float(err.max()),
        "energy_abs_error_pct": 100.0 * float(err.sum()) / total if total > 0 else 0.0,
        "energy_sum_error_pct": 100.0 * float(np.sum(errors_kj)) / total if total > 0 else 0.0,
    }


def _quality(
    prob: _Problem,
    model: PowerModel,
    fitted: Array,
    run: Array,
    alignment: Alignment,
    r2_lag_only: float,
    lam: float,
    cv: dict[str, Any],
    trace: PowerTrace,
) -> dict[str, Any]:
    from cellplan.energy.predict import summarise

    measured_kj = float(prob.y.sum() * prob.h / 1000)
    fitted_kj = float(fitted.sum() * prob.h / 1000)
    window = summarise(model.power_w(run), prob.h)
    return {
        "r2": r_squared(prob.y, fitted),
        "r2_lag_only": r2_lag_only,
        "rmse_W": float(np.sqrt(np.mean((prob.y - fitted) ** 2))),
        "lag_samples": alignment.lag_samples,
        "lag_s": alignment.lag_s(prob.h),
        "motion_shifts_s": [s * prob.h for s in alignment.motion_shifts],
        "lambda": lam,
        "measured_energy_kJ": measured_kj,
        "fitted_energy_kJ": fitted_kj,
        "energy_error_pct": 100.0 * (fitted_kj - measured_kj) / measured_kj if measured_kj else 0.0,
        "window_prediction": window.as_dict(),
        "measured_summary": dict(trace.summary),
        "cv": {k: v for k, v in cv.items() if k != "sse"},
        "coefficients": dict(zip(model.feature_names, map(float, model.coefficients), strict=True)),
    }
