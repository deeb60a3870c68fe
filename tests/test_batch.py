"""The batch in blocks of cranes (crane_env.physics.batch, core.step_many_blocks; issue 12) gives the
crane-by-crane kernel's results bit for bit: cranes of different substep counts and parameters, supports
lifted, periods that fail, cranes not stepped."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs import core as C
from crane_env.envs.info import B_DIVERGED
from crane_env.envs.setup import BLOCK_MIN_CRANES
from crane_env.physics import batch as BT
from crane_env.physics.integrators import D_LIFTED


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.uint8)


def _same(a, b) -> bool:
    """Equal to the last bit (object arrays, e.g. the info's stability names: equal items)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    if a.dtype == object:
        return all(x == y for x, y in zip(a.ravel(), b.ravel(), strict=True))
    return np.array_equal(_bits(a), _bits(b))


def test_blocks_equal_the_crane_by_crane_kernel_bit_for_bit():
    n = BLOCK_MIN_CRANES
    env = gym.make_vec("TruckCrane/Slew-v0", num_envs=n, vectorization_mode="vector_entry_point")
    ve = env.unwrapped
    env.reset(seed=5)
    S, OBS = ve.engine.S, ve.engine.OBS
    # two cranes with a support lifted at the start, two tipping beyond the model's range (their
    # periods fail: mass matrix or divergence), the rest as drawn
    S[:2, C.S_X + 0] = -0.002
    S[2:4, C.S_X + 4] = 0.45
    S[2:4, C.S_X + 9] = 5.0
    S2, OBS2 = S.copy(), OBS.copy()
    order, starts = C.blocks_of(S, np.ones(n, np.bool_))
    n_sub = S[order, C.S_EP + C.EP_NSUB]
    assert np.unique(n_sub).size >= 3  # blocks of several substep counts
    assert np.all(np.diff(n_sub) >= 0) and np.array_equal(np.sort(order), np.arange(n))
    assert (np.diff(starts) <= BT.BLOCK).all() and starts[-1] == n
    scratch = C.make_block_scratch()
    cfg, cap, chart = ve.setup.cfg, ve.setup.cap, ve.setup.chart_array
    rng = np.random.default_rng(0)
    lifted = failed = 0
    for _ in range(12):
        A = rng.uniform(-1.0, 1.0, (n, 4))
        active = rng.uniform(size=n) < 0.9
        r1 = C.step_many_blocks(S, A, cfg, cap, chart, OBS, active, scratch)
        r2 = C.step_many_serial(S2, A, cfg, cap, chart, OBS2, active)
        for x, y in zip(r1[:3], r2[:3], strict=True):
            assert _same(x, y)
        assert r1[3] == r2[3]
        assert _same(S[:, : C.S_SIZE], S2[:, : C.S_SIZE]) and _same(OBS, OBS2)
        lifted += int((S[:, C.S_DIAG + D_LIFTED] >= 1.0).sum())
        failed += int(r1[1][B_DIVERGED].sum())
    assert lifted > 0 and failed >= 2  # the cases above were exercised


def test_batched_env_in_blocks_steps_as_crane_by_crane():
    n = BLOCK_MIN_CRANES
    envs = [gym.make_vec("TruckCrane/Slew-v0", num_envs=n, vectorization_mode="vector_entry_point") for _ in "ab"]
    assert envs[0].unwrapped.engine.kernel == "blocks"
    envs[1].unwrapped.engine.kernel = "parallel"  # the crane-by-crane kernel
    outs = [env.reset(seed=11) for env in envs]
    assert _same(outs[0][0], outs[1][0])
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(60):  # through ends of episodes and their next-step resets
        a = rng.uniform(-1.0, 1.0, (n, 4)).astype(np.float32)
        (o1, r1, t1, u1, i1), (o2, r2, t2, u2, i2) = (env.step(a) for env in envs)
        ended += int((t1 | u1).sum())
        assert _same(o1, o2) and _same(r1, r2) and _same(t1, t2) and _same(u1, u2)
        assert i1.keys() == i2.keys()
        for key in i1:
            assert _same(np.asarray(i1[key]), np.asarray(i2[key])), key
    assert ended > 0
    # a pickled copy (a new process would compile the block kernel at unpickling) steps the same
    clone = pickle.loads(pickle.dumps(envs[0].unwrapped))
    assert clone.engine.kernel == "blocks"
    for _ in range(3):
        a = rng.uniform(-1.0, 1.0, (n, 4)).astype(np.float32)
        (o1, r1, *_), (o2, r2, *_) = envs[0].step(a), clone.step(a)
        assert _same(o1, o2) and _same(r1, r2)


def test_lanes_beyond_the_small_angles_series_step_as_the_scalar_path():
    # a bearing tilted beyond SMALL_ANGLE (where cos_sin takes libm's cosine and sine, and the block
    # evaluates the stage again crane by crane) in some lanes, not in the others, in one block; none
    # of the periods fails, so the block's own results are what is compared
    from crane_env.physics.equations import P_CP, SMALL_ANGLE
    from crane_env.physics.integrators import DIAG_SIZE, make_work, step_period

    env = gym.make_vec("TruckCrane/Slew-v0", num_envs=BT.BLOCK, vectorization_mode="vector_entry_point")
    ve = env.unwrapped
    env.reset(seed=2)
    S = ve.engine.S
    n_sub = int(S[:, C.S_EP + C.EP_NSUB].max())
    h = 0.1 / n_sub
    tilt = np.array([0.0, 0.08, 0.0, -0.07, 0.0, 0.0, 0.1, 0.0])
    rng = np.random.default_rng(3)
    bw = BT.make_block_work(1)[0]
    rows = {name: BT.block_rows(bw, getattr(BT, name), n) for name, n in
            (("B_X", 10), ("B_U0", 6), ("B_UD0", 6), ("B_UDD", 6), ("B_P", P_CP), ("B_DIAG", DIAG_SIZE))}
    X0 = S[:, C.S_X : C.S_X + 10].T.copy()
    X0[4] = np.where(tilt != 0.0, tilt, X0[4])  # beyond SMALL_ANGLE in three lanes
    UD0 = rng.uniform(-0.05, 0.05, (6, BT.BLOCK))
    UDD = rng.uniform(-0.1, 0.1, (6, BT.BLOCK))
    rows["B_X"][:] = X0
    rows["B_U0"][:] = S[:, C.S_U : C.S_U + 6].T
    rows["B_UD0"][:] = UD0
    rows["B_UDD"][:] = UDD
    rows["B_P"][:] = S[:, C.S_P : C.S_P + P_CP].T
    assert BT.step_period_block(bw, BT.BLOCK, n_sub, h) == 0
    assert (np.abs(X0[4]) > SMALL_ANGLE).sum() == 3
    work, diag = make_work(), np.zeros(DIAG_SIZE)
    for c in range(BT.BLOCK):
        x = X0[:, c].copy()
        status, _ = step_period(x, S[c, C.S_U : C.S_U + 6].copy(), UD0[:, c].copy(), UDD[:, c].copy(),
                                S[c, C.S_P : C.S_DIAG].copy(), h, n_sub, work, diag)
        assert status == 0
        assert _same(rows["B_X"][:, c], x), c
        assert _same(rows["B_DIAG"][:, c], diag), c


def test_a_failing_lane_ends_as_the_scalar_path_leaves_the_crane():
    """In a block where one crane tips beyond the model's range and another's mass matrix is no
    longer positive definite, every crane ends with the state, status, failing substep and partial
    diagnostics that step_period gives it alone (the support forces of a failed period are not
    written: B_FAIL says so)."""
    from crane_env.physics.equations import P_CP, P_MQ
    from crane_env.physics.integrators import D_FORCE, DIAG_SIZE, DIVERGED, NOT_SPD, OK, make_work, step_period

    bw, n_sub, h = _lanes_block()
    X0 = BT.block_rows(bw, BT.B_X, 10).copy()
    X0[0, 2] = 0.49  # far beyond its support's travel within a substep: diverges
    X0[5, 2] = 50.0
    BT.block_rows(bw, BT.B_X, 10)[:] = X0
    PB = BT.block_rows(bw, BT.B_P, P_CP)
    PB[P_MQ, 6] = -1e7  # a negative load mass: the mass matrix is not positive definite
    U0, UD0, UDD = (BT.block_rows(bw, r, 6).copy() for r in (BT.B_U0, BT.B_UD0, BT.B_UDD))
    P_full = np.zeros((BT.BLOCK, 314))
    P_full[:, :P_CP] = PB.T
    statuses = []
    n_fail = BT.step_period_block(bw, BT.BLOCK, n_sub, h)
    fail = BT.block_rows(bw, BT.B_FAIL, 1)[0]
    for c in range(BT.BLOCK):
        x, diag = X0[:, c].copy(), np.full(DIAG_SIZE, 7.0)
        status, k = step_period(x, U0[:, c].copy(), UD0[:, c].copy(), UDD[:, c].copy(), P_full[c], h, n_sub,
                                make_work(), diag)
        statuses.append(status)
        assert fail[c] == status, c
        assert _same(BT.block_rows(bw, BT.B_X, 10)[:, c], x), c
        got = BT.block_rows(bw, BT.B_DIAG, DIAG_SIZE)[:, c]
        keep = np.ones(DIAG_SIZE, bool) if status == OK else np.r_[np.arange(DIAG_SIZE) < D_FORCE] | (
            np.arange(DIAG_SIZE) >= D_FORCE + 4)
        assert _same(got[keep], diag[keep]), c
        if status != OK:
            assert np.all(diag[D_FORCE : D_FORCE + 4] == 7.0) and k >= 0
    assert DIVERGED in statuses and NOT_SPD in statuses and n_fail == sum(s != OK for s in statuses) >= 2


def _lanes_block() -> tuple[np.ndarray, int, float]:
    """A block work array of eight cranes as drawn, four with the bearing tilted beyond the small
    angles' series (the lanes whose stages are evaluated again one by one), and its substep
    count and length."""
    from crane_env.physics.equations import P_CP

    env = gym.make_vec("TruckCrane/Slew-v0", num_envs=BT.BLOCK, vectorization_mode="vector_entry_point")
    env.reset(seed=7)
    S = env.unwrapped.engine.S
    n_sub = int(S[:, C.S_EP + C.EP_NSUB].max())
    rng = np.random.default_rng(4)
    bw = BT.make_block_work(1)[0]
    X0 = S[:, C.S_X : C.S_X + 10].T.copy()
    X0[4] = np.where([0, 1, 0, 1, 0, 0, 1, 0], [0.0, 0.08, 0.0, -0.07, 0.0, 0.0, 0.1, 0.0], X0[4])
    X0[4, 5], X0[9, 5] = 0.45, 5.0
    BT.block_rows(bw, BT.B_X, 10)[:] = X0
    BT.block_rows(bw, BT.B_U0, 6)[:] = S[:, C.S_U : C.S_U + 6].T
    BT.block_rows(bw, BT.B_UD0, 6)[:] = rng.uniform(-0.05, 0.05, (6, BT.BLOCK))
    BT.block_rows(bw, BT.B_UDD, 6)[:] = rng.uniform(-0.1, 0.1, (6, BT.BLOCK))
    BT.block_rows(bw, BT.B_P, P_CP)[:] = S[:, C.S_P : C.S_P + P_CP].T
    env.close()
    return bw, n_sub, 0.1 / n_sub


FALLBACK_BLOCK = r'''
import sys

import numpy as np

from crane_env.physics import _numba_compat, batch as BT

assert _numba_compat.VIEW_IMPL == "public" and not _numba_compat.UNROLL_OPTION
data = np.load(sys.argv[1])
outs = {}
for nb in (BT.BLOCK, 5):
    bw = data["bw"].copy()
    fails = BT.step_period_block(bw, nb, int(data["n_sub"]), float(data["h"]))
    outs[f"bw{nb}"], outs[f"fails{nb}"] = bw, np.array(fails)
np.savez(sys.argv[2], **outs)
'''


def _fallback_cache(request, tmp_path):
    """A numba cache for the fallback's kernels kept between runs (pytest's cache folder), named by
    a hash of every compiled module of crane_env so that an edit of one starts a new cache (numba's
    own check sees the kernel's file only); tmp_path without pytest's cache."""
    import hashlib
    from pathlib import Path

    cache = getattr(request.config, "cache", None)
    if cache is None:
        return tmp_path / "numba"
    digest = hashlib.sha256()
    package = Path(BT.__file__).resolve().parents[1]
    for p in sorted(package.rglob("*.py")):
        text = p.read_bytes()
        if b"@njit" in text:
            digest.update(p.relative_to(package).as_posix().encode() + text)
    return cache.mkdir(f"numba-public-{digest.hexdigest()[:16]}")


def test_the_public_api_fallback_gives_the_intrinsics_results_bit_for_bit(request, tmp_path):
    """step_period_block compiled with the public-API view and without LLVM's unrolling option
    (CRANE_ENV_NUMBA_COMPAT=public, in a process with a numba cache of its own: compiling it takes
    a minute of CPU the first time) against the intrinsic here: the whole block work array after a
    period, to the last bit, for a full block and for a block of five (copies of the first crane
    in the other lanes)."""
    import os
    import subprocess
    import sys

    from crane_env.physics import _numba_compat

    if _numba_compat.VIEW_IMPL != "intrinsic":
        pytest.skip("numba's internals are not used on this numba: the kernel runs the fallback already")
    bw, n_sub, h = _lanes_block()
    np.savez(tmp_path / "in.npz", bw=bw, n_sub=n_sub, h=h)
    env = {**os.environ, "CRANE_ENV_NUMBA_COMPAT": "public", "NUMBA_CACHE_DIR": str(_fallback_cache(request, tmp_path))}
    proc = subprocess.run([sys.executable, "-c", FALLBACK_BLOCK, str(tmp_path / "in.npz"), str(tmp_path / "out.npz")],
                          env=env, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    public = np.load(tmp_path / "out.npz")
    for nb in (BT.BLOCK, 5):
        here = bw.copy()
        fails = BT.step_period_block(here, nb, n_sub, h)
        assert fails == int(public[f"fails{nb}"])
        assert _same(here, public[f"bw{nb}"]), nb


SELECT = r'''
import numba.np.arrayobj

del numba.np.arrayobj.populate_array  # a numba without one of the internals the intrinsic is built from
from crane_env.physics import _numba_compat

print(_numba_compat.VIEW_IMPL, _numba_compat.UNROLL_OPTION)
'''


def test_a_numba_without_the_internals_gets_the_public_view():
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "CRANE_ENV_NUMBA_COMPAT"}
    proc = subprocess.run([sys.executable, "-c", SELECT], env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split() == ["public", "True"]  # the view falls back; LLVM's option is still there


def test_bad_fallback_settings_are_refused_in_one_line(monkeypatch):
    from crane_env.physics import _numba_compat

    monkeypatch.setenv("CRANE_ENV_NUMBA_COMPAT", "fast")
    with pytest.raises(_numba_compat.NumbaCompatError, match="CRANE_ENV_NUMBA_COMPAT='fast'; allowed: unset, 'public'"):
        _numba_compat._select()
    monkeypatch.setenv("CRANE_ENV_NUMBA_COMPAT", "public")
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    with pytest.raises(_numba_compat.NumbaCompatError, match="needs a numba cache of its own: set NUMBA_CACHE_DIR"):
        _numba_compat._select()
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/nonexistent")
    assert _numba_compat._select()[:2] == ("public", False)
    monkeypatch.setenv("CRANE_ENV_NUMBA_COMPAT", "no-unroll-option")
    assert _numba_compat._select()[:2] == (_numba_compat.VIEW_IMPL, False)
