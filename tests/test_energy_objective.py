"""The symbolic energy objective equals the model's predicted energy of the same timing."""

from __future__ import annotations

import numpy as np
import pytest

from cellplan.energy.features import power_features
from cellplan.energy.models import PowerModel
from cellplan.energy.predict import predict_trajectory
from cellplan.retime.energy_objective import dwell_energy, energy_objective, knot_velocity
from tests.test_energy_synth import original_cycle, true_coefficients

ca = pytest.importorskip("casadi")


def test_objective_matches_prediction_on_the_recorded_grid() -> None:
    q = original_cycle()
    model = PowerModel(power_features(q[:1]).names, true_coefficients())
    h = 0.012
    u = ca.SX.sym("u", len(q) - 1)  # inverse steps, as in nlp.py; u = 1 is the recorded timing
    dt = h / u
    v = ca.DM(np.diff(q, axis=0) / h) * ca.repmat(u, 1, q.shape[1])
    zero = ca.DM.zeros(1, q.shape[1])
    vp = ca.vertcat(zero, v, zero)
    dtp = ca.vertcat(ca.DM(0), dt, ca.DM(0))
    width = (dtp[:-1] + dtp[1:]) / 2
    acc = (vp[1:, :] - vp[:-1, :]) / ca.repmat(width, 1, q.shape[1])
    f = ca.Function("f", [u], [energy_objective(model, q, knot_velocity(v), acc, width)])
    recorded = float(f(np.ones(len(q) - 1)))
    predicted = predict_trajectory(model, q).energy_kJ
    assert predicted is not None
    assert recorded / 1000 == pytest.approx(predicted, rel=0.01)
    # Slower everywhere (same path): less energy, as the model says.
    slower = float(f(np.full(len(q) - 1, 0.8)))
    assert slower < recorded
    assert dwell_energy(model, q[0], 2.0) == pytest.approx(
        2.0 * float(model.power_w(np.repeat(q[:1], 3, axis=0))[1]))
