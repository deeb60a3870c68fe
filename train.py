"""Train a Stable-Baselines3 policy on a crane_env task, on the CPU.

    python train.py --env TruckCrane/Slew-v0 --algo ppo --timesteps 300000 --seed 0 --out runs/ppo
    python train.py --resume runs/ppo          # continue an interrupted run to its step count

Hyperparameters come from ``agents/hyperparams/<algo>.yml`` (RL Baselines3 Zoo format, keyed by
environment id) or ``--config FILE``; command-line values override them. Everything a run needs
to be reproduced or resumed is written into ``--out``:

    config.yml               the exact configuration used (hyperparameters, seed, versions)
    model.zip                the final model
    vecnormalize.pkl         VecNormalize statistics (when normalize is on)
    checkpoints/             periodic checkpoints (written atomically) and latest.json
    best_model/              the best model of the periodic evaluation (+ its VecNormalize)
    tb/                      TensorBoard logs
    eval/                    evaluation history (evaluations.npz)
    pretrained/              the policy right after behaviour cloning (when the config has pretrain)
    pretrain.json            behaviour-cloning statistics (demonstrator and DAgger rounds)

A config may warm-start the policy by behaviour cloning (``pretrain:``, a crane_env extension of the
Zoo format, see ``agents/pretrain.py``): the policy first copies a demonstrator with DAgger, then
the algorithm trains it on the environment's reward. The cloning counts as training time.

Bad input (unknown environment or algorithm, unreadable or malformed config, an output folder that
holds a different run) ends with a one-line error and exit status 2; nothing is overwritten.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import platform
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

ALGOS = ("ppo", "sac", "td3", "tqc")
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "agents" / "hyperparams"
#: Zoo keys this script understands; anything else in the config is passed to the algorithm.
ZOO_KEYS = {"n_timesteps", "policy", "normalize", "n_envs", "policy_kwargs", "env_wrapper",
            "vec_env", "frame_stack", "callback", "env_kwargs", "pretrain"}


#: the periodic evaluation's episodes are seeded from the run's seed plus this (evaluate.py uses 0..N)
EVAL_SEED_OFFSET = 10_000


class UserError(Exception):
    """A problem with the user's input: printed as one line, exit status 2."""


@dataclass
class RunConfig:
    """Everything that defines a run (stored as DIR/config.yml)."""

    env_id: str
    algo: str
    seed: int
    total_timesteps: int
    n_envs: int
    policy: str
    normalize: dict[str, Any] | None
    policy_kwargs: dict[str, Any]
    algo_kwargs: dict[str, Any]
    vec_env: str  # "batched" (crane_env's compiled batch) or "dummy" (SB3 DummyVecEnv)
    eval_freq: int
    eval_episodes: int
    checkpoint_freq: int
    threads: int
    hyperparams_source: str
    versions: dict[str, str] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)  # Zoo's env_kwargs: the env's arguments
    pretrain: dict[str, Any] | None = None  # behaviour cloning before training (agents.pretrain)

    def identity(self) -> dict[str, Any]:
        """The fields that make two runs the same run (not versions or thread counts)."""
        d = asdict(self)
        for k in ("versions", "threads", "hyperparams_source"):
            d.pop(k)
        return d


# ------------------------------------------------------------------------------------------------
# configuration
# ------------------------------------------------------------------------------------------------
def _parse_kwargs_string(text: str, what: str) -> dict[str, Any]:
    """Zoo writes policy_kwargs as a Python expression, e.g. "dict(net_arch=[64, 64])".

    Parsed without eval: dict(...) calls, literals, and torch.nn activations by name.
    """
    import torch.nn as nn

    def conv(node):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
            if node.args:
                raise UserError(f"{what}: dict() takes keyword arguments only")
            return {kw.arg: conv(kw.value) for kw in node.keywords}
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "nn":
            if not hasattr(nn, node.attr):
                raise UserError(f"{what}: torch.nn has no {node.attr!r}")
            return getattr(nn, node.attr)
        if isinstance(node, ast.Dict):
            return {conv(k): conv(v) for k, v in zip(node.keys, node.values, strict=True)}
        if isinstance(node, (ast.List, ast.Tuple)):
            return [conv(e) for e in node.elts]
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -conv(node.operand)
        raise UserError(f"{what}: unsupported expression {ast.unparse(node)!r}")

    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as e:
        raise UserError(f"{what}: not a valid expression: {text!r} ({e.msg})") from None
    value = conv(tree.body)
    if not isinstance(value, dict):
        raise UserError(f"{what}: expected a dict, got {text!r}")
    return value


