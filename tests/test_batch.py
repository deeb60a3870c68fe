"""The batch in blocks of cranes (crane_env.physics.batch, core.step_many_blocks; issue 12) gives the
crane-by-crane kernel's results bit for bit: cranes of different substep counts and parameters, supports
lifted, periods that fail (integrated again crane by crane), cranes not stepped."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np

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
    work, diag = make_work(n_sub), np.zeros(DIAG_SIZE)
    for c in range(BT.BLOCK):
        x = X0[:, c].copy()
        status, _ = step_period(x, S[c, C.S_U : C.S_U + 6].copy(), UD0[:, c].copy(), UDD[:, c].copy(),
                                S[c, C.S_P : C.S_DIAG].copy(), h, n_sub, work, diag)
        assert status == 0
        assert _same(rows["B_X"][:, c], x), c
        assert _same(rows["B_DIAG"][:, c], diag), c
