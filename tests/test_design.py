"""Design guarantees: records declared once, package boundaries, substep counts bounded by design (a
stiff crane gets as many substeps as it needs and nothing writes past a buffer)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from crane_env.envs import INFO, LMI_LAYOUT, OBSERVATION_LAYOUT, TruckCraneEnv, TruckCraneVectorEnv
from crane_env.envs import core as C
from crane_env.envs import info as I
from crane_env.envs.config import CONTROL_PERIOD
from crane_env.envs.observation import OBS_SIZE, observation_table
from crane_env.physics import CraneModel, CraneParams, OperatingProfile, capacity, equations, integrators
from crane_env.physics.layout import Layout
from crane_env.physics.substeps import substeps_per_period

LAYOUTS = [equations.P_LAYOUT, integrators.lane_layout(5, equations.P_CP, 1), integrators.lane_layout(7, 315, 8),
           integrators.DIAG_LAYOUT,
           capacity.CAP_LAYOUT, C.CFG_LAYOUT, C.EP_LAYOUT, C.OUT_LAYOUT, C.ROW_LAYOUT, C.EX_LAYOUT, I.F_LAYOUT,
           I.B_LAYOUT, I.K_LAYOUT]


@pytest.mark.parametrize("layout", LAYOUTS, ids=lambda lay: lay.name)
def test_layouts_tile_their_record_and_name_every_field(layout):
    offset = 0
    for f in layout.fields:
        assert f.offset == offset and f.length >= 1
        offset += f.length
    assert offset == layout.size
    assert len({f.name for f in layout.fields}) == len(layout.fields)


def test_layout_refuses_a_field_without_one_name():
    lay = Layout("t")
    ns = {"T_A": lay.field(2), "T_B": lay.field()}
    ns["T_C"] = ns["T_B"]  # a second name for the same field
    with pytest.raises(RuntimeError, match="one expected"):
        lay.seal(ns, "T_")
    lay = Layout("u")
    ns = {"U_A": lay.field(2)}
    lay.field()  # never named
    with pytest.raises(RuntimeError, match="one expected"):
        lay.seal(ns, "U_")


def test_observation_table_is_the_one_table():
    start = 0
    for e in OBSERVATION_LAYOUT + LMI_LAYOUT:
        assert e.start == start
        start += e.length
    assert OBSERVATION_LAYOUT[-1].start + OBSERVATION_LAYOUT[-1].length == OBS_SIZE == 42
    for env_id, entries in (("TruckCrane/Slew-v0", OBSERVATION_LAYOUT),
                            ("TruckCrane/SlewSafe-v0", OBSERVATION_LAYOUT + LMI_LAYOUT)):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=0)
        assert list(env.unwrapped.decode_observation(obs)) == [e.name for e in entries]
        space = env.observation_space
        for e in entries:  # the space's bounds are the declared ones
            assert np.all(space.low[e.start : e.start + e.length] == e.low)
            assert np.all(space.high[e.start : e.start + e.length] == e.high)
    doc = TruckCraneEnv.__doc__
    assert "<observation table>" not in doc and "<info table>" not in doc and "<tasks>" not in doc
    for row in observation_table().splitlines():
        assert row in doc
    for e in INFO:
        assert f"``{e.name}``" in doc


def test_the_info_is_the_one_declaration_single_and_batched():
    env = TruckCraneEnv(task="slew_safe")
    _, info = env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(4))
    assert [k for k in info] == [e.name for e in INFO]
    vec = TruckCraneVectorEnv(num_envs=2, task="slew_safe")
    vec.reset(seed=0)
    *_, vinfo = vec.step(np.zeros((2, 4)))
    assert [k for k in vinfo if not k.startswith("_")] == [e.name for e in INFO]
    assert all(vinfo["_" + e.name].all() for e in INFO)


def test_docstring_substep_fact_is_the_code():
    model = CraneModel(CraneParams())
    n = substeps_per_period(model.omega_max, CONTROL_PERIOD)
    assert f"{n} substeps" in TruckCraneEnv.__doc__
    doc = " ".join(TruckCraneEnv.__doc__.split())
    assert f"{n} substeps of {CONTROL_PERIOD / n * 1000:g} ms per control period" in doc
    assert f"every {CONTROL_PERIOD:g} s" in doc
    env = TruckCraneEnv()
    env.reset(seed=0)
    assert env.config.dt == CONTROL_PERIOD
    assert TruckCraneVectorEnv(num_envs=1, max_episode_steps=7).config.time_limit == pytest.approx(0.7)


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)


def test_physics_imports_without_gymnasium_torch_sb3():
    r = _run("import sys\n"
             "for m in ('gymnasium', 'torch', 'stable_baselines3'):\n    sys.modules[m] = None\n"
             "import crane_env.physics\nfrom crane_env.physics import CraneModel\n"
             "assert 'crane_env.envs' not in sys.modules, 'the physics imported the environments'\n")
    assert r.returncode == 0, r.stderr


def test_the_library_imports_nothing_of_the_application():
    r = _run("import sys\n"
             "import crane_env.chart, crane_env.envs, crane_env.control, crane_env.paper\n"
             "from crane_env.envs import manoeuvre_env, sb3  # noqa: F401\n"
             "bad = sorted(m for m in sys.modules if m == 'agents' or m.startswith('agents.'))\n"
             "assert not bad, bad\n")
    assert r.returncode == 0, r.stderr


def test_envs_import_without_torch_sb3():
    r = _run("import sys\n"
             "for m in ('torch', 'stable_baselines3'):\n    sys.modules[m] = None\n"
             "import gymnasium as gym\nimport crane_env\n"
             "from crane_env.envs import TruckCraneEnv, TruckCraneVectorEnv  # noqa: F401\n"
             "assert 'TruckCrane/Slew-v0' in gym.registry\n")
    assert r.returncode == 0, r.stderr


def test_import_makes_idle_openmp_threads_sleep_unless_the_caller_chose():
    """Spinning OpenMP workers collapsed small batches under CPU contention (issue 9): importing
    crane_env sets OMP_WAIT_POLICY=PASSIVE before numba starts its threads, and keeps a caller's value."""
    code = "import os, crane_env\nprint(os.environ['OMP_WAIT_POLICY'])\n"
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0 and r.stdout.strip() == "PASSIVE", r.stderr
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                       env={**env, "OMP_WAIT_POLICY": "ACTIVE"})
    assert r.returncode == 0 and r.stdout.strip() == "ACTIVE", r.stderr


