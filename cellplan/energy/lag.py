"""Aligning a measured power trace with the trajectory it was measured on.

A trace was cut by hand: the trajectory's first record sits ``lag`` samples after the trace's
first (unfiltered) sample, up to a couple of seconds either way. We estimate the lag by
cross-correlating the trace with a motion proxy (``Σ |acc·vel|`` of the big joints, filtered like
the trace), then refine it by least squares in ``fit.py``.

The run that was measured need not have the recorded dwell durations: a robot that waits for
another robot of the cell waits as long as it has to. ``Alignment.motion_shifts`` moves each
motion by a few samples, lengthening or shortening the standstills around it (the motions
themselves keep their recorded timing); ``as_run_index`` turns that into the record index at every
trace sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from cellplan.energy.features import kinematics
from cellplan.energy.power_trace import FirFilter
from cellplan.trajectory import H_S, Array

IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Alignment:
    """Record 0 at raw trace sample ``lag_samples``; motion ``k`` moved by ``motion_shifts[k]``."""

    lag_samples: int
    motion_shifts: list[int] = field(default_factory=list)

    def lag_s(self, h: float = H_S) -> float:
        return self.lag_samples * h

    def with_shift(self, k: int, shift: int) -> Alignment:
        shifts = list(self.motion_shifts)
        shifts[k] = shift
        return Alignment(self.lag_samples, shifts)


def motion_proxy(positions_deg: Array, h: float = H_S) -> Array:
    """``Σ_j |acc_j·vel_j|`` over joints 1–3 (all joints if fewer): where power peaks."""
    _, vel, acc = kinematics(positions_deg, h)
    k = min(3, vel.shape[1])
    return np.asarray(np.abs(acc[:, :k] * vel[:, :k]).sum(axis=1), dtype=float)


def cross_correlation_lag(
    trace_w: Array, positions_deg: Array, fir: FirFilter, max_lag_samples: int, h: float = H_S
) -> int:
    """The lag (raw samples) that best lines up the filtered motion proxy with the trace.

    Candidates run from ``-max_lag_samples`` to ``n_raw - n_records + max_lag_samples`` where
    ``n_raw`` is the trace length without the filter's extra samples.
    """
    proxy = fir.apply(motion_proxy(positions_deg, h))
    y = np.asarray(trace_w, dtype=float)
    y = y - y.mean()
    proxy = proxy - proxy.mean()
    full = np.correlate(y, proxy, mode="full")  # index i ↔ shift i - (len(proxy) - 1)
    shifts = np.arange(len(full)) - (len(proxy) - 1)
    n_raw = len(y) - fir.extra_samples
    lo = -max_lag_samples
    hi = n_raw - len(positions_deg) + max_lag_samples
    ok = (shifts >= lo) & (shifts <= max(hi, lo))
    if not ok.any():
        return 0
    best = int(np.argmax(np.where(ok, full, -np.inf)))
    return int(shifts[best])


def as_run_index(
    n_records: int, motions: list[tuple[int, int]], alignment: Alignment, n_raw: int
) -> IntArray | None:
    """Record index at each of ``n_raw`` raw trace samples, or ``None`` if two motions overlap.

    Motion ``k`` (records ``start..stop``) runs from raw sample ``lag + start + shift_k`` on at its
    recorded pace. Before the first motion the robot holds its first posture, between motions the
    posture where the previous one ended, after the last motion its last posture. Samples before
    the trace's start are dropped.
    """
    shifts = alignment.motion_shifts or [0] * len(motions)
    out = np.zeros(n_raw, dtype=np.int64)

    def put(begin: int, values: IntArray) -> None:
        lo, hi = max(begin, 0), min(begin + len(values), n_raw)
        if lo < hi:
            out[lo:hi] = values[lo - begin : hi - begin]

    pos = alignment.lag_samples if not motions else min(alignment.lag_samples, 0)
    hold = 0
    for (start, stop), shift in zip(motions, shifts, strict=True):
        at = alignment.lag_samples + start + shift
        if at < pos:
            return None
        put(pos, np.full(at - pos, hold, dtype=np.int64))
        put(at, np.arange(start, stop, dtype=np.int64))
        pos = at + (stop - start)
        hold = stop
    last = n_records - 1 if not motions else hold
    if pos < n_raw:
        put(pos, np.full(n_raw - pos, last, dtype=np.int64))
    return out


def align_motions(
    trace_w: Array,
    record_power_w: Array,
    motions: list[tuple[int, int]],
    start: Alignment,
    fir: FirFilter,
    max_shift_samples: int,
    sweeps: int = 2,
) -> Alignment:
    """Shift each motion (by at most ``±max_shift_samples``) to best fit the trace.

    ``record_power_w`` is a model's power at every record of the trajectory, or one row per
    motion (the power used to place motion ``k``: best a model fitted without motion ``k``, so
    that a misplaced motion cannot bend the model towards itself); the trace is compared with
    ``fir(record_power_w[as_run_index])`` in the least-squares sense, one motion at a time in
    order (coordinate descent, ``sweeps`` passes). Dwells absorb the shifts; motions
    never overlap. A shift changes the prediction only between the neighbouring motions, so each
    candidate is scored on that window alone.
    """
    y = np.asarray(trace_w, dtype=float)
    power = np.asarray(record_power_w, dtype=float)
    per_motion = power.ndim == 2
    b = fir.coefficients
    n_raw = len(y) - fir.extra_samples
    shifts = list(start.motion_shifts or [0] * len(motions))
    lag = start.lag_samples
    lengths = [stop - begin for begin, stop in motions]
    n_records = power.shape[-1]

    def at(k: int) -> int:
        return lag + motions[k][0] + shifts[k]

    for _ in range(sweeps):
        changed = False
        for k, (begin, stop) in enumerate(motions):
            p = power[k] if per_motion else power
            idx = as_run_index(n_records, motions, Alignment(lag, shifts), n_raw)
            assert idx is not None
            x = p[idx]
            resid = y - np.convolve(x, b)
            lo = at(k - 1) + lengths[k - 1] if k > 0 else min(lag, 0)
            hi = at(k + 1) if k + 1 < len(motions) else n_raw
            w_lo, w_hi = max(lo, 0), min(hi, n_raw)
            if w_lo >= w_hi:
                continue
            hold_before = p[motions[k - 1][1]] if k > 0 else p[0]
            r_rows = resid[w_lo : w_hi + len(b) - 1]
            base = float(r_rows @ r_rows)
            best = (0.0, shifts[k])
            for shift in range(-max_shift_samples, max_shift_samples + 1):
                a = lag + begin + shift
                if shift == shifts[k] or a < lo or a + lengths[k] > hi:
                    continue
                local = np.empty(hi - lo)
                local[: a - lo] = hold_before
                local[a - lo : a - lo + lengths[k]] = p[begin:stop]
                local[a - lo + lengths[k] :] = p[stop]
                delta = local[w_lo - lo : w_hi - lo] - x[w_lo:w_hi]
                r_new = r_rows - np.convolve(delta, b)
                gain = float(r_new @ r_new) - base
                if gain < best[0] - 1e-9 * max(base, 1.0):
                    best = (gain, shift)
            if best[1] != shifts[k]:
                shifts[k] = best[1]
                changed = True
        if not changed:
            break
    return Alignment(lag, shifts)
