"""Seeded rollouts of every registered id, single and batched, pinned bit for bit.

``tests/data/golden_rollouts.npz`` was recorded before the redesign of issue 8 (one home for the
physics); any refactoring must reproduce it exactly. A change that is *meant* to change behaviour
regenerates it with ``python tests/test_golden_rollouts.py --regenerate`` and says why in its commit.

Bit for bit holds where numpy runs the same code as on the recording machine. numpy picks its
float64 ``exp``, ``log``, ``sin``, ``cos`` and ``arctan2`` loops by the CPU (``X86_V4``, AVX-512,
has loops of its own that round some results differently in the last bit from the ``X86_V3`` ones
and libm); the episode draws use them (the log-uniform stiffnesses, the rated chart's sectors), so
the same seed gives episode parameters one ulp apart on an AVX-512 and on an AVX2 machine, and
rollouts some 1e-11 apart. The recording stores the dispatch of those functions
(``numpy_dispatch``, from ``numpy.lib.introspect.opt_func_info``): where this machine's is the same,
the rollouts must equal the recording to the last bit; elsewhere the single-env episodes whose
drawn parameters came out bit-equal still must (the compiled physics gives the same bits on both
CPUs), and the others equal it to ``CROSS_MACHINE_RTOL`` (episode lengths, done flags and stability
classes still exactly), with a warning that says how many were compared which way.
"""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs import ENV_IDS
from crane_env.physics import STABILITY_NAMES

GOLDEN = Path(__file__).parent / "data" / "golden_rollouts.npz"
#: the key of the recording's numpy dispatch (not a rollout)
DISPATCH_KEY = "numpy_dispatch"
#: numpy's CPU-dispatched float64 loops the episode draws and observations go through
DISPATCHED = ("exp", "log", "sin", "cos", "arctan2")
#: relative tolerance against a recording made where numpy dispatches differently (seen: 3.6e-11)
CROSS_MACHINE_RTOL = 1e-8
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


def numpy_dispatch() -> str:
    """Which of numpy's CPU-specific loops run ``DISPATCHED`` on float64 here (JSON)."""
    try:
        from numpy.lib.introspect import opt_func_info  # numpy >= 2.1
    except ImportError:
        return "unknown (numpy < 2.1)"
    info = opt_func_info(func_name="^(" + "|".join(DISPATCHED) + ")$", signature="float64")
    return json.dumps({name: {sig: v["current"] for sig, v in sigs.items()} for name, sigs in sorted(info.items())},
                      sort_keys=True)


def load_golden() -> tuple[dict[str, np.ndarray], str]:
    """The recorded rollouts and the numpy dispatch they were recorded with."""
    with np.load(GOLDEN) as f:
        golden = {k: f[k] for k in f.files}
    return golden, str(golden.pop(DISPATCH_KEY))


@pytest.fixture(scope="module")
def recorded():
    return record()


def test_golden_file_covers_every_registered_id():
    golden, dispatch = load_golden()
    assert set(json.loads(dispatch)) == set(DISPATCHED)
    for env_id in ENV_IDS:
        assert f"vector|{env_id}" in golden and f"single|{env_id}|s0|steps" in golden


def test_the_recording_lifts_and_tips_supports():
    # the pinned rollouts exercise the stability classes, not only quiet holds
    golden, _ = load_golden()
    classes = np.concatenate([golden[k][:, 42 + 4] for k in golden if k.endswith("steps")])
    assert {0.0, 1.0, 2.0} <= set(np.unique(classes))


def exact_keys(golden: dict, recorded: dict, same_machine: bool) -> set[str]:
    """The rollouts that must equal the recording to the last bit: all of them where numpy dispatches
    as on the recording machine; elsewhere every single-env episode whose drawn parameters (its
    reset row: observation, load, stiffnesses, start and goal) came out bit-equal, since the
    compiled physics gives the same bits on every CPU. The batched rollouts record no draws."""
    if same_machine:
        return set(golden)
    keys = set()
    for key in golden:
        if key.startswith("single|") and key.endswith("|reset") and np.array_equal(recorded[key], golden[key]):
            keys |= {key, key[: -len("reset")] + "steps"}
    return keys


def compare(key: str, got: np.ndarray, want: np.ndarray, exact: bool) -> None:
    """``got`` equals the recording ``want``: to the last bit, or to ``CROSS_MACHINE_RTOL`` (which
    compares the 0/1 flags and 0/1/2 classes exactly too)."""
    assert got.shape == want.shape, f"{key}: episode of {got.shape} rows, recorded {want.shape}"
    if exact:
        np.testing.assert_array_equal(got, want, err_msg=key)
    else:
        np.testing.assert_allclose(got, want, rtol=CROSS_MACHINE_RTOL, atol=1e-12, err_msg=key)


def test_rollouts_are_bit_identical_to_the_recording(recorded):
    golden, dispatch = load_golden()
    assert sorted(golden) == sorted(recorded)
    here = numpy_dispatch()
    exact = exact_keys(golden, recorded, dispatch == here)
    for key, want in golden.items():
        compare(key, recorded[key], want, key in exact)
    if len(exact) < len(golden):
        warnings.warn(f"golden rollouts: {len(exact)} of {len(golden)} compared bit for bit, the others to "
                      f"rtol {CROSS_MACHINE_RTOL} (numpy dispatch here {here}, recorded {dispatch})", stacklevel=1)


def test_both_comparisons_catch_a_changed_rollout(recorded):
    # neither branch is vacuous: the exact one fails a change of one ulp, the tolerated one a change
    # of 3e-7 (and lets the cross-machine rounding, 3.6e-11 at most, through)
    golden, _ = load_golden()
    key = "single|TruckCrane/Slew-v0|s0|steps"
    want = golden[key]
    one_ulp = want.copy()
    one_ulp[-1, 55] = np.nextafter(one_ulp[-1, 55], np.inf)  # a support force at the last step
    with pytest.raises(AssertionError):
        compare(key, one_ulp, want, exact=True)
    compare(key, want * (1.0 + 1e-10), want, exact=False)
    changed = want.copy()
    changed[-1, 55] *= 1.0 + 3e-7
    with pytest.raises(AssertionError):
        compare(key, changed, want, exact=False)
    shorter = want[:-1]
    with pytest.raises(AssertionError):
        compare(key, shorter, want, exact=False)


if __name__ == "__main__":
    if sys.argv[1:] != ["--regenerate"]:
        sys.exit("usage: python tests/test_golden_rollouts.py --regenerate")
    GOLDEN.parent.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN, **record(), **{DISPATCH_KEY: np.array(numpy_dispatch())})
    print(f"wrote {GOLDEN}")
