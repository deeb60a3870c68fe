"""The linear analysis of benchmarks/integrator_study.py against textbook facts (no kernel compiled:
only numpy on the schemes' amplification matrices, and the manoeuvre's bookkeeping)."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "integrator_study.py"
_spec = importlib.util.spec_from_file_location("integrator_study", _PATH)
S = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("integrator_study", S)  # its dataclass looks its module up there
_spec.loader.exec_module(S)


@pytest.mark.parametrize("scheme, limit", [(S.RK4, 2.0 * math.sqrt(2.0)), (S.SSPRK3, math.sqrt(3.0)),
                                           (S.VV, 2.0), (S.VV_CARRY, 2.0)])
def test_undamped_stability_limits_are_the_textbook_ones(scheme, limit):
    # RK4: 2 sqrt 2 on the imaginary axis; any 3-stage RK3: sqrt 3; Stormer-Verlet: omega h < 2
    assert S.stability_limit(scheme, 0.0) == pytest.approx(limit, abs=1.5e-3)


@pytest.mark.parametrize("scheme, order", [(S.RK4, 4), (S.SSPRK3, 3), (S.VV, 2)])
def test_measured_orders(scheme, order):
    assert S.observed_order(scheme) == pytest.approx(order, abs=0.1)


def test_explicit_damping_lowers_verlet_limit_and_raises_rk4s():
    assert S.stability_limit(S.VV, 0.3) < S.stability_limit(S.VV, 0.1) < 2.0
    assert S.stability_limit(S.RK4, 0.1) > 2.0 * math.sqrt(2.0)


def test_period_map_of_n_steps_is_the_nth_power_of_one():
    Aq = np.array([[-4.0, 1.0], [1.0, -9.0]])
    Av = np.array([[-0.2, 0.0], [0.05, -0.3]])
    for code in (S.RK4, S.SSPRK3, S.VV_CARRY):
        one = S.period_map(code, 1, 0.01, Aq, Av)
        np.testing.assert_allclose(S.period_map(code, 5, 0.01, Aq, Av), np.linalg.matrix_power(one, 5), rtol=1e-12)
    # vv starts every period from a fresh q'' = Aq q + Av q': the same as vv_carry started so
    E = np.vstack([np.eye(4), np.hstack([Aq, Av])])
    np.testing.assert_allclose(S.period_map(S.VV, 5, 0.01, Aq, Av), (S.period_map(S.VV_CARRY, 5, 0.01, Aq, Av) @ E)[:4],
                               rtol=1e-12)


def test_manoeuvre_stays_in_the_actuator_limits_and_stops():
    from crane_env.envs.config import ActuatorLimits

    lim = ActuatorLimits()
    udd = S.manoeuvre_commands()
    U0, V0 = S.manoeuvre_start(udd, np.zeros(6))
    for col, k in ((0, 0), (1, 1), (3, 3)):
        assert np.max(np.abs(udd[:, col])) == pytest.approx(lim.accels[k])
        assert np.max(np.abs(V0[:, col])) <= lim.rates[k] + 1e-12
    np.testing.assert_allclose(V0[-1], 0.0, atol=1e-12)
    assert U0[40, 1] == pytest.approx(S.LUFF_ANGLE)  # the luff: 2 s up, 2 s braking
