"""The thesis's energy analysis of two logged runs on the same robot (BRIEF.md §4).

Motor power is ``P = R·I² + K·ω·I``; R and K are unknown, so savings are ratios per joint:

- heat: ``S_Wd = 100·(1 − ∫I_opt² dt / ∫I_org² dt)``
- mechanical: ``S_Em = 100·(1 − ∫I_opt·ω_opt dt / ∫I_org·ω_org dt)``

with ``I = (logged percent / 100)·I_max`` and ``ω`` the central difference of the logged angles in
rad/s. The true saving lies between the two. A joint whose original integral is zero (it does
not move, or its current is not logged) has no saving (``None``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from cellplan.energy.features import kinematics
from cellplan.errors import CellError
from cellplan.trajectory import H_S, Array, Trajectory


@dataclass(frozen=True)
class JointEnergy:
    """``∫I² dt`` (A²·s) and ``∫I·ω dt`` (A·rad) of one joint over one run."""

    heat_a2s: float
    mechanical_a_rad: float


@dataclass(frozen=True)
class JointSaving:
    joint: int
    original: JointEnergy
    optimised: JointEnergy
    heat_saving_pct: float | None
    mechanical_saving_pct: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _saving(original: float, optimised: float) -> float | None:
    if abs(original) <= 1e-12:
        return None
    return 100.0 * (1.0 - optimised / original)


def joint_energies(
    traj: Trajectory, max_current_a: list[float], h: float = H_S
) -> list[JointEnergy]:
    """Per-joint current integrals of a logged run; ``CellError`` if it has no currents."""
    if traj.currents_pct is None:
        raise CellError("the run has no motor currents (a logger file is needed)",
                        file=traj.source or None)
    if len(max_current_a) < traj.n_joints:
        raise CellError(f"the robot model has {len(max_current_a)} joints, the log "
                        f"{traj.n_joints}", file=traj.source or None)
    current = traj.currents_pct / 100.0 * np.asarray(max_current_a[: traj.n_joints])
    _, vel, _ = kinematics(traj.positions_deg, h)
    heat = (current**2).sum(axis=0) * h
    mech = (current * vel).sum(axis=0) * h
    return [JointEnergy(float(a), float(b)) for a, b in zip(heat, mech, strict=True)]


def savings(
    original: Trajectory, optimised: Trajectory, max_current_a: list[float], h: float = H_S
) -> list[JointSaving]:
    """Heat and mechanical savings per joint of ``optimised`` against ``original``."""
    if original.n_joints != optimised.n_joints:
        raise CellError(f"the runs have {original.n_joints} and {optimised.n_joints} joints",
                        file=optimised.source or None)
    org = joint_energies(original, max_current_a, h)
    opt = joint_energies(optimised, max_current_a, h)
    return [
        JointSaving(j + 1, o, p, _saving(o.heat_a2s, p.heat_a2s),
                    _saving(o.mechanical_a_rad, p.mechanical_a_rad))
        for j, (o, p) in enumerate(zip(org, opt, strict=True))
    ]


def combined_heat_saving(rows: list[JointSaving], joints: list[int]) -> float | None:
    """Heat saving of several joints together (equal winding resistance assumed)."""
    sel = [r for r in rows if r.joint in joints]
    return _saving(sum(r.original.heat_a2s for r in sel), sum(r.optimised.heat_a2s for r in sel))


def currents_a(traj: Trajectory, max_current_a: list[float]) -> Array:
    """Logged currents in amperes, ``(n, joints)``."""
    if traj.currents_pct is None:
        raise CellError("the run has no motor currents", file=traj.source or None)
    return np.asarray(traj.currents_pct / 100.0 * np.asarray(max_current_a[: traj.n_joints]))
