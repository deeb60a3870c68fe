"""Seeded rollouts of every registered id, single and batched, pinned bit for bit.

``tests/data/golden_rollouts.npz`` was recorded before the redesign of issue 8 (one home for the
physics); any refactoring must reproduce it exactly. A change that is *meant* to change behaviour
regenerates it with ``python tests/test_golden_rollouts.py --regenerate`` and says why in its commit.

Bit for bit holds where the libraries that pick their code by the CPU pick what they picked on the
recording machine (a 2-vCPU Xeon, Skylake-AVX512). Two such choices are in the results:

* numpy's float64 ``exp``, ``log``, ``sin``, ``cos`` and ``arctan2`` loops (``X86_V4``, AVX-512,
  has loops of its own that round some results differently in the last bit from the ``X86_V3``
  ones and libm); the episode draws use them (the log-uniform stiffnesses, the rated chart's
  sectors), so the same seed gives episode parameters one ulp apart on an AVX-512 and on an AVX2
  machine, and rollouts some 1e-11 apart;
* OpenBLAS's kernels (numpy's and scipy's copies each choose theirs by the CPU: ``SkylakeX`` on the
  recording machine, ``Haswell`` on an AVX-512 AMD EPYC): the static equilibrium an episode starts
  from is found by Newton steps with ``np.linalg.solve`` in compiled code (LAPACK through scipy's
  OpenBLAS), and so is the capacity table behind the drawn loads; other kernels sum in another
  order, so the start state differs in the last bits and the rollouts by some 1e-13 (seen on
  2026-12-21: the same numpy dispatch as the recording, 16 of the 32 rollouts not bit-equal; all
  32 bit-equal with ``OPENBLAS_CORETYPE=SkylakeX``).

The recording stores both choices (``numpy_dispatch``, from ``numpy.lib.introspect.opt_func_info``;
``blas_cores``, from ``threadpoolctl``). Where this machine's are the same, the rollouts must equal
the recording to the last bit. Where only OpenBLAS's differ and this CPU can run the recording's
kernels, a second test records the rollouts again in a new process with ``OPENBLAS_CORETYPE`` set to
them, and those must equal the recording to the last bit. Where only numpy's differ, the single-env
episodes whose drawn parameters came out bit-equal still must (the compiled physics gives the same
bits on every CPU); where OpenBLAS's differ, none must. The others equal it to
``CROSS_MACHINE_RTOL`` (episode lengths, done flags and stability classes still exactly), with a
warning that says how many were compared which way.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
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
#: the keys of the recording's numpy dispatch and OpenBLAS kernels (not rollouts)
DISPATCH_KEY = "numpy_dispatch"
BLAS_KEY = "blas_cores"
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


def blas_cores() -> str:
    """The kernels (``architecture``) each loaded OpenBLAS runs here, numpy's and scipy's (JSON)."""
    import scipy.linalg  # noqa: F401  (loads scipy's OpenBLAS, the one numba's LAPACK calls go to)

    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "unknown (no threadpoolctl)"
    cores = {}
    for lib in threadpool_info():
        if lib.get("internal_api") == "openblas":
            path = Path(lib.get("filepath", "")).as_posix()
            owner = next((name for name in ("numpy", "scipy") if f"/{name}.libs/" in path), path)
            cores[owner] = lib.get("architecture")
    return json.dumps(cores, sort_keys=True)


#: CPU flags (/proc/cpuinfo) that OpenBLAS's kernel sets need, to run the recording's kernels on
#: another CPU (``OPENBLAS_CORETYPE``)
CORE_FLAGS = {"SkylakeX": {"avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl"},
              "Haswell": {"avx2", "fma"}}


def cpu_flags() -> set[str]:
    """This CPU's feature flags (Linux), else an empty set."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    line = next((line for line in text.splitlines() if line.startswith("flags")), "flags :")
    return set(line.split(":", 1)[1].split())


def record_with_kernels(blas: str, out: Path) -> dict[str, np.ndarray] | None:
    """The rollouts recorded in a new process whose OpenBLAS copies run the kernels ``blas`` (a
    recording's fingerprint) through ``OPENBLAS_CORETYPE``; None where the copies ran different
    kernels, this CPU lacks what they need, or OpenBLAS did not take the variable."""
    try:
        cores = set(json.loads(blas).values())
    except ValueError:
        return None
    core = cores.pop() if len(cores) == 1 else None
    if core not in CORE_FLAGS or not CORE_FLAGS[core] <= cpu_flags():
        return None
    subprocess.run([sys.executable, str(Path(__file__).resolve()), "--record", str(out)], check=True,
                   env={**os.environ, "OPENBLAS_CORETYPE": core}, timeout=900)
    with np.load(out) as f:
        again = {k: f[k] for k in f.files}
    again.pop(DISPATCH_KEY)
    return again if str(again.pop(BLAS_KEY)) == blas else None


def load_golden() -> tuple[dict[str, np.ndarray], str, str]:
    """The recorded rollouts, the numpy dispatch and the OpenBLAS kernels they were recorded with."""
    with np.load(GOLDEN) as f:
        golden = {k: f[k] for k in f.files}
    return golden, str(golden.pop(DISPATCH_KEY)), str(golden.pop(BLAS_KEY, "unknown"))


