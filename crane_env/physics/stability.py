"""The paper's stability criterion (section 2): criterion of ground deflection under the supports.

* completely stable: all four xi0..xi3 > 0;
* conditionally stable: exactly one xi_i <= 0 (one support has lost contact);
* unstable: two or more xi_i <= 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STABLE = 0
CONDITIONALLY_STABLE = 1
UNSTABLE = 2
STABILITY_NAMES = ("stable", "conditionally_stable", "unstable")


def centre_of_pressure(points, forces) -> np.ndarray:
    """(..., 2) the centre of pressure ``sum F_i r_i / sum F_i`` [m] of support forces ``forces``
    (..., 4) [N] at the support points ``points`` (4, 2) [m] (x, y); NaN where the forces add up to no
    load (the crane off the ground)."""
    F = np.asarray(forces, dtype=float)
    total = F.sum(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = (F[..., :, None] * np.asarray(points, dtype=float)).sum(axis=-2) / total[..., None]
    return np.where((total > 0.0)[..., None], c, np.nan)


def stability_class(xi) -> np.ndarray | int:
    """Class (0, 1, 2) for ground deflections xi of shape (..., 4) [m]."""
    xi = np.asarray(xi, dtype=float)
    lifted = np.sum(xi <= 0.0, axis=-1)
    cls = np.minimum(lifted, 2)
    return int(cls) if cls.ndim == 0 else cls.astype(np.int8)


@dataclass(frozen=True)
class StabilitySummary:
    """Worst class over a run, when it was first reached, each support's minimum xi, force extremes."""

    worst: str
    worst_class: int
    first_time: float | None  # [s] when the worst class was first reached (None if always stable)
    min_xi: tuple[float, float, float, float]  # [m]
    min_force: tuple[float, float, float, float]  # [N]
    max_force: tuple[float, float, float, float]  # [N]
    time_conditionally_stable: float  # [s] spent in class >= 1

    def as_dict(self) -> dict:
        return {
            "worst_stability": self.worst,
            "first_time_s": self.first_time,
            "min_xi": list(self.min_xi),
            "min_force": list(self.min_force),
            "max_force": list(self.max_force),
            "time_conditionally_stable_s": self.time_conditionally_stable,
        }


def summarize_stability(t, xi, forces) -> StabilitySummary:
    t = np.asarray(t, dtype=float)
    cls = stability_class(xi)
    worst = int(cls.max())
    first = float(t[int(np.argmax(cls == worst))]) if worst > 0 else None
    dt = np.diff(t, prepend=t[0])
    return StabilitySummary(
        worst=STABILITY_NAMES[worst],
        worst_class=worst,
        first_time=first,
        min_xi=tuple(float(v) for v in np.min(xi, axis=0)),
        min_force=tuple(float(v) for v in np.min(forces, axis=0)),
        max_force=tuple(float(v) for v in np.max(forces, axis=0)),
        time_conditionally_stable=float(np.sum(dt[cls >= 1])),
    )
