"""Kinematics of the rigid crane as the load-moment indicator computes them (no deflection).

Operating values u = (theta1, theta2 [rad], eta1, eta2 [m], ...) and the parameter vector P
(:mod:`crane_env.physics.equations`); lengths in metres, heights above the support plane.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import equations as eq


@njit(cache=True, inline="always")
def radius(u, P):
    """Load radius [m]: horizontal distance of the boom tip from the slewing axis (rigid crane)."""
    return P[eq.P_AX] + u[2] * math.cos(u[1])


@njit(cache=True, inline="always")
def tip_height(u, P):
    """Height of the boom tip above the support plane [m] (rigid crane)."""
    return P[eq.P_HB] + P[eq.P_AZ] + u[2] * math.sin(u[1])


@njit(cache=True, inline="always")
def hook_height(u, P):
    """Height of the load centre above the support plane [m] (rigid crane)."""
    return tip_height(u, P) - u[3]


def boom_angle_for_radius(P, radius, eta1) -> np.ndarray:
    """theta2 [rad] that puts the boom tip at ``radius`` [m] with boom length ``eta1`` [m]."""
    c = (np.asarray(radius, float) - P[eq.P_AX]) / np.asarray(eta1, float)
    return np.arccos(np.clip(c, -1.0, 1.0))


def boom_length_for_radius(P, radius, theta2) -> np.ndarray:
    """eta1 [m] that puts the boom tip at ``radius`` [m] with boom angle ``theta2`` [rad]."""
    return (np.asarray(radius, float) - P[eq.P_AX]) / np.cos(np.asarray(theta2, float))
