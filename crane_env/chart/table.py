"""The rated load chart in a manufacturer's form: rated load in tonnes per load radius (rows) and boom
length (columns), one table per working sector (over the rear, over the side, over the front,
360 deg), as a crane's load chart prints it.

Each entry is the rated load of the pose that reaches that radius with that boom length (the boom
angle from :func:`crane_env.physics.kinematics.boom_angle_for_radius`; the radius is the horizontal
distance of the boom tip, and so of a hanging load, from the slewing axis):
``rated_load = min(85 % of the tipping load, CraneParams.rated_capacity)``
(:func:`crane_env.physics.rating.rated_load`, the tipping load of the sector from
:func:`crane_env.physics.rating.rate_poses`), rounded **down** to 0.1 t, as charts are. A radius
that a boom length cannot reach within the crane's boom angles is left empty. Definitions:
``docs/rating.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crane_env.physics.kinematics import boom_angle_for_radius, radius
from crane_env.physics.model import CraneModel
from crane_env.physics.params import CraneParams
from crane_env.physics.rating import SECTORS, rate_poses, rated_load

#: radius rows: every RADIUS_FINE m up to RADIUS_SPLIT m (where the chart is capped and changes
#: fast), every RADIUS_STEP m beyond
RADIUS_FINE, RADIUS_SPLIT, RADIUS_STEP = 0.5, 6.0, 1.0
#: the chart's resolution [t]: entries are rounded down to it
RESOLUTION_T = 0.1


def boom_lengths(params: CraneParams, n: int) -> np.ndarray:
    """``n`` boom lengths [m] from the retracted to the fully extended boom, to the cm."""
    return np.round(np.linspace(params.boom_base_length, params.boom_length_max, n), 2)


def radius_rows(params: CraneParams, eta1: np.ndarray) -> np.ndarray:
    """The radius rows [m]: :data:`RADIUS_FINE` steps to :data:`RADIUS_SPLIT`, then :data:`RADIUS_STEP`,
    over the radii some boom length in ``eta1`` reaches."""
    P = CraneModel(params).P
    reach = [radius(np.array([0.0, a, e, 1.0, 0.0, 0.0]), P) for a in (params.boom_angle_max, params.boom_angle_min)
             for e in (float(np.min(eta1)), float(np.max(eta1)))]
    lo, hi = min(reach), max(reach)
    start = math.ceil(max(lo, RADIUS_FINE) / RADIUS_FINE) * RADIUS_FINE
    fine = np.arange(start, RADIUS_SPLIT, RADIUS_FINE)
    coarse = np.arange(max(RADIUS_SPLIT, math.ceil(start)), math.floor(hi + 1e-9) + 1e-9, RADIUS_STEP)
    return np.round(np.concatenate([fine, coarse]), 6)


@dataclass(frozen=True)
class RatedTable:
    """The chart of one crane: ``radius`` (n_r,) [m] rows, ``eta1`` (n_e,) [m] columns; ``theta2``
    (n_r, n_e) [rad] the boom angle of each entry (nan: out of reach); ``tipping``, ``rated_kg`` and
    ``rated_t`` (4, n_r, n_e) per sector (``SECTORS`` order): the tipping load [kg], the rated load
    [kg] and the chart's entry [t] (rated load rounded down to 0.1 t); nan out of reach."""

    params: CraneParams
    radius: np.ndarray
    eta1: np.ndarray
    theta2: np.ndarray
    tipping: np.ndarray
    rated_kg: np.ndarray
    rated_t: np.ndarray

    def rows(self) -> list[dict]:
        """One dict per (sector, radius): ``sector``, ``radius_m`` and one entry [t] per boom length
        (the key is the length in m; None out of reach)."""
        out = []
        for k, sector in enumerate(SECTORS):
            for i, r in enumerate(self.radius):
                row = {"sector": sector, "radius_m": float(r)}
                for j, e in enumerate(self.eta1):
                    v = self.rated_t[k, i, j]
                    row[f"{e:g}"] = None if not np.isfinite(v) else float(v)
                out.append(row)
        return out


def tonnes_down(kg) -> np.ndarray:
    """Loads [kg] in tonnes rounded down to :data:`RESOLUTION_T`."""
    steps = 1000.0 * RESOLUTION_T
    return np.floor(np.asarray(kg, float) / steps) * RESOLUTION_T


def rated_table(params: CraneParams, eta1=None, radii=None, n_eta1: int = 7) -> RatedTable:
    """The manufacturer's chart of ``params`` over the boom lengths ``eta1`` [m] (default
    :func:`boom_lengths` of ``n_eta1``) and the radii ``radii`` [m] (default :func:`radius_rows`);
    the tipping loads of every reachable entry are searched together (:func:`rate_poses`)."""
    eta1 = boom_lengths(params, n_eta1) if eta1 is None else np.asarray(eta1, float)
    radii = radius_rows(params, eta1) if radii is None else np.asarray(radii, float)
    P = CraneModel(params).P
    R, E = np.meshgrid(radii, eta1, indexing="ij")
    th2 = boom_angle_for_radius(P, R, E)
    reached = np.array([radius(np.array([0.0, a, e, 1.0, 0.0, 0.0]), P) for a, e in zip(th2.ravel(), E.ravel(),
                                                                                        strict=True)])
    ok = ((np.abs(reached.reshape(R.shape) - R) < 1e-9) & (th2 >= params.boom_angle_min - 1e-12)
          & (th2 <= params.boom_angle_max + 1e-12))
    theta2 = np.where(ok, th2, np.nan)
    tipping = np.full((len(SECTORS),) + R.shape, np.nan)
    if ok.any():
        _, tip = rate_poses(params, th2[ok], E[ok], first_lift=False)
        tipping[:, ok] = tip
    rated = np.where(np.isfinite(tipping), rated_load(np.nan_to_num(tipping), params), np.nan)
    return RatedTable(params, radii, eta1, theta2, tipping, rated, tonnes_down(rated))