@pytest.fixture(scope="module")
def recorded():
    return record()


def test_golden_file_covers_every_registered_id():
    golden, dispatch, blas = load_golden()
    assert set(json.loads(dispatch)) == set(DISPATCHED)
    assert set(json.loads(blas)) == {"numpy", "scipy"}
    for env_id in ENV_IDS:
        assert f"vector|{env_id}" in golden and f"single|{env_id}|s0|steps" in golden


def test_the_recording_lifts_and_tips_supports():
    # the pinned rollouts exercise the stability classes, not only quiet holds
    golden, _, _ = load_golden()
    classes = np.concatenate([golden[k][:, 42 + 4] for k in golden if k.endswith("steps")])
    assert {0.0, 1.0, 2.0} <= set(np.unique(classes))


def exact_keys(golden: dict, recorded: dict, same_numpy: bool, same_blas: bool) -> set[str]:
    """The rollouts that must equal the recording to the last bit: all of them where numpy dispatches
    and OpenBLAS runs as on the recording machine; where only numpy dispatches otherwise, every
    single-env episode whose drawn parameters (its reset row: observation, load, stiffnesses, start
    and goal) came out bit-equal, since the compiled physics gives the same bits on every CPU (the
    batched rollouts record no draws); where OpenBLAS runs other kernels, none (the start state is
    solved through it, and it is not in the reset row)."""
    if same_numpy and same_blas:
        return set(golden)
    if not same_blas:
        return set()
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
    golden, dispatch, blas = load_golden()
    assert sorted(golden) == sorted(recorded)
    here, blas_here = numpy_dispatch(), blas_cores()
    exact = exact_keys(golden, recorded, dispatch == here, blas == blas_here)
    for key, want in golden.items():
        compare(key, recorded[key], want, key in exact)
    if len(exact) < len(golden):
        warnings.warn(f"golden rollouts: {len(exact)} of {len(golden)} compared bit for bit, the others to "
                      f"rtol {CROSS_MACHINE_RTOL} (numpy dispatch here {here}, recorded {dispatch}; OpenBLAS "
                      f"kernels here {blas_here}, recorded {blas})", stacklevel=1)


def test_rollouts_with_the_recordings_openblas_kernels_are_bit_identical(tmp_path):
    # where only OpenBLAS's kernels differ from the recording's (numpy dispatching alike), the same
    # rollouts in a process that runs the recording's kernels must be the recording to the last bit
    # (the compiled physics, compiled for this CPU, included)
    golden, dispatch, blas = load_golden()
    if blas == blas_cores():
        pytest.skip("OpenBLAS runs the recording's kernels here: the test above compares bit for bit")
    if dispatch != numpy_dispatch():
        pytest.skip("numpy dispatches unlike the recording here: the draws differ in the last bit anyway")
    again = record_with_kernels(blas, tmp_path / "rollouts.npz")
    if again is None:
        pytest.skip(f"cannot run OpenBLAS's recorded kernels {blas} on this CPU")
    assert sorted(again) == sorted(golden)
    for key, want in golden.items():
        compare(key, again[key], want, exact=True)


def test_which_rollouts_must_be_bit_equal_follows_both_fingerprints():
    # a toy recording: one single-env episode whose draws came out equal, one whose did not
    same, other = np.zeros(3), np.ones(3)
    golden = {"single|A|s0|reset": same, "single|A|s0|steps": same, "single|B|s0|reset": same,
              "single|B|s0|steps": same, "vector|A": same}
    recorded = dict(golden, **{"single|B|s0|reset": other})
    assert exact_keys(golden, recorded, True, True) == set(golden)
    assert exact_keys(golden, recorded, False, True) == {"single|A|s0|reset", "single|A|s0|steps"}
    assert exact_keys(golden, recorded, True, False) == set()
    assert exact_keys(golden, recorded, False, False) == set()


def test_this_machines_openblas_kernels_are_known():
    # the fingerprint names the kernels of both OpenBLAS copies (else every machine would look unlike
    # the recording and nothing would be compared bit for bit)
    pytest.importorskip("threadpoolctl")
    cores = json.loads(blas_cores())
    assert set(cores) == {"numpy", "scipy"} and all(isinstance(v, str) and v for v in cores.values())


def test_both_comparisons_catch_a_changed_rollout(recorded):
    # neither branch is vacuous: the exact one fails a change of one ulp, the tolerated one a change
    # of 3e-7 (and lets the cross-machine rounding, 3.6e-11 at most, through)
    golden, _, _ = load_golden()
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


def _write(path: Path) -> None:
    np.savez_compressed(path, **record(), **{DISPATCH_KEY: np.array(numpy_dispatch()),
                                             BLAS_KEY: np.array(blas_cores())})


if __name__ == "__main__":
    # --regenerate: the recording itself; --record PATH: the same rollouts and fingerprints to PATH
    # (record_with_kernels' new process)
    if sys.argv[1:] == ["--regenerate"]:
        GOLDEN.parent.mkdir(exist_ok=True)
        _write(GOLDEN)
        print(f"wrote {GOLDEN}")
    elif len(sys.argv) == 3 and sys.argv[1] == "--record":
        _write(Path(sys.argv[2]))
    else:
        sys.exit("usage: python tests/test_golden_rollouts.py --regenerate | --record PATH")
