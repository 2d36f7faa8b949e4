"""Energy: the thesis's savings from logged currents, and models fitted on measured runs.

- ``analysis``: heat and mechanical savings per joint between two logged runs (BRIEF.md §4).
- ``features``: the physically meaningful regressors (inertia, friction, gravity, holding).
- ``power_trace``: power-meter CSV traces and the lab's FIR filter.
- ``lag``: lining up a trace with its trajectory (cross-correlation, per-motion shifts).
- ``fit`` / ``fit_current``: ridge least squares with sign bounds, cross-validated over motions.
- ``predict``: ``predict_trajectory(model, positions_deg)`` → ``EnergyPrediction``.
- ``model_io``: MODEL.json.
"""

from cellplan.energy.model_io import load as load_model
from cellplan.energy.model_io import save as save_model
from cellplan.energy.models import CurrentModel, EnergyModel, PowerModel
from cellplan.energy.predict import EnergyPrediction, predict_trajectory

__all__ = [
    "CurrentModel",
    "EnergyModel",
    "EnergyPrediction",
    "PowerModel",
    "load_model",
    "predict_trajectory",
    "save_model",
]