# --- issue 9 item 1: substep counts bounded by design ---------------------------------------------------
#: the largest stiffnesses CraneParams allows (outriggers) and the reset options that set the rest
STIFFEST = dict(chassis_torsional_stiffness=1e12, outrigger_stiffness=1e10, ground_stiffness=1e10,
                bearing_rigidity=1e11)
STIFF_OPTIONS = {"bearing_rigidity": 1e11, "ground_stiffness": 1e10}


def test_stiffest_crane_simulates():
    model = CraneModel(CraneParams(**STIFFEST))
    assert model.substeps_per_period > 64
    res = model.simulate(OperatingProfile(), t_end=0.5)
    assert np.all(np.isfinite(res.state))
    assert res.summary().worst == "stable"
    # at rest under a constant profile the crane stays at its static equilibrium
    np.testing.assert_allclose(res.state[-1, :5], res.state[0, :5], rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("params", [dict(chassis_torsional_stiffness=8e9), STIFFEST])
def test_stiff_crane_in_the_env_single_and_batched(params):
    p = CraneParams(**params)
    env = TruckCraneEnv(params=p)
    options = STIFF_OPTIONS if params is STIFFEST else None
    obs0, _ = env.reset(seed=0, options=options)
    assert env.substeps_per_period > 64
    venv = TruckCraneVectorEnv(num_envs=2, params=p)
    venv.reset(seed=1, options=options)
    assert venv.substeps_per_period.max() > 64
    x0 = env.state
    for _ in range(3):
        obs, reward, term, trunc, info = env.step(np.zeros(4))
        _, vreward, vterm, _, vinfo = venv.step(np.zeros((2, 4)))
        assert info["stability"] == "stable" and not info["diverged"] and not term
        assert np.all(vinfo["stability"] == "stable") and not vinfo["diverged"].any() and not vterm.any()
        assert np.isfinite(reward) and np.all(np.isfinite(vreward))
    # zero command: the crane stays at rest in its static equilibrium
    np.testing.assert_allclose(env.state[:5], x0[:5], rtol=1e-6, atol=1e-12)
    # one crane batched: the same transitions as the single env, bit for bit
    one = TruckCraneVectorEnv(num_envs=1, params=p)
    oobs, _ = one.reset(seed=0, options=options)
    np.testing.assert_array_equal(oobs[0], obs0)
    for _ in range(3):
        oobs, *_ = one.step(np.zeros((1, 4)))
    np.testing.assert_array_equal(oobs[0], obs)


def test_step_period_refuses_a_short_work_array():
    # (a strided one is refused too; passing one from Python would compile another step_period)
    model = CraneModel()
    x = np.r_[model.static_equilibrium(np.array([0.0, 0.8, 10.0, 3.0, 0.0, 0.0])), np.zeros(5)]
    u0 = np.array([0.0, 0.8, 10.0, 3.0, 0.0, 0.0])
    z = np.zeros(6)
    work = integrators.make_work()
    buf = np.full(work.size + 16, 7.0)
    diag = np.zeros(integrators.DIAG_SIZE)
    x1 = x.copy()
    status, k = integrators.step_period(x1, u0, z, z, model.P, 0.1 / 8, 8, buf[: work.size - 1], diag)
    assert status == integrators.WORK_TOO_SMALL and k == -1
    assert np.all(buf == 7.0) and np.array_equal(x1, x) and np.all(diag == 0.0)
    status, _ = integrators.step_period(x.copy(), u0, z, z, model.P, 0.1 / 8, 8, buf[: work.size], diag)
    assert status == integrators.OK and np.all(buf[work.size :] == 7.0)


def test_generated_blocks_of_docs_model_md_are_what_the_code_gives_today():
    # the parameter and natural-frequency tables in docs/model.md are written by
    # `python -m crane_env.paper --update-doc`; a stale copy is a wrong figure in the docs
    import re

    from crane_env.paper.report import frequency_table, parameter_table

    doc = (Path(__file__).parents[1] / "docs" / "model.md").read_text(encoding="utf-8")
    for name, table in (("params", parameter_table), ("frequencies", frequency_table)):
        block = re.search(rf"<!-- BEGIN GENERATED: {name} -->\n(.*?)<!-- END GENERATED: {name} -->", doc, re.S)
        assert block is not None, name
        assert block.group(1).strip() == table().strip(), f"docs/model.md block {name!r} is stale"
