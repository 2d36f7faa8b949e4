"""Regressors of an energy model: physically meaningful functions of the joint motion.

Motor power is ``P = R·I² + K·ω·I`` per joint (BRIEF.md §4) and the current follows the torque
``τ = M(q)·acc + friction(vel) + g(q)``. Expanding the product gives the terms below, each linear in
an unknown coefficient, so the model is fitted by (bounded, ridge) least squares:

- ``acc·vel`` (inertial power, ``d/dt ½Mv²``; negative while braking: regeneration),
- ``acc²`` (copper heat of the inertial torque), ``vel²`` (viscous friction and its heat),
- ``|vel|`` (Coulomb friction),
- ``d/dt`` of the gravity potential of joints 2/3 (sin/cos of ``q2`` and ``q2+q3``): lifting costs,
  lowering regenerates; it sums to zero over a closed cycle,
- holding power: a constant (drives, brakes released) plus the copper heat of holding the arm
  against gravity, ``cos²q2``, ``cos q2·sin(q2+q3)``, ``sin²(q2+q3)`` (KUKA angles: ``q2 = -90``
  is the upper arm upright, ``q3 = 90`` the forearm level),
- joint 1's inertia grows with the arm's reach: ``acc1·vel1`` times the same three posture terms.

Dissipative terms (heat, friction, holding) carry a lower bound of zero: a model that "gains"
energy from friction fits noise and does not generalise to another timing.

Angles come in degrees; inside, radians and seconds. Velocity and acceleration are central
differences on the 12 ms grid with the robot at rest before and after.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cellplan.trajectory import H_S, Array

NONNEG = (0.0, np.inf)
FREE = (-np.inf, np.inf)


@dataclass(frozen=True)
class FeatureMatrix:
    """Columns of regressors (``values`` is ``(n_records, n_features)``) with names and bounds."""

    values: Array
    names: list[str]
    lower: Array
    upper: Array


def kinematics(positions_deg: Array, h: float = H_S) -> tuple[Array, Array, Array]:
    """Positions (rad), velocity (rad/s) and acceleration (rad/s²), same length as the input."""
    r = np.radians(np.asarray(positions_deg, dtype=float))
    if len(r) == 0:
        z = np.zeros((0, r.shape[1] if r.ndim == 2 else 0))
        return z, z, z
    pad = np.vstack([r[:1], r, r[-1:]])
    vel = (pad[2:] - pad[:-2]) / (2 * h)
    acc = (pad[2:] - 2 * pad[1:-1] + pad[:-2]) / h**2
    return r, vel, acc


def _posture_terms(r: Array) -> tuple[Array, Array]:
    """(cos q2, sin(q2+q3)): horizontal reach of upper arm and forearm (KUKA convention)."""
    if r.shape[1] < 3:
        z = np.zeros(len(r))
        return z, z
    return np.cos(r[:, 1]), np.sin(r[:, 1] + r[:, 2])


def power_features(positions_deg: Array, h: float = H_S) -> FeatureMatrix:
    """Regressors of the whole-robot electrical power (W) at every record.

    In: postures ``(n, joints)`` in degrees on the ``h`` grid. Out: a ``FeatureMatrix``; the model's
    power is ``values @ coefficients``. Joints 2 and 3 (if present) give the gravity terms.
    """
    r, vel, acc = kinematics(positions_deg, h)
    cols = power_columns(r, vel, acc, np.abs, lambda c: c)
    values = np.column_stack([c for _, c, _ in cols]) if cols else np.zeros((len(r), 0))
    return FeatureMatrix(
        values,
        [n for n, _, _ in cols],
        np.array([b[0] for _, _, b in cols]),
        np.array([b[1] for _, _, b in cols]),
    )


def power_columns(
    r: Array, vel: Any, acc: Any, abs_fn: Callable[[Any], Any], const: Callable[[Array], Any]
) -> list[tuple[str, Any, tuple[float, float]]]:
    """The power regressors as ``(name, column, bounds)``, for numpy or symbolic (CasADi) input.

    ``r`` are the postures in rad (numbers: the path is fixed); ``vel`` and ``acc`` (rad/s,
    rad/s²) may be symbolic matrices with the same rows. ``abs_fn`` is the absolute value to use
    (a smooth one for a solver), ``const`` turns a numpy column into the symbolic type.
    """
    out: list[tuple[str, Any, tuple[float, float]]] = []

    def add(name: str, col: Any, bound: tuple[float, float]) -> None:
        out.append((name, col, bound))

    for j in range(r.shape[1]):
        n = j + 1
        add(f"acc{n}*vel{n}", acc[:, j] * vel[:, j], NONNEG)
        add(f"acc{n}^2", acc[:, j] ** 2, NONNEG)
        add(f"vel{n}^2", vel[:, j] ** 2, NONNEG)
        add(f"|vel{n}|", abs_fn(vel[:, j]), NONNEG)
    if r.shape[1] >= 3:
        q2 = r[:, 1]
        q23 = r[:, 1] + r[:, 2]
        w2 = vel[:, 1]
        w23 = vel[:, 1] + vel[:, 2]
        add("d/dt sin(q2)", const(np.cos(q2)) * w2, FREE)
        add("d/dt cos(q2)", const(-np.sin(q2)) * w2, FREE)
        add("d/dt sin(q2+q3)", const(np.cos(q23)) * w23, FREE)
        add("d/dt cos(q2+q3)", const(-np.sin(q23)) * w23, FREE)
    add("holding", const(np.ones(len(r))), NONNEG)
    if r.shape[1] >= 3:
        c2, s23 = _posture_terms(r)
        add("holding cos²(q2)", const(c2**2), NONNEG)
        add("holding cos(q2)·sin(q2+q3)", const(c2 * s23), FREE)
        add("holding sin²(q2+q3)", const(s23**2), NONNEG)
        av1 = acc[:, 0] * vel[:, 0]
        add("acc1*vel1·cos²(q2)", av1 * const(c2**2), NONNEG)
        add("acc1*vel1·cos(q2)·sin(q2+q3)", av1 * const(c2 * s23), FREE)
        add("acc1*vel1·sin²(q2+q3)", av1 * const(s23**2), NONNEG)
    return out


def current_features(positions_deg: Array, joint: int, h: float = H_S) -> FeatureMatrix:
    """Regressors of one joint's motor current (A): ``I ≈ M·acc + f_v·vel + f_c·sign(vel) + g(q)``.

    ``joint`` is 0-based. The sign of the velocity is smoothed over 0.02 rad/s so that a standstill
    gives zero friction current. Gravity terms (sin/cos of ``q2`` and ``q2+q3``) for joints 2 and 3;
    a constant offset for every joint (sensor offset, holding current).
    """
    r, vel, acc = kinematics(positions_deg, h)
    n = joint + 1
    cols = [acc[:, joint], vel[:, joint], np.tanh(vel[:, joint] / 0.02), np.ones(len(r))]
    names = [f"acc{n}", f"vel{n}", f"sign(vel{n})", "offset"]
    bounds = [FREE, FREE, FREE, FREE]
    if r.shape[1] >= 3 and joint in (1, 2):
        q2 = r[:, 1]
        q23 = r[:, 1] + r[:, 2]
        cols += [np.sin(q23), np.cos(q23)]
        names += ["sin(q2+q3)", "cos(q2+q3)"]
        bounds += [FREE, FREE]
        if joint == 1:
            cols += [np.sin(q2), np.cos(q2)]
            names += ["sin(q2)", "cos(q2)"]
            bounds += [FREE, FREE]
    return FeatureMatrix(
        np.column_stack(cols),
        names,
        np.array([b[0] for b in bounds]),
        np.array([b[1] for b in bounds]),
    )
