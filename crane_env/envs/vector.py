"""``TruckCraneVectorEnv``: many cranes stepped at once by one parallel compiled loop."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from crane_env.physics import batch as BT
from crane_env.physics import equations as eq
from crane_env.physics.integrators import make_work, work_size
from crane_env.physics.stability import STABILITY_NAMES
from crane_env.physics.validation import InputTypeError, number, show

from . import core as C
from .config import CONTROL_PERIOD
from .crane import RENDER_FPS, ObservationNoise, action_space, check_actions, make_setup
from .observation import decode_observation, observation_space
from .safety import lmi_observation
from .tasks import BLOCK_MIN_CRANES, PARALLEL_MIN_CRANES, CraneSetup

_NAMES = np.array(STABILITY_NAMES, dtype=object)
#: Gymnasium's "_key" masks of a step's info entries (TruckCraneEnv._info's keys)
_INFO_MASKS = tuple("_" + key for key in (
    "cost", "constraint_values", "stability", "stability_class", "worst_stability", "support_forces", "min_xi",
    "max_tilt", "time", "is_success", "diverged", "reward_time", "reward_progress", "reward_stability",
    "reward_success"))
#: rows of step_returns' F of the (n, 4) info entries
_LIFTED, _FORCE, _MINXI = (slice(row, row + 4) for row in (C.R_LIFTED, C.R_FORCE, C.R_MINXI))
#: most cranes of one batched environment (about 1 kB of state each)
MAX_NUM_ENVS = 10**6


class TruckCraneVectorEnv(VectorEnv):
    """``num_envs`` independent cranes of :class:`~crane_env.envs.crane.TruckCraneEnv` (same arguments,
    same transitions), stepped by a numba ``prange`` loop over ``crane_env.physics`` ``step_period``;
    from ``tasks.BLOCK_MIN_CRANES`` cranes on, by a ``prange`` loop over blocks of cranes of one substep
    count integrated together (``crane_env.physics.batch``, vectorised; the same results bit for bit).

    State is held in one array with one row per crane (layout ``core.S_*``: physics state, operating
    values, episode record, parameter vector, diagnostics, step output, work array; each crane has its
    own load, c_L and ground stiffness), handed to the compiled step as one argument. Episodes
    are drawn from ``self.np_random`` by one vectorised draw and a parallel compiled reset (static
    equilibrium by Newton's method), so autoresets cost about 0.1 ms per crane.

    ``autoreset_mode`` (``metadata["autoreset_mode"]``): ``NEXT_STEP`` (Gymnasium's default: the step
    after a crane's episode ended resets it, its action ignored, reward 0), ``SAME_STEP`` (reset inside
    the ending step; ``info["final_obs"]``/``info["final_info"]`` hold the last observation and info;
    used by the Stable-Baselines3 adapter) or ``DISABLED`` (reset single cranes with
    ``reset(options={"reset_mask": mask})``; a crane whose episode ended is not stepped again until it
    is reset: its state, observation, done flags, reward and info stay those of its last step).
    ``render_mode="rgb_array"`` renders the first ``render_envs`` cranes. ``observation_noise`` is the
    single environment's sensor noise
    (:class:`~crane_env.envs.crane.ObservationNoise`, also on ``info["final_obs"]``); its values
    differ from those of single environments of the same seed, the cranes drawn do not.

    Throughput, measured 2026-12-21 on a 2-vCPU AMD EPYC virtual machine
    (``benchmarks/bench_env.py``, ten runs, 1,024 cranes, random actions, autoresets included):
    297,000 environment steps per second (runs 240,000-417,000), 0.028 x Gymnasium's batched
    ``CartPole-v1`` measured in the same process (README "Speed"; the same ratio came with 144,400
    steps per second on the slower host of 2026-12-17, and the second core's share moves with the
    host).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"],
                "render_fps": RENDER_FPS}

    def __init__(self, num_envs: int = 1, task: str = "slew", render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, render_envs: int = 1,
                 max_episode_steps: int | None = None, observation_noise=0.0, setup: CraneSetup | None = None,
                 **kwargs: Any):
        num_envs = number("num_envs", num_envs, 1, MAX_NUM_ENVS, integer=True)
        render_envs = number("render_envs", render_envs, 0, MAX_NUM_ENVS, integer=True)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}; allowed: {self.metadata['render_modes']}")
        mode = AutoresetMode(autoreset_mode)
        if max_episode_steps is not None:
            if "time_limit" in kwargs and kwargs["time_limit"] is not None:
                raise ValueError("give max_episode_steps or time_limit, not both")
            steps = number("max_episode_steps", max_episode_steps, 1, 1e7, integer=True)
            kwargs["time_limit"] = float(steps) * CONTROL_PERIOD
        if setup is not None:  # share another environment's crane data, weights and distribution
            if kwargs:
                raise ValueError(f"give setup or environment arguments, not both (got {sorted(kwargs)})")
            if not isinstance(setup, CraneSetup):
                raise InputTypeError(f"setup must be a CraneSetup, got {type(setup).__name__}")
            task = setup.task
        self.setup = setup if setup is not None else make_setup(task=task, **kwargs)
        self._noise = ObservationNoise(observation_noise)
        self.task = task
        self.config = self.setup.config
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.render_envs = int(render_envs)
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        self.autoreset_mode = mode
        self.single_action_space = action_space()
        self.single_observation_space = observation_space(task)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n = self.num_envs
        self._cfg = self.setup.cfg
        self._cap = self.setup.cap
        # every crane's x, u, u', episode record, parameters, diagnostics, step output and work array
        # (one row, layout core.S_*; the kernels take the batch as this one array); _X, _U, ... are views
        self._S = np.zeros((n, C.S_SIZE + make_work().size))  # work grown at reset if cranes need more substeps
        # what reset drew for each crane (episode_parameters)
        self._DRAWN = {"load_mass": np.zeros(n), "bearing_rigidity": np.zeros(n), "ground_stiffness": np.zeros(n),
                       "u_start": np.zeros((n, 6)), "u_goal": np.zeros((n, 6))}
        self._OBS = np.zeros((n, C.OBS_SIZE), dtype=np.float32)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._ended = False  # self._autoreset.any(), kept without a reduction per step
        # parallel for large batches; a small one would wait for threads more than it gains
        self._kernel = C.step_many if n >= PARALLEL_MIN_CRANES else C.step_many_serial
        # large batches: the periods of blocks of cranes integrated together (one scratch per thread)
        self._block_scratch = C.make_block_scratch() if n >= BLOCK_MIN_CRANES else None
        self._all = np.ones(n, dtype=np.bool_)
        every = np.ones(n, dtype=np.bool_)
        every.flags.writeable = False
        self._masks = dict.fromkeys(_INFO_MASKS, every)
        self._has_reset = False
        self._renderer = None  # built at the first render() (render_mode None: never)

    # --- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = self.setup.check_options(options, self.num_envs)
        mask = options.pop("reset_mask", None)
        if mask is None:
            rows = np.arange(self.num_envs)
        else:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_:
                raise InputTypeError(f"reset_mask must be booleans, got {show(mask)} (dtype {mask.dtype})")
            if mask.shape != (self.num_envs,):
                raise ValueError(f"reset_mask must have shape ({self.num_envs},), got {mask.shape}")
            if not self._has_reset and not mask.all():
                raise ValueError("the first reset must reset every crane (no reset_mask)")
            rows = np.flatnonzero(mask)
        options = {k: _rows_of(v, rows, self.num_envs) for k, v in options.items()}
        self._reset_rows(rows, options)
        self._autoreset[rows] = False
        self._ended = bool(self._autoreset.any())
        self._has_reset = True
        return self._observation(), self._info()

    def step(self, actions):
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        mode = self.autoreset_mode
        if self._ended and mode is not AutoresetMode.SAME_STEP:
            a = check_actions(actions, n)  # before the resets below: a refused step changes nothing
            if mode is AutoresetMode.NEXT_STEP:
                self._reset_rows(np.flatnonzero(self._autoreset), {})
            # DISABLED: a finished crane is not stepped again until it is reset: it keeps its last
            # state and step outputs (the same done flags, reward and info as at its end)
            active = ~self._autoreset
        else:
            a = check_actions(actions, n, finite=False)  # NaN and inf: checked by the kernel
            active = self._all
        # rows reset above: zeroed by observe_start (reward 0, not done)
        ret = self._run_kernel(a, active, actions)
        F, B, _, n_done = ret
        if mode is AutoresetMode.SAME_STEP and n_done:
            done = B[4]
            final_obs = np.full(n, None, dtype=object)
            ended = self._observation()
            for i in np.flatnonzero(done):
                final_obs[i] = ended[i]
            final_info = self._info(ret)
            self._reset_rows(np.flatnonzero(done), {})
            info = self._info()
            info["final_obs"], info["_final_obs"] = final_obs, done.copy()
            info["final_info"], info["_final_info"] = final_info, done.copy()
        else:
            info = self._info(ret)
        if mode is AutoresetMode.NEXT_STEP:
            self._autoreset, self._ended = B[4], n_done > 0
        elif mode is AutoresetMode.DISABLED:
            self._autoreset |= B[4]
            self._ended = self._ended or n_done > 0
        return self._observation(), F[C.R_REWARD], B[0], B[1], info

    def advance(self, actions) -> dict[str, np.ndarray]:
        """One control period of every unfinished crane (``autoreset_mode="Disabled"`` only), like
        :meth:`step` but without building observations and the info dict: for callers that need only
        the outcome of a period (the manoeuvre-level environment, the optimal-control reference).
        Returns (n,) arrays: terminated, truncated, is_success, stability_class, cost, time [s] and
        (n, 4) support_forces [N]; :meth:`observations` gives the observations afterwards."""
        if self.autoreset_mode != AutoresetMode.DISABLED:
            raise ValueError("advance() needs autoreset_mode='Disabled' (step() resets finished cranes)")
        if not self._has_reset:
            raise RuntimeError("call reset() before advance()")
        F, B, K, n_done = self._run_kernel(check_actions(actions, self.num_envs, finite=False),
                                           ~self._autoreset if self._ended else self._all, actions)
        self._autoreset |= B[4]
        self._ended = self._ended or n_done > 0
        return {"terminated": B[0], "truncated": B[1], "is_success": B[2], "stability_class": K[0],
                "cost": F[C.R_COST], "time": F[C.R_TIME], "support_forces": F[_FORCE].T}

    def _run_kernel(self, a: np.ndarray, active: np.ndarray, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """One control period of the cranes with ``active`` (compiled; in parallel for large batches) for
        the float64 actions ``a`` (``actions`` as given, for the error message); returns
        :func:`~crane_env.envs.core.step_returns` of every crane. Actions with NaN or inf raise
        ValueError, and no crane is stepped (the kernel checks them)."""
        if self._block_scratch is None:
            ret = self._kernel(self._S, a, self._cfg, self._cap, self._OBS, active)
        else:
            ret = C.step_many_blocks(self._S, a, self._cfg, self._cap, self._OBS, active, self._block_scratch)
        if ret[3] < 0:
            raise ValueError(f"action contains NaN or inf: {show(actions)}")
        return ret

    def observations(self) -> np.ndarray:
        """(n, obs size) the observations of every crane now (as step() returns them)."""
        return self._observation()

    def _observation(self) -> np.ndarray:
        """The returned observations (TruckCraneEnv._observation)."""
        if self._noise.std is None:  # (no call into the noise, no np_random property per step)
            obs = self._OBS.copy()
        else:
            obs = self._noise(self._OBS.copy(), self.np_random)
        if self.setup.chart is None:
            return obs
        return np.concatenate([obs, lmi_observation(self.setup.chart, self._U, self._EP)], axis=1)

    def _reset_rows(self, rows: np.ndarray, options: dict) -> None:
        k = rows.size
        if k == 0:
            return
        P = np.empty((k, eq.P_SIZE))
        X = np.empty((k, 10))
        EP = np.empty((k, C.EP_SIZE))
        U = np.empty((k, 6))
        UD = np.empty((k, 6))
        draws = self.setup.new_episodes(self.np_random, k, options, P, X, EP, U, UD)
        for key, value in (("load_mass", draws.load), ("bearing_rigidity", draws.c_L),
                           ("ground_stiffness", draws.c_T), ("u_start", draws.u_start), ("u_goal", draws.u_goal)):
            self._DRAWN[key][rows] = value
        self._P[rows], self._X[rows], self._EP[rows], self._U[rows], self._UD[rows] = P, X, EP, U, UD
        need = work_size(int(EP[:, C.EP_NSUB].max()))
        if need > self._S.shape[1] - C.S_SIZE:  # a longer work array (zeroed, as a new one was before)
            S = np.zeros((self.num_envs, C.S_SIZE + need))
            S[:, : C.S_SIZE] = self._S[:, : C.S_SIZE]
            self._S = S
        C.observe_start_rows(self._S, self._cfg, self._cap, self._OBS, rows.astype(np.int64))

    def _info(self, returns: tuple | None = None) -> dict[str, Any]:
        """The info dict of the cranes now, from :func:`~crane_env.envs.core.step_returns` (given by
        step(), which has computed them already, else computed here); every entry is a fresh array
        (or a view of one)."""
        F, B, K, _ = C.returns_of(self._S, self.config.dt) if returns is None else returns
        names = _NAMES[K]  # the class names of both rows of K in one lookup (each numpy call costs)
        info = {
            "cost": F[C.R_COST],
            "constraint_values": F[_LIFTED].T,
            "stability": names[0],
            "stability_class": K[0],
            "worst_stability": names[1],
            "support_forces": F[_FORCE].T,
            "min_xi": F[_MINXI].T,
            "max_tilt": F[C.R_MAXTILT],
            "time": F[C.R_TIME],
            "is_success": B[2],
            "diverged": B[3],
            "reward_time": F[C.R_TERMS],
            "reward_progress": F[C.R_TERMS + 1],
            "reward_stability": F[C.R_TERMS + 2],
            "reward_success": F[C.R_TERMS + 3],
        }
        info.update(self._masks)  # read-only: every crane has every entry
        return info

    def render(self):
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from .render import CraneRenderer

            self._renderer = CraneRenderer(self.setup, title=None if self.spec is None else self.spec.id)
        r = self._renderer
        return tuple(r.frame(self._X[i], self._U[i], self._UD[i], self._EP[i], self._P[i], self._DIAG[i],
                             self._OBS[i], self._OUT[i])
                     for i in range(min(self.render_envs, self.num_envs)))

    def close_extras(self, **kwargs):
        self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        if self._block_scratch is not None:  # in a new process: the block kernel compiled vectorised first
            BT.compile_block_kernel()

    # --- views of the state rows (layout core.S_*: what the kernels read and write) --------------
    @property
    def _X(self) -> np.ndarray:
        return self._S[:, C.S_X : C.S_U]

    @property
    def _U(self) -> np.ndarray:
        return self._S[:, C.S_U : C.S_UD]

    @property
    def _UD(self) -> np.ndarray:
        return self._S[:, C.S_UD : C.S_EP]

    @property
    def _EP(self) -> np.ndarray:
        return self._S[:, C.S_EP : C.S_P]

    @property
    def _P(self) -> np.ndarray:
        return self._S[:, C.S_P : C.S_DIAG]

    @property
    def _DIAG(self) -> np.ndarray:
        return self._S[:, C.S_DIAG : C.S_OUT]

    @property
    def _OUT(self) -> np.ndarray:
        return self._S[:, C.S_OUT : C.S_SIZE]

    @property
    def _WORK(self) -> np.ndarray:
        return self._S[:, C.S_SIZE :]

    # --- helpers ---------------------------------------------------------------------------------
    def decode_observation(self, obs) -> dict[str, np.ndarray]:
        """Physical quantities (SI) from a batch of observations (see TruckCraneEnv)."""
        return decode_observation(obs, self.config)

    @property
    def operating_values(self) -> tuple[np.ndarray, np.ndarray]:
        """(u, u') (n, 6): theta1, theta2, eta1, eta2, eta3, eta4 of every crane and their rates."""
        return self._U.copy(), self._UD.copy()

    @property
    def episode_parameters(self) -> dict[str, np.ndarray]:
        """What reset drew for every crane (TruckCraneEnv.episode_parameters, one row per crane): load
        mass (n,) [kg], c_L (n,) [N m/rad], c_T (n,) [N/m], start and goal operating values (n, 6)."""
        if not self._has_reset:
            raise RuntimeError("call reset() first")
        return {k: v.copy() for k, v in self._DRAWN.items()}


def _rows_of(value, rows, n):
    """An option for the cranes being reset: a scalar, or one value per crane (shape (n,))."""
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        return v
    if v.shape != (n,):
        raise ValueError(f"a per-crane reset option must have shape ({n},), got {v.shape}")
    return v[rows]
