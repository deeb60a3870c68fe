"""Seeded rollouts of every registered id, single and batched, against a recording.

``tests/data/golden_rollouts.npz`` holds 120 steps of scripted actions (half full-stick, half noise) of
two seeds of every step-level id, a tipping slew, and a batch of four cranes per id. Every rollout must
equal the recording to ``GOLDEN_RTOL`` (relative, with ``GOLDEN_ATOL`` beside zero; an entry recorded from
a float32 observation to one float32 ulp, the rounding of a float64 state that moved in its last bits),
its episode length, done flags and stability classes exactly.

Why a tolerance and not the last bit: the same seed gives results some 1e-11 apart on CPUs whose
libraries pick other code (numpy's float64 ``exp``/``log``/``sin``/``cos``/``arctan2`` loops differ in the
last bit between AVX-512 and AVX2, OpenBLAS's kernels sum in another order, and the episode draws and
the static start state go through both); ``GOLDEN_RTOL`` is a thousand times that, and a thousand times
smaller than any change of the physics or the rewards shows (a test below checks that 3e-7 fails).

A change that declares itself a pure refactor shows it bit for bit on one machine: record the rollouts
before and after (``python tests/test_golden_rollouts.py --record PATH`` in each checkout) and compare
(``python tests/test_golden_rollouts.py --compare BEFORE AFTER``: every array to the last bit). A
change that is *meant* to change behaviour regenerates the recording (``--regenerate``) and says why in
its commit.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs import ENV_IDS
from crane_env.physics import STABILITY_NAMES

GOLDEN = Path(__file__).parent / "data" / "golden_rollouts.npz"
#: relative tolerance of the comparison with the recording (module doc; between CPUs seen: 4e-11)
GOLDEN_RTOL = 1e-8
#: absolute tolerance beside zero (deflections, rates, reward terms of 1e-12 and less)
GOLDEN_ATOL = 1e-12
N_STEPS = 120
N_BATCH = 4
SCALAR_INFO = ("stability_class", "max_tilt", "time", "is_success", "diverged", "reward_time",
               "reward_progress", "reward_stability", "reward_success")
# a slew over the weak sector with the boom luffed down: lifts and tips within the recording
TIP_OPTIONS = {"utilisation": 0.7, "boom_angle": math.radians(60.0), "boom_length": 12.0,
               "start_angle": math.radians(135.0), "goal_angle": math.radians(145.0)}


def _actions(seed: int, n: int, batch: int | None = None) -> np.ndarray:
    """Half smooth full-stick commands (to lift supports), half uniform noise."""
    rng = np.random.default_rng(seed)
    shape = (n, 4) if batch is None else (n, batch, 4)
    noise = rng.uniform(-1.0, 1.0, shape)
    full = np.sign(rng.uniform(-1.0, 1.0, shape[:-1] + (1,))) * np.ones(shape)
    mix = np.where(np.arange(n).reshape((n,) + (1,) * (len(shape) - 1)) % 40 < 25, full, noise)
    return mix.astype(np.float32)


def _row(obs, reward, term, trunc, info) -> np.ndarray:
    worst = np.vectorize(STABILITY_NAMES.index)(np.asarray(info["worst_stability"]))
    parts = [np.asarray(obs, np.float64).reshape(np.shape(obs)[0] if np.ndim(obs) > 1 else 1, -1)]
    k = parts[0].shape[0]
    for v in (reward, term, trunc, worst, *(info[key] for key in SCALAR_INFO)):
        parts.append(np.asarray(v, np.float64).reshape(k, 1))
    for key in ("support_forces", "min_xi"):
        parts.append(np.asarray(info[key], np.float64).reshape(k, -1))
    return np.concatenate(parts, axis=1)


def record() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    cases = [(env_id, seed, None) for env_id in ENV_IDS for seed in (0, 7)]
    cases.append(("TruckCrane/Slew-v0", 3, TIP_OPTIONS))
    for env_id, seed, options in cases:
        env = gym.make(env_id)
        obs, info = env.reset(seed=seed, options=options)
        rows = [np.r_[np.asarray(obs, np.float64), info["load_mass"], info["bearing_rigidity"],
                      info["ground_stiffness"], info["u_start"], info["u_goal"]]]
        for a in _actions(seed, N_STEPS):
            obs, reward, term, trunc, info = env.step(a)
            rows.append(_row(obs, reward, term, trunc, info)[0])
            if term or trunc:
                break
        tag = "tip" if options else f"s{seed}"
        out[f"single|{env_id}|{tag}|reset"] = rows[0]
        out[f"single|{env_id}|{tag}|steps"] = np.array(rows[1:])
        env.close()
    for env_id in ENV_IDS:
        vec = gym.make_vec(env_id, num_envs=N_BATCH)
        obs, _ = vec.reset(seed=11)
        rows = [np.asarray(obs, np.float64)]
        for a in _actions(11, N_STEPS, N_BATCH):
            obs, reward, term, trunc, info = vec.step(a)
            rows.append(_row(obs, reward, term, trunc, info))
        out[f"vector|{env_id}"] = np.stack([np.pad(r, ((0, 0), (0, rows[1].shape[1] - r.shape[1])))
                                            for r in rows])
        vec.close()
    return out


def load(path: Path = GOLDEN) -> dict[str, np.ndarray]:
    """The rollouts of a recording (machine fingerprints of older recordings dropped)."""
    with np.load(path) as f:
        return {k: f[k] for k in f.files if k not in ("numpy_dispatch", "blas_cores")}


@pytest.fixture(scope="module")
def recorded():
    return record()


def test_golden_file_covers_every_registered_id():
    golden = load()
    for env_id in ENV_IDS:
        assert f"vector|{env_id}" in golden and f"single|{env_id}|s0|steps" in golden


def test_the_recording_lifts_and_tips_supports():
    # the pinned rollouts exercise the stability classes, not only quiet holds
    golden = load()
    classes = np.concatenate([golden[k][:, 42 + 4] for k in golden if k.endswith("steps") and "SlewSafe" not in k])
    assert {0.0, 1.0, 2.0} <= set(np.unique(classes))


def compare(key: str, got: np.ndarray, want: np.ndarray, exact: bool = False) -> None:
    """``got`` equals the recording ``want``: to ``GOLDEN_RTOL`` (the 0/1 flags and 0/1/2 classes then
    exactly too), or to the last bit."""
    assert got.shape == want.shape, f"{key}: episode of {got.shape} rows, recorded {want.shape}"
    if exact:
        np.testing.assert_array_equal(got, want, err_msg=key)
        return
    # an entry recorded from a float32 observation may round the other way when the float64 state
    # beneath it moves by 1e-15: one float32 ulp; every other entry to GOLDEN_RTOL
    single = want == want.astype(np.float32).astype(np.float64)
    ulp = np.spacing(np.abs(want).astype(np.float32)).astype(np.float64)
    tolerance = np.where(single, np.maximum(ulp, GOLDEN_RTOL * np.abs(want)), GOLDEN_RTOL * np.abs(want)) + GOLDEN_ATOL
    bad = ~(np.abs(got - want) <= tolerance)
    assert not bad.any(), (f"{key}: {bad.sum()} entries differ from the recording, e.g. at "
                           f"{np.argwhere(bad)[0].tolist()}: {got[bad][0]!r} against {want[bad][0]!r}")


def test_rollouts_equal_the_recording(recorded):
    golden = load()
    assert sorted(golden) == sorted(recorded)
    for key, want in golden.items():
        compare(key, recorded[key], want)


def test_the_comparison_catches_a_changed_rollout():
    # neither comparison is vacuous: the exact one fails a change of one ulp, the tolerated one a
    # change of 3e-7 or a shorter episode, and lets a cross-machine rounding of 1e-10 through
    golden = load()
    key = "single|TruckCrane/Slew-v0|s0|steps"
    want = golden[key]
    one_ulp = want.copy()
    one_ulp[-1, 55] = np.nextafter(one_ulp[-1, 55], np.inf)  # a support force at the last step
    with pytest.raises(AssertionError):
        compare(key, one_ulp, want, exact=True)
    compare(key, want * (1.0 + 1e-10), want)
    changed = want.copy()
    changed[-1, 55] *= 1.0 + 3e-7
    with pytest.raises(AssertionError):
        compare(key, changed, want)
    with pytest.raises(AssertionError):
        compare(key, want[:-1], want)
    # an observation entry (a float32 value): one float32 ulp is rounding, two are a change
    row, col = np.argwhere((want == want.astype(np.float32)) & (np.abs(want) > 1e-3))[0]
    for ulps, fails in ((1, False), (2, True)):
        moved = want.copy()
        x = np.float32(want[row, col])
        for _ in range(ulps):
            x = np.nextafter(x, np.float32(np.inf))
        moved[row, col] = np.float64(x)
        if fails:
            with pytest.raises(AssertionError):
                compare(key, moved, want)
        else:
            compare(key, moved, want)


if __name__ == "__main__":
    args = sys.argv[1:]
    if args == ["--regenerate"]:
        GOLDEN.parent.mkdir(exist_ok=True)
        np.savez_compressed(GOLDEN, **record())
        print(f"wrote {GOLDEN}")
    elif len(args) == 2 and args[0] == "--record":
        np.savez_compressed(args[1], **record())
    elif len(args) == 3 and args[0] == "--compare":
        before, after = load(Path(args[1])), load(Path(args[2]))
        if sorted(before) != sorted(after):
            sys.exit(f"the recordings hold different rollouts: {sorted(set(before) ^ set(after))}")
        differ = [k for k in before if not np.array_equal(before[k], after[k], equal_nan=True)]
        for k in differ:
            a, b = before[k], after[k]
            rel = np.abs(a - b) / np.maximum(np.abs(a), 1e-300) if a.shape == b.shape else None
            gap = "shapes differ" if rel is None else f"max rel. difference {np.max(rel):.3g}"
            print(f"{k}: {gap}")
        print(f"{len(before) - len(differ)} of {len(before)} rollouts bit for bit equal")
        sys.exit(1 if differ else 0)
    else:
        sys.exit("usage: python tests/test_golden_rollouts.py --regenerate | --record PATH | --compare BEFORE AFTER")
