"""Fill numba's on-disk cache of crane_env's kernels, in two processes at once (``make test`` runs
this before the test suite).

    python tools/compile_kernels.py            # two processes
    python tools/compile_kernels.py --jobs 1   # one

numba compiles a kernel at its first call and, with ``cache=True``, keeps the machine code beside
the sources for every later process. On a fresh clone that first call would fall in whichever test
comes first, and the kernels would compile one after another (the two largest, the integrator's
RK4 substep and the equations of motion behind the statics, each take a minute of one core).
Here each job calls the real entry points (``CraneModel``, the environments, the batched
environment) on tiny inputs, in stages: within a stage the two jobs compile kernels that share no
compiled callee (a callee both needed would be compiled twice), and between stages they wait for
each other, so that a stage loads from the cache what the other job compiled before it. A kernel
left out here is not an error: the test that needs it compiles it.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

U_REF = np.array([0.0, 0.7, 12.342, 8.0, 0.0, 0.0])


def integrator():
    """The RK4 substep behind both the model's integration and the environments' control period."""
    from crane_env.physics import equations as eq
    from crane_env.physics.integrators import DIAG_SIZE, integrate_table, make_work, step_period

    P = np.zeros(eq.P_SIZE)
    z6 = np.zeros(6)
    # zero substeps: typed and compiled, nothing integrated
    integrate_table(np.zeros(10), np.zeros((1, 18)), P, 0.01, 0, np.zeros((1, 10)))
    step_period(np.zeros(10), z6, z6.copy(), z6.copy(), P, 0.01, 0, make_work(), np.zeros(DIAG_SIZE))


def statics():
    """The equations of motion off the hot path: damping, static equilibrium, the capacity table
    and the rated chart (all through one compiled mass-matrix function)."""
    from crane_env.physics import CraneModel, CraneParams
    from crane_env.physics.capacity import capacity_table
    from crane_env.physics.rating import rated_chart

    model = CraneModel()
    model.static_equilibrium(U_REF)
    capacity_table(CraneParams())
    rated_chart(CraneParams())


def environments():
    """One reset and step of the single environment (compiled step, reset kernels, the
    load-moment indicator of SlewSafe)."""
    import gymnasium as gym

    import crane_env  # noqa: F401  (registers the ids)

    for env_id in ("TruckCrane/Slew-v0", "TruckCrane/SlewSafe-v0"):
        env = gym.make(env_id)
        env.reset(seed=0)
        env.step(env.action_space.sample())
        env.close()


def model_physics():
    """The model's own runs and energies (fixed step and reference solver)."""
    from crane_env.physics import CraneModel, OperatingProfile, SmoothRamp

    model = CraneModel()
    profile = OperatingProfile(theta1=SmoothRamp(0.0, 0.05, 0.05, t_ramp=0.2))
    model.simulate(profile, 0.2)
    model.simulate(profile, 0.05, method="reference")
    q = model.static_equilibrium(U_REF)
    z5, z6 = np.zeros(5), np.zeros(6)
    model.energy_terms(q, z5, U_REF, z6)
    model.drive_forces(q, z5, z5, U_REF, z6, z6)
    model.dissipated_power(q, z5)
    model.ground_deflection(q)
    model.support_forces(q, z5)


def _batch(n: int, env_id: str = "TruckCrane/Slew-v0"):
    import gymnasium as gym

    import crane_env  # noqa: F401

    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    vec.step(vec.action_space.sample())
    vec.close()


