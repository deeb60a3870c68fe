"""The one environment core: n cranes of one setup as rows of one array, reset and stepped by the
compiled kernels.

:class:`CraneEngine` is what the single environment (a batch of one), the batched environment and the
manoeuvre-level environment stand on: one state array with one row per crane (layout
``core.S_*``: physics state, operating values, episode record, parameter vector, diagnostics, step
output, work array), one reset (:meth:`CraneEngine.reset_rows`: the setup's draw and the compiled
static start), one step (:meth:`CraneEngine.step`: the serial, parallel or block kernel by batch
size, the same results bit for bit), one action check (:func:`check_actions`), one observation
(with the sensor noise, :class:`ObservationNoise`) and one info (:mod:`crane_env.envs.info`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from gymnasium import spaces

from crane_env.physics import equations as eq
from crane_env.physics.equations import N_U, N_X
from crane_env.physics.validation import InputTypeError, float_array, number, show

from . import core as C
from .info import single_records, single_step_info
from .observation import observation_entries, observation_space
from .setup import BLOCK_MIN_CRANES, PARALLEL_MIN_CRANES, CraneSetup

#: largest observation-noise std (observation units: the entries are scaled to order one)
MAX_OBSERVATION_NOISE = 100.0
#: most cranes of one engine (about 1 kB of state each)
MAX_CRANES = 10**6


def action_space() -> spaces.Box:
    """The step-level action: joystick commands in [-1, 1] for theta1, theta2, eta1, eta2."""
    return spaces.Box(-1.0, 1.0, shape=(C.N_DRIVES,), dtype=np.float32)


def check_actions(action, n: int | None = None, *, finite: bool = True) -> np.ndarray:
    """float64 copy of the action(s) (shape (4,), or (n, 4) for n cranes); a one-line error on a wrong
    type or shape, NaN or inf.

    ``finite=False`` leaves NaN and inf to the caller: the step kernels check them themselves (numpy's
    check costs about as much as the rest of a one-crane step's Python)."""
    shape = (C.N_DRIVES,) if n is None else (n, C.N_DRIVES)
    if type(action) is np.ndarray and action.dtype.kind == "f" and action.shape == shape:  # the usual case
        a = action.astype(np.float64, order="C")  # a copy
        if not finite:
            return a
        if n is None:
            # NaN or inf make the sum NaN or inf (one Python sum of four floats: a third of what
            # numpy's isfinite().all() costs); a sum of finite values that overflows goes the long way
            x0, x1, x2, x3 = a.tolist()
            if math.isfinite(x0 + x1 + x2 + x3):
                return a
        elif np.isfinite(a).all():
            return a
    return _checked_actions(action, shape, finite, "numbers in [-1, 1]")


def _checked_actions(action, shape, finite: bool, what: str) -> np.ndarray:
    """The slow path of an action check (anything but a float array of the right shape)."""
    if isinstance(action, (str, bytes, Mapping)):
        raise InputTypeError(f"action must be {what} of shape {shape}, got {show(action)} "
                             f"({type(action).__name__})")
    try:
        raw = np.asarray(action)
    except (ValueError, TypeError):  # ragged
        raise InputTypeError(f"action must be {what} of shape {shape}, got a ragged sequence {show(action)}") from None
    if raw.dtype.kind not in "iuf":
        raise InputTypeError(f"action must be {what} of shape {shape}, got {show(action)} (dtype {raw.dtype})")
    a = np.array(raw, dtype=np.float64, order="C")  # one memory layout: one compiled kernel
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    if finite and not np.isfinite(a).all():
        raise ValueError(f"action contains NaN or inf: {show(action)}")
    return a


def observation_noise_std(value, observes_chart: bool = False, load_sway: bool = False) -> np.ndarray | None:
    """The ``observation_noise`` argument as a float32 std per observation entry, or None for no noise:
    a number >= 0 (the same std for every entry), one number per entry, or a mapping of entry names
    (:data:`~crane_env.envs.observation.OBSERVATION_LAYOUT`, and the load-moment indicator's
    :data:`~crane_env.envs.observation.LMI_LAYOUT` where the task observes it, the swing's with
    ``load_sway``) to a std for the entries of that name (others noise-free); in observation units."""
    entries = observation_entries(observes_chart, load_sway)
    size = sum(e.length for e in entries)
    if isinstance(value, Mapping):
        layout = {e.name: e for e in entries}
        unknown = sorted(set(map(str, value)) - set(layout))
        if unknown:
            raise ValueError(f"observation_noise: unknown observation entries {unknown}; allowed: {', '.join(layout)}")
        std = np.zeros(size)
        for name, v in value.items():
            e = layout[name]
            std[e.start : e.start + e.length] = number(f"observation_noise[{name!r}]", v, 0.0, MAX_OBSERVATION_NOISE)
        value = std
    std = float_array("observation_noise", value, 0.0, MAX_OBSERVATION_NOISE)
    if std.ndim not in (0, 1) or (std.ndim == 1 and std.shape != (size,)):
        raise ValueError(f"observation_noise must be a number or {size} numbers (one per observation entry), "
                         f"got shape {std.shape}")
    if not std.any():
        return None
    return np.broadcast_to(std, (size,)).astype(np.float32)


class ObservationNoise:
    """Sensor noise of an environment: Gaussian noise of ``std`` (:func:`observation_noise_std`) added
    to the observations it returns. The numbers come from a generator jumped off the environment's
    ``np_random`` (``bit_generator.jumped()``, made again whenever ``np_random`` is replaced, i.e. on
    ``reset(seed=...)``), so the noise is seeded by the environment's seed and never takes a number
    from ``np_random`` itself: the cranes, loads and goals drawn are the same with and without noise."""

    def __init__(self, value, observes_chart: bool = False, load_sway: bool = False):
        self.std = observation_noise_std(value, observes_chart, load_sway)
        space = observation_space(observes_chart, load_sway)
        self._low, self._high = space.low, space.high
        self._source = None
        self._rng: np.random.Generator | None = None

    def __call__(self, obs: np.ndarray, np_random: np.random.Generator) -> np.ndarray:
        """``obs`` (a fresh copy, one row or a batch) with the noise added in place and clipped to the
        observation space; unchanged without noise."""
        if self.std is None:
            return obs
        if self._rng is None or np_random is not self._source:
            self._source = np_random
            self._rng = np.random.Generator(np_random.bit_generator.jumped())
        obs += self._rng.standard_normal(obs.shape, dtype=np.float32) * self.std
        return np.clip(obs, self._low, self._high, out=obs)


def _rows(start: int, stop: int, doc: str) -> property:
    """A view of columns start:stop of every crane's row of the engine's state."""
    return property(lambda self: self.S[:, start:stop], doc=doc)


class CraneEngine:
    """``n`` cranes of ``setup`` (module doc). ``observation_noise``: :class:`ObservationNoise`'s argument."""

    def __init__(self, setup: CraneSetup, n: int, observation_noise=0.0):
        n = number("num_envs", n, 1, MAX_CRANES, integer=True)
        self.setup = setup
        self.n = n
        self.noise = ObservationNoise(observation_noise, setup.task_type.observes_chart, setup.load_sway)
        self.S = np.zeros((n, C.S_SIZE + C.WORK_SIZE))
        self.OBS = np.zeros((n, setup.observation_size), dtype=np.float32)
        #: what reset drew for each crane (episode_parameters)
        self.drawn = {"load_mass": np.zeros(n), "bearing_rigidity": np.zeros(n), "ground_stiffness": np.zeros(n),
                      "u_start": np.zeros((n, N_U)), "u_goal": np.zeros((n, N_U)), "yield_support": np.full(n, -1.0),
                      "yield_onset": np.zeros(n), "yield_duration": np.zeros(n), "yield_fraction": np.ones(n)}
        self._cfg, self._cap, self._chart = setup.cfg, setup.cap, setup.chart_array
        # parallel for large batches (a small one would wait for threads more than it gains); blocks of
        # cranes integrated together for larger ones (one scratch per thread)
        self._block_scratch = None
        # (with the load on its rope the blocks are no faster than crane by crane: the swing angles'
        # cosines and sines are libm calls in the stage's loop, which keep it from vectorising)
        big = "parallel" if setup.load_sway else "blocks"
        self.kernel = big if n >= BLOCK_MIN_CRANES else "parallel" if n >= PARALLEL_MIN_CRANES else "serial"
        self.all = np.ones(n, dtype=np.bool_)
        self.all.flags.writeable = False
        # the return records of step_one (the first crane alone): one column each, kept
        self._F1, self._B1, self._K1 = single_records()

    #: the step kernels (the same results bit for bit; ``kernel`` chooses by the batch size)
    KERNELS = ("serial", "parallel", "blocks")

    @property
    def kernel(self) -> str:
        """The step kernel: ``"serial"`` (one thread), ``"parallel"`` (a ``prange`` over cranes) or
        ``"blocks"`` (a ``prange`` over blocks of cranes integrated together); settable."""
        return self._kernel_name

    @kernel.setter
    def kernel(self, name: str) -> None:
        if name not in self.KERNELS:
            raise ValueError(f"kernel = {name!r}; allowed: {', '.join(self.KERNELS)}")
        self._kernel_name = name
        self._kernel = C.step_many_serial if name == "serial" else C.step_many
        if name == "blocks" and self._block_scratch is None:
            self._block_scratch = C.make_block_scratch(self.setup.load_sway)
        elif name != "blocks":
            self._block_scratch = None

    # --- reset and step ------------------------------------------------------------------------
    def reset_rows(self, rng: np.random.Generator, rows: np.ndarray, options: dict) -> None:
        """Draw new episodes for the cranes ``rows`` from ``rng`` (``options``: checked reset options
        of those rows, :meth:`CraneSetup.check_options`) and set them at rest in their static start."""
        k = rows.size
        if k == 0:
            return
        P = np.empty((k, eq.P_SIZE))
        X = np.empty((k, N_X))
        EP = np.empty((k, C.EP_SIZE))
        U = np.empty((k, N_U))
        UD = np.empty((k, N_U))
        draws = self.setup.new_episodes(rng, k, options, P, X, EP, U, UD)
        for key, value in (("load_mass", draws.load), ("bearing_rigidity", draws.c_L),
                           ("ground_stiffness", draws.c_T), ("u_start", draws.u_start), ("u_goal", draws.u_goal),
                           ("yield_support", draws.soil[:, 0]), ("yield_onset", draws.soil[:, 1]),
                           ("yield_duration", draws.soil[:, 2]), ("yield_fraction", draws.soil[:, 3])):
            self.drawn[key][rows] = value
        self.set_rows(rows, P, X, EP, U, UD)

    def set_rows(self, rows: np.ndarray, P, X, EP, U, UD) -> None:
        """Put cranes ``rows`` in the given parameter vectors, states, episode records, operating values
        and rates and observe them at rest."""
        S = self.S
        S[rows, C.S_P : C.S_DIAG], S[rows, C.S_X : C.S_X + N_X], S[rows, C.S_EP : C.S_P] = P, X, EP
        S[rows, C.S_X + N_X : C.S_U] = 0.0  # the load hangs still and plumb at the start (load_sway)
        S[rows, C.S_U : C.S_UD], S[rows, C.S_UD : C.S_EP] = U, UD
        C.observe_start_rows(self.S, self._cfg, self._cap, self._chart, self.OBS, np.asarray(rows, np.int64))

    def step(self, a: np.ndarray, active: np.ndarray, actions=None) -> tuple:
        """One control period of the cranes with ``active`` for the float64 actions ``a`` (n, 4) (checked
        by :func:`check_actions`, NaN and inf left to the kernel; ``actions`` as given, for the error
        message). Returns the step's return records (F, B, K, number done; :mod:`crane_env.envs.info`);
        NaN or inf raise ValueError and no crane is stepped."""
        if self._block_scratch is None:
            ret = self._kernel(self.S, a, self._cfg, self._cap, self._chart, self.OBS, active)
        else:
            blocks = C.step_many_blocks_sway if self.setup.load_sway else C.step_many_blocks
            ret = blocks(self.S, a, self._cfg, self._cap, self._chart, self.OBS, active, self._block_scratch)
        if ret[3] < 0:
            raise ValueError(f"action contains NaN or inf: {show(a if actions is None else actions)}")
        return ret

    def step_one(self, a: np.ndarray) -> dict:
        """One control period of the first crane alone (the single environment) for the checked, finite
        float64 action ``a`` (4,); returns its info (:func:`~crane_env.envs.info.single_info`: Python
        scalars, fresh arrays) with the reward and the terminated and truncated flags under the keys
        ``"reward"``, ``"terminated"``, ``"truncated"`` first."""
        F, B, K = self._F1, self._B1, self._K1
        C.step_one(self.S, a, self._cfg, self._cap, self._chart, self.OBS, F, B, K)
        return single_step_info(F, B, K)

    def returns(self) -> tuple:
        """The return records (F, B, K, number done) of the cranes as they are now."""
        return C.returns_of(self.S, self.setup.config.dt)

    def observations(self, rng: np.random.Generator | None) -> np.ndarray:
        """(n, observation size) a fresh copy of the observations, with the sensor noise (drawn from a
        generator jumped off ``rng``)."""
        if self.noise.std is None:
            return self.OBS.copy()
        return self.noise(self.OBS.copy(), rng)

    # --- views of the state rows (layout core.S_*) ---------------------------------------------
    X = _rows(C.S_X, C.S_X + N_X, "(n, N_X) physics state: d0..d3, xi4 and their rates")
    SWING = _rows(C.S_X + N_X, C.S_U, "(n, 4) the load's swing on its rope: phi_t, phi_r [rad] and their rates "
                                      "(load_sway; zero on the hook)")
    U = _rows(C.S_U, C.S_UD, "(n, N_U) operating values theta1, theta2, eta1, eta2, eta3, eta4")
    UD = _rows(C.S_UD, C.S_EP, "(n, N_U) their rates")
    EP = _rows(C.S_EP, C.S_P, "(n, EP_SIZE) episode records (layout core.EP_*)")
    P = _rows(C.S_P, C.S_DIAG, "(n, P_SIZE) parameter vectors (layout physics.equations.P_*)")
    DIAG = _rows(C.S_DIAG, C.S_OUT, "(n, DIAG_SIZE) the last period's diagnostics (layout physics.integrators.D_*)")
    OUT = _rows(C.S_OUT, C.S_SIZE, "(n, O_SIZE) the last period's step output (layout core.O_*)")

    def row(self, i: int) -> tuple:
        """(x, u, u', episode record, P, diagnostics, observation, step output) of crane i (views), what the
        renderer draws."""
        s = self.S[i]
        return (s[C.S_X : C.S_U], s[C.S_U : C.S_UD], s[C.S_UD : C.S_EP], s[C.S_EP : C.S_P], s[C.S_P : C.S_DIAG],
                s[C.S_DIAG : C.S_OUT], self.OBS[i], s[C.S_OUT : C.S_SIZE])

    def __getstate__(self):
        return self.__dict__.copy()

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.all.flags.writeable = False
        if self._block_scratch is not None:  # in a new process: the block kernel compiled vectorised first
            self._block_scratch = C.make_block_scratch(self.setup.load_sway)
