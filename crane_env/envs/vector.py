"""``TruckCraneVectorEnv``: many cranes stepped at once by one parallel compiled loop."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from crane_env.physics.validation import InputTypeError, number, show

from .config import CONTROL_PERIOD
from .crane import RENDER_FPS
from .engine import MAX_CRANES, CraneEngine, action_space, check_actions
from .info import (
    B_DONE,
    B_SUCCESS,
    B_TERM,
    B_TRUNC,
    INFO_MASKS,
    K_CLASS,
    R_COST,
    R_FORCE,
    R_REWARD,
    R_TIME,
    SB3_INFO_KEYS,
    vector_info,
)
from .observation import decode_observation, observation_space
from .setup import SETUP_ARGUMENTS, CraneSetup, check_arguments, make_setup

#: most cranes of one batched environment (about 1 kB of state each)
MAX_NUM_ENVS = MAX_CRANES


class TruckCraneVectorEnv(VectorEnv):
    """``num_envs`` independent cranes of :class:`~crane_env.envs.crane.TruckCraneEnv` (same arguments,
    same transitions), stepped by the one environment core (:class:`~crane_env.envs.engine.CraneEngine`):
    a numba ``prange`` loop over ``crane_env.physics`` ``step_period``; from ``setup.BLOCK_MIN_CRANES``
    cranes on, a ``prange`` loop over blocks of cranes of one substep count integrated together
    (``crane_env.physics.batch``, vectorised; the same results bit for bit). Each crane has its own
    load, c_L and ground stiffness. Episodes are drawn from ``self.np_random`` by one vectorised draw
    and a parallel compiled reset (static equilibrium by Newton's method), so autoresets cost about
    0.1 ms per crane.

    ``autoreset_mode`` (``metadata["autoreset_mode"]``): ``NEXT_STEP`` (Gymnasium's default: the step
    after a crane's episode ended resets it, its action ignored, reward 0), ``SAME_STEP`` (reset inside
    the ending step; ``info["final_obs"]``/``info["final_info"]`` hold the last observation and info;
    used by the Stable-Baselines3 adapter) or ``DISABLED`` (reset single cranes with
    ``reset(options={"reset_mask": mask})``; a crane whose episode ended is not stepped again until it
    is reset: its state, observation, done flags, reward and info stay those of its last step).
    ``render_mode="rgb_array"`` renders the first ``render_envs`` cranes. ``observation_noise`` is the
    single environment's sensor noise (:class:`~crane_env.envs.engine.ObservationNoise`, also on
    ``info["final_obs"]``); its values differ from those of single environments of the same seed, the
    cranes drawn do not. ``setup`` shares another environment's crane data, weights and distribution
    (instead of the arguments).

    ``make bench`` measures the throughput beside Gymnasium's batched ``CartPole-v1``
    (``benchmarks/README.md``).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"],
                "render_fps": RENDER_FPS}
    #: the info entries the Stable-Baselines3 adapter copies per crane
    sb3_info_keys = SB3_INFO_KEYS

    def __init__(self, num_envs: int = 1, task: str = "slew", render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, render_envs: int = 1,
                 max_episode_steps: int | None = None, observation_noise=0.0, setup: CraneSetup | None = None,
                 **kwargs: Any):
        num_envs = number("num_envs", num_envs, 1, MAX_NUM_ENVS, integer=True)
        render_envs = number("render_envs", render_envs, 0, MAX_NUM_ENVS, integer=True)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}; allowed: {self.metadata['render_modes']}")
        check_arguments(kwargs, {**SETUP_ARGUMENTS, "num_envs": 1, "render_mode": None, "autoreset_mode": None,
                                 "render_envs": 1, "max_episode_steps": None, "observation_noise": 0.0,
                                 "setup": None})
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode = {autoreset_mode!r}; allowed: "
                             f"{', '.join(m.value for m in AutoresetMode)}") from None
        if max_episode_steps is not None:
            if kwargs.get("time_limit") is not None:
                raise ValueError("give max_episode_steps or time_limit, not both")
            steps = number("max_episode_steps", max_episode_steps, 1, 1e7, integer=True)
            kwargs["time_limit"] = float(steps) * CONTROL_PERIOD
        if setup is not None:  # share another environment's crane data, weights and distribution
            if kwargs:
                raise ValueError(f"give setup or environment arguments, not both (got {sorted(kwargs)})")
            if not isinstance(setup, CraneSetup):
                raise InputTypeError(f"setup must be a CraneSetup, got {type(setup).__name__}")
        self.setup = setup if setup is not None else make_setup(task, **kwargs)
        #: the environment core: the cranes' state rows, kernels, observations
        self.engine = CraneEngine(self.setup, num_envs, observation_noise)
        self.task = self.setup.task
        self.config = self.setup.config
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.render_envs = int(render_envs)
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        self.autoreset_mode = mode
        self.single_action_space = action_space()
        self.single_observation_space = observation_space(self.setup.task_type.observes_chart, self.setup.load_sway)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n = self.num_envs
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._ended = False  # self._autoreset.any(), kept without a reduction per step
        every = np.ones(n, dtype=np.bool_)
        every.flags.writeable = False
        self._masks = dict.fromkeys(INFO_MASKS, every)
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
        self.engine.reset_rows(self.np_random, rows, options)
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
                self.engine.reset_rows(self.np_random, np.flatnonzero(self._autoreset), {})
            # DISABLED: a finished crane is not stepped again until it is reset: it keeps its last
            # state and step outputs (the same done flags, reward and info as at its end)
            active = ~self._autoreset
        else:
            a = check_actions(actions, n, finite=False)  # NaN and inf: checked by the kernel
            active = self.engine.all
        # rows reset above: zeroed by observe_start (reward 0, not done)
        ret = self.engine.step(a, active, actions)
        F, B, _, n_done = ret
        if mode is AutoresetMode.SAME_STEP and n_done:
            done = B[B_DONE]
            final_obs = np.full(n, None, dtype=object)
            ended = self._observation()
            for i in np.flatnonzero(done):
                final_obs[i] = ended[i]
            final_info = self._info(ret)
            self.engine.reset_rows(self.np_random, np.flatnonzero(done), {})
            info = self._info()
            info["final_obs"], info["_final_obs"] = final_obs, done.copy()
            info["final_info"], info["_final_info"] = final_info, done.copy()
        else:
            info = self._info(ret)
        if mode is AutoresetMode.NEXT_STEP:
            self._autoreset, self._ended = B[B_DONE], n_done > 0
        elif mode is AutoresetMode.DISABLED:
            self._autoreset |= B[B_DONE]
            self._ended = self._ended or n_done > 0
        return self._observation(), F[R_REWARD], B[B_TERM], B[B_TRUNC], info

    def advance(self, actions) -> dict[str, np.ndarray]:
        """One control period of every unfinished crane (``autoreset_mode="Disabled"`` only), like
        :meth:`step` but without building observations and the info dict: for callers that need only
        the outcome of a period (the manoeuvre-level environment, the optimal-control references).
        Returns (n,) arrays: terminated, truncated, is_success, stability_class, cost, time [s] and
        (n, 4) support_forces [N]; :meth:`observations` gives the observations afterwards."""
        if self.autoreset_mode != AutoresetMode.DISABLED:
            raise ValueError("advance() needs autoreset_mode='Disabled' (step() resets finished cranes)")
        if not self._has_reset:
            raise RuntimeError("call reset() before advance()")
        F, B, K, n_done = self.engine.step(check_actions(actions, self.num_envs, finite=False),
                                            ~self._autoreset if self._ended else self.engine.all, actions)
        self._autoreset |= B[B_DONE]
        self._ended = self._ended or n_done > 0
        return {"terminated": B[B_TERM], "truncated": B[B_TRUNC], "is_success": B[B_SUCCESS],
                "stability_class": K[K_CLASS], "cost": F[R_COST], "time": F[R_TIME],
                "support_forces": F[R_FORCE : R_FORCE + 4].T}

    def observations(self) -> np.ndarray:
        """(n, obs size) the observations of every crane now (as step() returns them)."""
        return self._observation()

    def _observation(self) -> np.ndarray:
        return self.engine.observations(self.np_random if self.engine.noise.std is not None else None)

    def _info(self, returns: tuple | None = None) -> dict[str, Any]:
        """The info dict of the cranes now, from the step's return records (given by step(), which has
        computed them already, else computed here); every entry is a fresh array (or a view of one)."""
        F, B, K, _ = self.engine.returns() if returns is None else returns
        info = vector_info(F, B, K)
        info.update(self._masks)  # read-only: every crane has every entry
        return info

    def render(self):
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from .render import CraneRenderer

            self._renderer = CraneRenderer(self.setup, title=None if self.spec is None else self.spec.id)
        r = self._renderer
        return tuple(r.frame(*self.engine.row(i)) for i in range(min(self.render_envs, self.num_envs)))

    def close_extras(self, **kwargs):
        self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    # --- helpers ---------------------------------------------------------------------------------
    def decode_observation(self, obs) -> dict[str, np.ndarray]:
        """Physical quantities (SI) from a batch of observations (see TruckCraneEnv)."""
        return decode_observation(obs, self.config)

    @property
    def operating_values(self) -> tuple[np.ndarray, np.ndarray]:
        """(u, u') (n, 6): theta1, theta2, eta1, eta2, eta3, eta4 of every crane and their rates."""
        return self.engine.U.copy(), self.engine.UD.copy()

    @property
    def episode_parameters(self) -> dict[str, np.ndarray]:
        """What reset drew for every crane (TruckCraneEnv.episode_parameters, one row per crane): load
        mass (n,) [kg], c_L (n,) [N m/rad], c_T (n,) [N/m], start and goal operating values (n, 6)."""
        if not self._has_reset:
            raise RuntimeError("call reset() first")
        return {k: v.copy() for k, v in self.engine.drawn.items()}

    @property
    def ended(self) -> np.ndarray:
        """(n,) the cranes whose episode has ended and that wait for their reset (``DISABLED``: until
        ``reset(options={"reset_mask": ...})``; ``NEXT_STEP``: until the next step)."""
        return self._autoreset.copy()

    @property
    def substeps_per_period(self) -> np.ndarray:
        """(n,) RK4 substeps per control period of each crane's current episode."""
        from .core import EP_NSUB

        return self.engine.EP[:, EP_NSUB].astype(np.int64)

    @property
    def weights(self) -> np.ndarray:
        """(n,) total weight of each crane with its load [N]."""
        from .core import EP_WEIGHT

        return self.engine.EP[:, EP_WEIGHT].copy()


def _rows_of(value, rows, n):
    """An option for the cranes being reset: a scalar, or one value per crane (shape (n,))."""
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        return v
    if v.shape != (n,):
        raise ValueError(f"a per-crane reset option must have shape ({n},), got {v.shape}")
    return v[rows]