def batch_serial():
    """The batched environment below the parallel threshold (serial kernels), then at the block
    threshold (the block kernel: about 75 s of compile alone, which two test workers would otherwise
    both spend)."""
    from crane_env.envs.setup import BLOCK_MIN_CRANES, PARALLEL_MIN_CRANES

    _batch(max(2, PARALLEL_MIN_CRANES // 2))
    _batch(BLOCK_MIN_CRANES)


def batch_parallel():
    """The batched environment at the parallel threshold (the ``prange`` kernels), then SlewSafe's
    at the block threshold (the tests' manoeuvre-level batches of 64 cranes compiled its kernels in a
    test worker, some 2 minutes, while this job waited for the other's block kernel)."""
    from crane_env.envs.setup import BLOCK_MIN_CRANES, PARALLEL_MIN_CRANES

    _batch(PARALLEL_MIN_CRANES)
    _batch(BLOCK_MIN_CRANES, "TruckCrane/SlewSafe-v0")


def sway_model():
    """The seven-DOF crane (the load on its rope): its rest state, integration, equations and energy
    (three test files need them; each of two test workers would otherwise compile them)."""
    from crane_env.physics import CraneModel, OperatingProfile, SmoothRamp

    model = CraneModel(load="pendulum")
    profile = OperatingProfile(theta1=SmoothRamp(0.0, 0.05, 0.05, t_ramp=0.2))
    model.simulate(profile, 0.2)
    q = model.static_equilibrium(U_REF)
    z, z6 = np.zeros(len(q)), np.zeros(6)
    model.mass_matrix_and_forces(q, z, U_REF, z6, z6)
    model.total_energy(q, z, U_REF, z6)


def sway_environments():
    """The environments with ``load_sway=True``, single and batched (after :func:`sway_model`, whose
    kernels they load)."""
    import gymnasium as gym

    import crane_env  # noqa: F401

    for env_id in ("TruckCrane/Slew-v0", "TruckCrane/SlewSafe-v0"):
        env = gym.make(env_id, load_sway=True)
        env.reset(seed=0)
        env.step(env.action_space.sample())
        env.close()
    vec = gym.make_vec("TruckCrane/Slew-v0", num_envs=2, vectorization_mode="vector_entry_point", load_sway=True)
    vec.reset(seed=0)
    vec.step(vec.action_space.sample())
    vec.close()


def sway_blocks():
    """The batched environment with ``load_sway=True`` in blocks (the seven-DOF crane's block kernel,
    which it takes only when asked: ``engine.kernel = "blocks"``)."""
    import gymnasium as gym

    import crane_env  # noqa: F401

    vec = gym.make_vec("TruckCrane/SlewSafe-v0", num_envs=3, vectorization_mode="vector_entry_point", load_sway=True)
    vec.unwrapped.engine.kernel = "blocks"
    vec.reset(seed=0)
    vec.step(vec.action_space.sample())
    vec.close()


def idle():
    """Nothing: the other job's stage needs what this one would compile."""


#: two jobs, one stage after another; a stage of one job shares no compiled callee with the same
#: stage of the other (the environments need the integrator of job 0 and the statics of job 1:
#: both are in the cache by stage 2; the swinging load's environments need its model's kernels),
#: but for the seven-DOF crane's blocks beside its model (they share one small compiled function,
#: which both may compile: that costs less than a stage of their own)
JOBS = ((integrator, environments, batch_serial, sway_model, idle),
        (statics, model_physics, batch_parallel, sway_blocks, sway_environments))


def _stage(job: int, k: int) -> None:
    stage = JOBS[job][k]
    t0 = time.perf_counter()
    stage()
    print(f"compile_kernels: job {job + 1}, stage {k + 1}/{len(JOBS[job])} ({stage.__name__}): "
          f"{time.perf_counter() - t0:.0f} s", flush=True)


def _run(job: int, barrier) -> None:
    try:
        for k in range(len(JOBS[job])):
            _stage(job, k)
            barrier.wait()
    except BaseException:
        barrier.abort()  # the other job stops waiting instead of hanging
        raise


def main(argv: list[str] | None = None) -> int:
    from crane_env._io import ArgumentParser  # one-line errors (imports crane_env.physics: its cache guard)

    parser = ArgumentParser(prog="compile_kernels.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, choices=(1, 2), default=2, help="processes (default 2)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    # the stale-cache guard runs once here, before any job writes to the cache
    import crane_env.physics  # noqa: F401

    if args.jobs == 1:
        for k in range(len(JOBS[0])):
            for job in range(len(JOBS)):
                _stage(job, k)
    else:
        ctx = mp.get_context("spawn")  # no fork of a process with numba's threads
        barrier = ctx.Barrier(len(JOBS))
        procs = [ctx.Process(target=_run, args=(job, barrier), name=f"compile-{job + 1}")
                 for job in range(len(JOBS))]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
        failed = [p.name for p in procs if p.exitcode != 0]
        if failed:
            print(f"compile_kernels.py: {', '.join(failed)} failed (see above)", file=sys.stderr)
            return 1
    print(f"compile_kernels: kernels compiled or loaded in {time.perf_counter() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