def load_hyperparams(path: Path, env_id: str) -> dict[str, Any]:
    """The hyperparameters for env_id from a Zoo-format YAML file."""
    try:
        text = path.read_text()
    except OSError as e:
        raise UserError(f"cannot read config {path}: {e.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise UserError(f"config {path} is not valid YAML: {str(e).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise UserError(f"config {path} must map environment ids to hyperparameters")
    if env_id not in data:
        known = ", ".join(sorted(map(str, data))) or "none"
        raise UserError(f"config {path} has no entry for {env_id!r} (entries: {known})")
    hp = data[env_id]
    if not isinstance(hp, dict):
        raise UserError(f"config {path}: the entry for {env_id!r} must be a mapping")
    return dict(hp)


def _check_keys(algo_kwargs: dict[str, Any], algo_cls, source: str) -> None:
    import inspect

    allowed = set(inspect.signature(algo_cls.__init__).parameters) - {
        "self", "policy", "env", "policy_kwargs", "seed", "device", "tensorboard_log", "verbose",
        "_init_setup_model"}
    unknown = sorted(set(algo_kwargs) - allowed)
    if unknown:
        raise UserError(f"{source}: unknown hyperparameter(s) for {algo_cls.__name__}: {', '.join(unknown)}")


def algo_class(algo: str):
    if algo == "ppo":
        from stable_baselines3 import PPO

        return PPO
    if algo == "sac":
        from stable_baselines3 import SAC

        return SAC
    if algo == "td3":
        from stable_baselines3 import TD3

        return TD3
    if algo == "tqc":
        try:
            from sb3_contrib import TQC
        except ImportError:
            raise UserError("--algo tqc needs sb3-contrib (pip install sb3-contrib)") from None
        return TQC
    raise UserError(f"unknown algorithm {algo!r}; allowed: {', '.join(ALGOS)}")


def _linear_schedule(text: str, what: str):
    """Zoo's "lin_3e-4" learning-rate schedules."""
    try:
        start = float(text.split("_", 1)[1])
    except (IndexError, ValueError):
        raise UserError(f"{what}: cannot read schedule {text!r} (expected e.g. 'lin_3e-4')") from None

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * start

    return schedule


def build_config(args) -> RunConfig:
    import gymnasium as gym

    import crane_env  # noqa: F401  (registers the environments)

    if args.env not in gym.registry:
        ours = sorted(k for k in gym.registry if k.startswith("TruckCrane/"))
        raise UserError(f"unknown environment id {args.env!r}; crane_env provides: {', '.join(ours)}")
    algo = args.algo.lower()
    cls = algo_class(algo)
    cfg_path = Path(args.config) if args.config else HYPERPARAMS_DIR / f"{algo}.yml"
    hp = load_hyperparams(cfg_path, args.env)
    source = str(cfg_path)
    n_timesteps = args.timesteps if args.timesteps is not None else hp.get("n_timesteps")
    if n_timesteps is None:
        raise UserError(f"{source}: no n_timesteps for {args.env!r} and no --timesteps given")
    try:
        n_timesteps = int(float(n_timesteps))
    except (TypeError, ValueError):
        raise UserError(f"{source}: n_timesteps must be a number, got {n_timesteps!r}") from None
    if n_timesteps <= 0:
        raise UserError(f"--timesteps must be positive, got {n_timesteps}")
    n_envs = args.n_envs if args.n_envs is not None else int(hp.get("n_envs", 1))
    if n_envs < 1:
        raise UserError(f"--n-envs must be >= 1, got {n_envs}")
    normalize = hp.get("normalize", False)
    if isinstance(normalize, str):
        normalize = _parse_kwargs_string(normalize, f"{source}: normalize")
    elif normalize is True:
        normalize = {}
    elif normalize is False or normalize is None:
        normalize = None
    elif not isinstance(normalize, dict):
        raise UserError(f"{source}: normalize must be true/false or a mapping")
    pk = hp.get("policy_kwargs", {}) or {}
    if isinstance(pk, str):
        pk = _parse_kwargs_string(pk, f"{source}: policy_kwargs")
    if not isinstance(pk, dict):
        raise UserError(f"{source}: policy_kwargs must be a mapping")
    algo_kwargs = {k: v for k, v in hp.items() if k not in ZOO_KEYS}
    _check_keys(algo_kwargs, cls, source)
    env_kwargs = hp.get("env_kwargs", {}) or {}
    if isinstance(env_kwargs, str):
        env_kwargs = _parse_kwargs_string(env_kwargs, f"{source}: env_kwargs")
    if not isinstance(env_kwargs, dict):
        raise UserError(f"{source}: env_kwargs must be a mapping")
    try:
        env = gym.make(args.env, **env_kwargs)
    except (TypeError, ValueError) as e:
        raise UserError(f"{source}: env_kwargs not accepted by {args.env}: {e}") from None
    try:
        pretrain = _pretrain_config(hp.get("pretrain"), algo, source, env)
    finally:
        env.close()
    vec_env = hp.get("vec_env", "batched")
    if vec_env not in ("batched", "dummy"):
        raise UserError(f"{source}: vec_env must be 'batched' or 'dummy', got {vec_env!r}")
    return RunConfig(
        env_id=args.env, algo=algo, seed=int(args.seed), total_timesteps=n_timesteps, n_envs=n_envs,
        policy=str(hp.get("policy", "MlpPolicy")), normalize=normalize, policy_kwargs=_serialisable(pk),
        algo_kwargs=algo_kwargs, env_kwargs=env_kwargs, vec_env=vec_env, eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes, checkpoint_freq=args.checkpoint_freq, threads=args.threads,
        hyperparams_source=source, versions=_versions(), pretrain=pretrain,
    )


def _pretrain_config(value, algo: str, source: str, env) -> dict[str, Any] | None:
    """The validated ``pretrain`` entry of a config (a mapping or a dict(...) string), or None; the
    demonstrator is built once on ``env`` so that a bad one fails before anything is written."""
    from agents.pretrain import SUPPORTED_ALGOS, PretrainConfig

    if value is None or value is False:
        return None
    if isinstance(value, str):
        value = _parse_kwargs_string(value, f"{source}: pretrain")
    if algo not in SUPPORTED_ALGOS:
        raise UserError(f"{source}: pretrain (behaviour cloning) is supported for {', '.join(SUPPORTED_ALGOS)}, "
                        f"not {algo}")
    try:
        pc = PretrainConfig.from_mapping(value)
        pc.make_expert(env)
    except (TypeError, ValueError) as e:
        raise UserError(f"{source}: {e}") from None
    return pc.to_dict()


def _serialisable(pk: dict[str, Any]) -> dict[str, Any]:
    """policy_kwargs with torch.nn classes stored by name (config.yml stays plain YAML)."""
    out = {}
    for k, v in pk.items():
        out[k] = f"nn.{v.__name__}" if isinstance(v, type) else v
    return out


def _policy_kwargs(pk: dict[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    return {k: getattr(nn, v[3:]) if isinstance(v, str) and v.startswith("nn.") else v for k, v in pk.items()}


def _versions() -> dict[str, str]:
    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    import crane_env

    versions = {"python": platform.python_version(), "crane_env": crane_env.__version__,
                "stable_baselines3": stable_baselines3.__version__, "gymnasium": gymnasium.__version__,
                "torch": torch.__version__, "numpy": numpy.__version__}
    return {k: str(v) for k, v in versions.items()}  # torch's version is a str subclass


# ------------------------------------------------------------------------------------------------
# output folder
# ------------------------------------------------------------------------------------------------
def atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def prepare_out_dir(out: Path, cfg: RunConfig) -> None:
    """Create DIR, or accept it if empty; refuse a folder that holds anything else."""
    if out.exists():
        if not out.is_dir():
            raise UserError(f"--out {out} exists and is not a folder")
        if any(out.iterdir()):
            cfg_file = out / "config.yml"
            if cfg_file.exists():
                try:
                    old = yaml.safe_load(cfg_file.read_text())
                except yaml.YAMLError:
                    old = None
                if isinstance(old, dict) and _identity(old) == cfg.identity():
                    raise UserError(f"--out {out} already holds this run; continue it with --resume {out}")
                raise UserError(f"--out {out} holds a different run (see {cfg_file}); choose another folder")
            raise UserError(f"--out {out} is not empty and holds no crane_env run; choose another folder")
    text = yaml.safe_dump(asdict(cfg), sort_keys=False)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.yml", text)


def _identity(d: dict[str, Any]) -> dict[str, Any]:
    d = dict(d)
    for k in ("versions", "threads", "hyperparams_source"):
        d.pop(k, None)
    return d


def read_run_config(run_dir: Path) -> RunConfig:
    cfg_file = run_dir / "config.yml"
    try:
        data = yaml.safe_load(cfg_file.read_text())
    except OSError:
        raise UserError(f"--resume {run_dir}: no readable config.yml (is this a train.py output folder?)") from None
    except yaml.YAMLError as e:
        raise UserError(f"--resume {run_dir}: config.yml is not valid YAML ({str(e).splitlines()[0]})") from None
    try:
        return RunConfig(**data)
    except TypeError as e:
        raise UserError(f"--resume {run_dir}: config.yml does not describe a run ({e})") from None


# ------------------------------------------------------------------------------------------------
# environments and callbacks
# ------------------------------------------------------------------------------------------------
def make_vec_env(cfg: RunConfig, n_envs: int, seed: int):
    """An SB3 VecEnv: crane_env's compiled batch where available, else DummyVecEnv."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    if cfg.vec_env == "batched":
        try:
            from crane_env.envs.sb3 import make_sb3_vec_env
        except ImportError:
            make_sb3_vec_env = None
        if make_sb3_vec_env is not None:
            return make_sb3_vec_env(cfg.env_id, n_envs=n_envs, seed=seed, **cfg.env_kwargs)
    # VecMonitor like the batched path, so that train and eval envs have the same wrapper stack
    # (SB3's sync_envs_normalization walks both in step)
    venv = DummyVecEnv([lambda: gym.make(cfg.env_id, **cfg.env_kwargs) for _ in range(n_envs)])
    venv.seed(seed)
    return VecMonitor(venv)


def _callbacks(cfg: RunConfig, out: Path, eval_env, prior_seconds: float = 0.0):
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback

    class AtomicCheckpoint(BaseCallback):
        """Every ``freq`` environment steps: model + VecNormalize into checkpoints/, each file
        written to a temporary name first and renamed, then latest.json pointing at them."""

        def __init__(self, freq: int):
            super().__init__()
            self.freq = freq
            self.last = 0

        def _on_training_start(self) -> None:
            # a resumed run keeps the checkpoint grid of the interrupted one
            self.last = self.model.num_timesteps - self.model.num_timesteps % self.freq
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps - self.last >= self.freq:
                self.last = self.num_timesteps
                save_checkpoint(self.model, out, self.num_timesteps,
                                prior_seconds + time.perf_counter() - self.t0)
            return True

    cbs = [AtomicCheckpoint(max(cfg.checkpoint_freq, 1))]
    if cfg.pretrain and cfg.pretrain.get("value_warmup_rollouts", 0) > 0:
        from agents.pretrain import value_warmup_callback

        cbs.append(value_warmup_callback(int(cfg.pretrain["value_warmup_rollouts"])))

    class EvalFromStart(EvalCallback):
        """SB3's EvalCallback on the same episodes every time (the evaluation env is reseeded before
        each evaluation, so the best model is chosen on a fixed validation set, whose seeds are
        disjoint from evaluate.py's 0..N), plus an evaluation before the first step of a fresh run
        that starts from a pretrained policy: the cloned policy is a candidate for the best model."""

        def _on_training_start(self) -> None:
            super()._on_training_start()
            if cfg.pretrain and self.model.num_timesteps == 0:
                self._on_step()

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.seed(cfg.seed + EVAL_SEED_OFFSET)
            return super()._on_step()

    if cfg.eval_freq > 0:
        cbs.append(EvalFromStart(eval_env, n_eval_episodes=cfg.eval_episodes,
                                 eval_freq=max(cfg.eval_freq // cfg.n_envs, 1),
                                 best_model_save_path=str(out / "best_model"), log_path=str(out / "eval"),
                                 deterministic=True, verbose=0, callback_on_new_best=_SaveNormOnBest(out)))
    return CallbackList(cbs)


def _SaveNormOnBest(out: Path):  # noqa: N802 (a factory of a callback class instance)
    from stable_baselines3.common.callbacks import BaseCallback

    class SaveNorm(BaseCallback):
        def _on_step(self) -> bool:
            venv = self.model.get_vec_normalize_env()
            if venv is not None:
                (out / "best_model").mkdir(exist_ok=True)
                _atomic_save(lambda p: venv.save(p), out / "best_model" / "vecnormalize.pkl")
            return True

    return SaveNorm()


def _atomic_save(save, path: Path) -> None:
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    save(str(tmp))
    written = tmp if tmp.exists() else tmp.with_name(tmp.name + ".zip")  # SB3 may append .zip
    os.replace(written, path)


def save_checkpoint(model, out: Path, steps: int, train_seconds: float) -> None:
    """Model and VecNormalize statistics into checkpoints/, then latest.json pointing at them
    (with the training time so far, so that a resumed run can report its total)."""
    ck = out / "checkpoints"
    ck.mkdir(exist_ok=True)
    name = f"model_{steps}_steps.zip"
    _atomic_save(lambda p: model.save(p), ck / name)
    norm = None
    venv = model.get_vec_normalize_env()
    if venv is not None:
        norm = f"vecnormalize_{steps}_steps.pkl"
        _atomic_save(lambda p: venv.save(p), ck / norm)
    atomic_write_text(ck / "latest.json", json.dumps({"steps": steps, "model": name, "vecnormalize": norm,
                                                      "train_seconds": train_seconds}))


def _wrap_normalize(venv, cfg: RunConfig, training: bool, stats: Path | None = None):
    from stable_baselines3.common.vec_env import VecNormalize

    if cfg.normalize is None:
        return venv
    if stats is not None:
        v = VecNormalize.load(str(stats), venv)
        v.training = training
        v.norm_reward = v.norm_reward and training
        return v
    kwargs = dict(cfg.normalize)
    if not training:
        kwargs["norm_reward"] = False
    v = VecNormalize(venv, **kwargs)
    v.training = training
    return v


# ------------------------------------------------------------------------------------------------
# main
# ------------------------------------------------------------------------------------------------
def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="train.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="TruckCrane/Slew-v0", help="Gymnasium id (default %(default)s)")
    p.add_argument("--algo", default="ppo", help=f"one of {', '.join(ALGOS)} (default %(default)s)")
    p.add_argument("--timesteps", type=int, help="environment steps (default: n_timesteps of the config)")
    p.add_argument("--seed", type=int, default=0, help="seed of the run (default %(default)s)")
    p.add_argument("--out", help="output folder (must be new or empty)")
    p.add_argument("--n-envs", type=int, help="parallel environments (default: n_envs of the config)")
    p.add_argument("--config", help="Zoo-format hyperparameter YAML (default agents/hyperparams/<algo>.yml)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its latest checkpoint")
    p.add_argument("--eval-freq", type=int, default=100_000, help="steps between evaluations (0: none)")
    p.add_argument("--eval-episodes", type=int, default=1000,
                   help="episodes per evaluation, the same ones every time (default %(default)s)")
    p.add_argument("--checkpoint-freq", type=int, default=50_000, help="steps between checkpoints")
    p.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1),
                   help="torch CPU threads (default %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    if args.resume is None and args.out is None:
        p.error("--out DIR is required (or --resume DIR)")
    if args.threads < 1:
        p.error("--threads must be >= 1")
    return args


def pretrain(model, cfg: RunConfig, out: Path, progress: bool) -> float:
    """Behaviour cloning (``cfg.pretrain``) into a fresh model; saves pretrained/, pretrain.json and a
    checkpoint at step 0 (so that --resume never repeats it). Returns the seconds it took."""
    import gymnasium as gym

    from agents.pretrain import PretrainConfig, behaviour_clone

    pc = PretrainConfig.from_mapping(cfg.pretrain)  # validated, demonstrator included, by build_config
    env = gym.make(cfg.env_id, **cfg.env_kwargs)
    stats = behaviour_clone(model, pc.make_expert(env), pc, progress=progress)
    env.close()
    (out / "pretrained").mkdir(exist_ok=True)
    _atomic_save(lambda p: model.save(p), out / "pretrained" / "model.zip")
    if model.get_vec_normalize_env() is not None:
        _atomic_save(lambda p: model.get_vec_normalize_env().save(p), out / "pretrained" / "vecnormalize.pkl")
    atomic_write_text(out / "pretrain.json", json.dumps(stats, indent=1))
    save_checkpoint(model, out, 0, stats["seconds"])
    last = stats["rounds"][-1]
    print(f"behaviour cloning: {last['samples']} samples in {stats['seconds']:.0f} s; learner before the last "
          f"refit: success {last['success_rate']:.0%}, tip-over {last['tip_rate']:.0%}", file=sys.stderr)
    return float(stats["seconds"])


def train(args) -> Path:
    import torch

    torch.set_num_threads(args.threads)
    from stable_baselines3.common.vec_env import sync_envs_normalization  # noqa: F401

    if args.resume:
        out = Path(args.resume)
        cfg = read_run_config(out)
        latest = out / "checkpoints" / "latest.json"
        try:
            ck = json.loads(latest.read_text())
        except (OSError, ValueError):
            raise UserError(f"--resume {out}: no checkpoint to resume from (checkpoints/latest.json)") from None
        if ck["steps"] >= cfg.total_timesteps and (out / "model.zip").exists():
            raise UserError(f"--resume {out}: the run has finished ({ck['steps']} of {cfg.total_timesteps} steps)")
    else:
        cfg = build_config(args)
        out = Path(args.out)
        prepare_out_dir(out, cfg)
        ck = None

    cls = algo_class(cfg.algo)
    pretrain_seconds = 0.0
    norm_stats = out / "checkpoints" / ck["vecnormalize"] if ck and ck.get("vecnormalize") else None
    venv = _wrap_normalize(make_vec_env(cfg, cfg.n_envs, cfg.seed), cfg, training=True, stats=norm_stats)
    eval_env = None
    if cfg.eval_freq > 0:
        # the evaluation episodes run side by side in one compiled batch (one policy call per step
        # for up to 64 cranes: 1,000 episodes take about 3 s)
        n_eval = max(1, min(cfg.eval_episodes, 64))
        eval_env = _wrap_normalize(make_vec_env(cfg, n_eval, cfg.seed + EVAL_SEED_OFFSET), cfg, training=False)
    kwargs = dict(cfg.algo_kwargs)
    for key in ("learning_rate", "clip_range"):
        if isinstance(kwargs.get(key), str) and kwargs[key].startswith("lin_"):
            kwargs[key] = _linear_schedule(kwargs[key], key)
    if ck is None:
        try:
            model = cls(cfg.policy, venv, seed=cfg.seed, device="cpu", tensorboard_log=str(out / "tb"),
                        policy_kwargs=_policy_kwargs(cfg.policy_kwargs), verbose=0, **kwargs)
        except (TypeError, ValueError, KeyError, AssertionError) as e:
            raise UserError(f"{cfg.hyperparams_source}: invalid hyperparameters for {cfg.algo}: {e}") from None
        remaining = cfg.total_timesteps
        reset = True
        if cfg.pretrain:
            pretrain_seconds = pretrain(model, cfg, out, progress=not args.no_progress)
    else:
        model = cls.load(str(out / "checkpoints" / ck["model"]), env=venv, device="cpu",
                         tensorboard_log=str(out / "tb"))
        remaining = cfg.total_timesteps - model.num_timesteps
        reset = False
        print(f"resuming {out} at {model.num_timesteps} of {cfg.total_timesteps} steps", file=sys.stderr)
    prior = float(ck.get("train_seconds", 0.0)) if ck else pretrain_seconds
    t0 = time.perf_counter()
    model.learn(total_timesteps=remaining, callback=_callbacks(cfg, out, eval_env, prior),
                progress_bar=not args.no_progress, reset_num_timesteps=reset, tb_log_name=cfg.algo)
    elapsed = time.perf_counter() - t0
    _atomic_save(lambda p: model.save(p), out / "model.zip")
    if model.get_vec_normalize_env() is not None:
        _atomic_save(lambda p: model.get_vec_normalize_env().save(p), out / "vecnormalize.pkl")
    save_checkpoint(model, out, model.num_timesteps, prior + elapsed)
    # train_seconds: this process; train_seconds_total: the whole run, interruptions included
    summary = {"out": str(out), "timesteps": int(model.num_timesteps), "train_seconds": elapsed,
               "train_seconds_total": prior + elapsed}
    atomic_write_text(out / "train_summary.json", json.dumps(summary))
    print(json.dumps(summary))
    venv.close()
    if eval_env is not None:
        eval_env.close()
    return out


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        train(args)
    except UserError as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
