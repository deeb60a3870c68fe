import math

import numpy as np

from crane_env.physics import CraneModel


def test_static_forces_carry_the_weight():
    m = CraneModel()
    u = np.array([0.0, math.radians(45), 12.342, 3.0, 0.0, 0.0])
    q = m.static_equilibrium(u)
    F = m.support_forces(q, np.zeros(5))
    assert np.isclose(F.sum(), m.params.total_mass * m.params.gravity, rtol=1e-9)
