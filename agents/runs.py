"""Training runs: the run configuration, Zoo-format hyperparameter files, and the run-folder
protocol (config, checkpoints, final model) that ``train.py`` writes and ``evaluate.py`` reads.

A run folder holds config.yml, model.zip and vecnormalize.pkl, checkpoints/ (with latest.json),
best_model/, tb/, eval/, pretrained/, pretrain.json and train_summary.json (each entry is
described in ``python train.py --help``; :data:`RUN_ENTRIES` lists them).

A run has *started* once ``checkpoints/latest.json`` exists; a folder with only the config (or
other leftovers of an attempt that failed or was interrupted before its first checkpoint) is an
unstarted run, which the same command starts afresh.
"""

from __future__ import annotations

import ast
import inspect
import json
import math
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .io import UserError, atomic_save, atomic_write_text, check_out_dir

ALGOS = ("ppo", "sac", "td3", "tqc")
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: Zoo keys understood here; anything else in the config is passed to the algorithm.
ZOO_KEYS = {"n_timesteps", "policy", "normalize", "n_envs", "policy_kwargs", "vec_env", "callback", "env_kwargs",
            "vec_env_wrapper"}
#: Zoo keys that train.py does not apply (refused rather than ignored: the run would differ from the Zoo's)
#: (env_wrapper wraps single environments: the compiled batch has none; vec_env_wrapper is applied)
ZOO_KEYS_NOT_HERE = ("env_wrapper", "frame_stack", "monitor_kwargs")
#: the class behind a config's behaviour-cloning warm start (``callback:`` entry, agents.callbacks)
BEHAVIOUR_CLONING = "agents.callbacks.BehaviourCloning"
#: the periodic evaluation's episodes are seeded from the run's seed plus this (evaluate.py uses 0..N)
EVAL_SEED_OFFSET = 10_000
#: the most parallel environments a run may ask for (each crane holds a few kB of compiled state)
MAX_ENVS = 4096
CONFIG = "config.yml"
LATEST = Path("checkpoints") / "latest.json"
#: what a run writes, removed when an unstarted run is started afresh
RUN_ENTRIES = ("config.yml", "model.zip", "vecnormalize.pkl", "checkpoints", "best_model", "tb", "eval",
               "pretrained", "pretrain.json", "train_summary.json", "safety_totals.json")
#: fields of RunConfig that do not make two runs different
NOT_IDENTITY = ("versions", "threads", "hyperparams_source")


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
    #: the config's Zoo ``callback:`` entry as a list of {class name: keyword arguments} (None: none);
    #: ``pretrain`` holds the checked settings of its BehaviourCloning item
    callback: list[dict[str, Any]] | None = None
    #: the config's Zoo ``vec_env_wrapper:`` entry as a list of {class name: keyword arguments} (None:
    #: none), applied in order around the monitored VecEnv, inside VecNormalize, as rl_zoo3 applies it
    vec_env_wrapper: list[dict[str, Any]] | None = None

    def identity(self) -> dict[str, Any]:
        """The fields that make two runs the same run (not versions or thread counts)."""
        return _identity(asdict(self))


def _identity(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if k not in NOT_IDENTITY}


# ------------------------------------------------------------------------------------------------
# Zoo-format hyperparameters
# ------------------------------------------------------------------------------------------------
#: the deepest nesting of a Zoo-style expression (lists, mappings, dict() calls, signs)
MAX_NESTING = 32
#: the longest excerpt of the user's text quoted in an error message
_SHOWN = 60


def _show(text: str) -> str:
    """``text`` for an error message: quoted, on one line, cut to :data:`_SHOWN` characters."""
    text = " ".join(str(text).split())
    return repr(text if len(text) <= _SHOWN else text[:_SHOWN - 3] + "...")


def _brief(value) -> str:
    """``repr(value)`` for an error message: on one line, cut to :data:`_SHOWN` characters."""
    text = " ".join(repr(value).split())
    return text if len(text) <= _SHOWN else text[:_SHOWN - 3] + "..."


def _source(node) -> str:
    try:
        return _show(ast.unparse(node))
    except (RecursionError, ValueError):  # too deep to print: it is refused for that reason anyway
        return "(an expression nested too deeply to print)"


_SCALARS = (str, int, float, bool, type(None))


def _literal(node, what: str, depth: int = 0):
    """A Zoo-style Python expression without eval: dict(...) calls, literals (tuples become lists),
    signed numbers and torch.nn module classes by name. Every other expression, a mapping key that
    is not a plain value, a key given twice and nesting deeper than :data:`MAX_NESTING` levels are
    refused with a one-line UserError naming ``what``."""
    if depth > MAX_NESTING:
        raise UserError(f"{what}: nested more than {MAX_NESTING} levels deep")
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        if node.args or any(kw.arg is None for kw in node.keywords):
            raise UserError(f"{what}: dict() takes keyword arguments only (name=value), got {_source(node)}")
        out = {}
        for kw in node.keywords:
            if kw.arg in out:
                raise UserError(f"{what}: dict() is given {kw.arg} twice")
            out[kw.arg] = _literal(kw.value, what, depth + 1)
        return out
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "nn":
        import torch.nn as nn

        cls = getattr(nn, node.attr, None) if not node.attr.startswith("_") else None
        if not (isinstance(cls, type) and issubclass(cls, nn.Module)):
            raise UserError(f"{what}: nn.{node.attr} is not a torch.nn module class (e.g. nn.Tanh, nn.ReLU)")
        return cls
    if isinstance(node, ast.Dict):
        out = {}
        for k, v in zip(node.keys, node.values, strict=True):
            if k is None:
                raise UserError(f"{what}: ** unpacking is not allowed, got {_source(node)}")
            key = _literal(k, what, depth + 1)
            if not isinstance(key, _SCALARS):
                raise UserError(f"{what}: a mapping key must be a string or a number, got {_source(k)}")
            if key in out:
                raise UserError(f"{what}: the key {key!r} is given twice")
            out[key] = _literal(v, what, depth + 1)
        return out
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(e, what, depth + 1) for e in node.elts]
    if isinstance(node, ast.Constant) and isinstance(node.value, _SCALARS):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        value = _literal(node.operand, what, depth + 1)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return -value if isinstance(node.op, ast.USub) else value
    raise UserError(f"{what}: unsupported expression {_source(node)} (allowed: numbers, strings, True, False, "
                    "None, lists, tuples, {...} mappings, dict(name=value, ...) and nn.<Module>)")


def parse_expression(text: str, what: str) -> Any:
    """One Zoo-style value (see :func:`_literal`), e.g. "(3e6, 4e6)" or "dict(a=1)". Total: any
    string either parses or raises a one-line UserError."""
    if not isinstance(text, str):
        raise UserError(f"{what}: expected an expression as text, got {type(text).__name__}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise UserError(f"{what}: not a valid expression: {_show(text)} ({e.msg})") from None
    except (ValueError, RecursionError, MemoryError) as e:  # null bytes, nesting beyond the parser's limits
        why = "nested too deeply" if isinstance(e, (RecursionError, MemoryError)) else " ".join(str(e).split())
        raise UserError(f"{what}: not a valid expression: {_show(text)} ({why})") from None
    try:
        return _literal(tree.body, what)
    except RecursionError:  # a chain the depth count does not see (it should not happen)
        raise UserError(f"{what}: nested more than {MAX_NESTING} levels deep") from None


def parse_kwargs_string(text: str, what: str) -> dict[str, Any]:
    """Zoo writes policy_kwargs as a Python expression, e.g. "dict(net_arch=[64, 64])".

    Parsed without eval: dict(...) calls, literals, and torch.nn activations by name.
    """
    value = parse_expression(text, what)
    if not isinstance(value, dict):
        raise UserError(f"{what}: expected a dict, got {text!r}")
    return value


def parse_key_values(items: list[str] | None, what: str) -> dict[str, Any]:
    """RL Zoo's ``--env-kwargs`` / ``--hyperparams`` syntax (rl_zoo3.utils.StoreDict): ``key:value``
    items, the value a Python expression (read here without eval, :func:`parse_expression`)."""
    out: dict[str, Any] = {}
    for item in items or []:
        if not isinstance(item, str):
            raise UserError(f"{what}: {item!r} is not a key:value string")
        key, sep, value = item.partition(":")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise UserError(f"{what}: {_show(item)} is not key:value (e.g. \"ground_stiffness_range:(3e6, 4e6)\")")
        if key in out:
            raise UserError(f"{what}: {key} is given twice")
        out[key] = parse_expression(value, f"{what} {key}")
    return out


def env_arguments(env_id: str) -> list[str]:
    """The keyword arguments a crane_env id takes (``gym.make(env_id, **kwargs)``), but ``task`` (the
    id's own) and ``render_mode`` (not a condition of the crane)."""
    from dataclasses import fields

    from crane_env.envs.crane import TruckCraneEnv
    from crane_env.envs.manoeuvre_env import ManoeuvreRewards
    from crane_env.envs.registry import entry
    from crane_env.envs.setup import SETUP_ARGUMENTS

    names = [*inspect.signature(TruckCraneEnv.__init__).parameters, *SETUP_ARGUMENTS]
    if entry(env_id).level == "manoeuvre":
        names += [f.name for f in fields(ManoeuvreRewards)]
    else:
        names.append("safety_filter")  # the registry's entry point wraps the environment in the filter
    return sorted({n for n in names if n not in ("self", "task", "kwargs", "render_mode")})


def check_env_kwargs(env_id: str, kwargs: dict[str, Any], what: str) -> dict[str, Any]:
    """``kwargs`` if ``gym.make(env_id, **kwargs)`` accepts them; an unknown key or a bad value is a
    one-line UserError naming ``what`` (e.g. "--env-kwargs")."""
    import gymnasium as gym

    if not isinstance(kwargs, dict):
        raise UserError(f"{what} must be a mapping of the environment's arguments")
    allowed = env_arguments(env_id)
    unknown = sorted(set(map(str, kwargs)) - set(allowed))
    if unknown:
        raise UserError(f"{what}: unknown environment argument(s) {', '.join(unknown)} for {env_id}; "
                        f"allowed: {', '.join(allowed)}")
    try:
        gym.make(env_id, **kwargs).close()
    except (TypeError, ValueError, OverflowError) as e:
        why = " ".join(str(e).split()).partition(" was raised from the environment creator")[0]  # gymnasium's suffix
        raise UserError(f"{what}: not accepted by {env_id}: {why}") from None
    return kwargs


def read_yaml(path: Path, what: str) -> Any:
    """A YAML file's content; every way it can be unreadable is a UserError naming ``what``."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise UserError(f"{what} {path} is not UTF-8 text") from None
    except OSError as e:
        raise UserError(f"cannot read {what} {path}: {e.strerror}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise UserError(f"{what} {path} is not valid YAML: {str(e).splitlines()[0]}") from None


def load_hyperparams(path: Path, env_id: str) -> dict[str, Any]:
    """The hyperparameters for env_id from a Zoo-format YAML file."""
    data = read_yaml(path, "config")
    if not isinstance(data, dict):
        raise UserError(f"config {path} must map environment ids to hyperparameters")
    if env_id not in data:
        known = ", ".join(sorted(map(str, data))) or "none"
        raise UserError(f"config {path} has no entry for {env_id!r} (entries: {known})")
    hp = data[env_id]
    if not isinstance(hp, dict):
        raise UserError(f"config {path}: the entry for {env_id!r} must be a mapping")
    return dict(hp)


def algo_class(algo: str):
    """The Stable-Baselines3 (or sb3-contrib) class of an algorithm name."""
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


def _check_keys(algo_kwargs: dict[str, Any], algo_cls, source: str) -> None:
    allowed = set(inspect.signature(algo_cls.__init__).parameters) - {
        "self", "policy", "env", "policy_kwargs", "seed", "device", "tensorboard_log", "verbose",
        "_init_setup_model"}
    unknown = sorted(set(algo_kwargs) - allowed)
    if unknown:
        raise UserError(f"{source}: unknown hyperparameter(s) for {algo_cls.__name__}: {', '.join(unknown)}")


# ------------------------------------------------------------------------------------------------
# the values of the hyperparameters, checked against the signatures they are passed to
# ------------------------------------------------------------------------------------------------
#: ranges of the numeric arguments of the algorithms, of VecNormalize and of the policies, by name:
#: (lowest, highest, lowest excluded); None: unbounded
RANGES: dict[str, tuple[float | None, float | None, bool]] = {
    "learning_rate": (0, None, True), "n_steps": (1, None, False), "batch_size": (1, None, False),
    "n_epochs": (1, None, False), "gamma": (0, 1, False), "gae_lambda": (0, 1, False),
    "clip_range": (0, None, True), "clip_range_vf": (0, None, True), "ent_coef": (0, None, False),
    "vf_coef": (0, None, False), "max_grad_norm": (0, None, True), "target_kl": (0, None, True),
    "sde_sample_freq": (-1, None, False), "stats_window_size": (1, None, False), "buffer_size": (1, None, False),
    "learning_starts": (0, None, False), "tau": (0, 1, True), "gradient_steps": (-1, None, False),
    "target_update_interval": (1, None, False), "policy_delay": (1, None, False),
    "target_policy_noise": (0, None, False), "target_noise_clip": (0, None, False),
    "top_quantiles_to_drop_per_net": (0, None, False), "clip_obs": (0, None, True), "clip_reward": (0, None, True),
    "epsilon": (0, None, True), "n_critics": (1, None, False), "n_quantiles": (1, None, False),
    "clip_mean": (0, None, True),
}
#: arguments whose Zoo "lin_<start>" string is made a schedule (:func:`algo_kwargs`)
SCHEDULES = ("learning_rate", "clip_range", "clip_range_vf")


class _Mismatch(Exception):
    """A value that does not fit an annotation."""


def _describe(ann) -> str:
    import collections.abc
    import types
    import typing

    origin, args = typing.get_origin(ann), typing.get_args(ann)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(dict.fromkeys(_describe(a) for a in args))
    if ann is type(None):
        return "null"
    if ann is bool:
        return "true/false"
    if ann is int:
        return "an integer"
    if ann is float:
        return "a finite number"
    if ann is str:
        return "a string"
    if origin is list:
        return f"a list of {_describe(args[0]).removeprefix('a ').removeprefix('an ')}s" if args else "a list"
    if origin is tuple:
        return f"a pair [{', '.join(_describe(a) for a in args)}]"
    if origin is dict or ann is dict:
        return "a mapping"
    if origin is collections.abc.Callable or ann is collections.abc.Callable:
        return "a 'lin_<start>' schedule"
    if origin is type:
        name = getattr(args[0], "__name__", "") if args else ""
        return "a torch.nn module class (nn.Tanh, nn.ReLU, ...)" if name == "Module" else f"a {name or 'Python'} class"
    name = getattr(ann, "__name__", str(ann))
    return f"{'an' if name[:1] in 'AEIOUaeiou' else 'a'} {name} object"


def _number(value, integer: bool):
    """``value`` as an int (``integer``) or a finite float; numeric strings ("1e6", YAML 1.1 reads them
    as strings) are read; anything else is a _Mismatch."""
    if isinstance(value, bool):
        raise _Mismatch
    if isinstance(value, str):
        try:
            value = float(value.strip())
        except ValueError:
            raise _Mismatch from None
    if not isinstance(value, (int, float)):
        raise _Mismatch
    if integer and isinstance(value, int):
        return value
    try:
        finite = math.isfinite(value)  # an int too large for a float overflows here
    except OverflowError:
        finite = False
    if not finite:
        raise _Mismatch
    if integer:
        if isinstance(value, float) and value != int(value):
            raise _Mismatch
        return int(value)
    return value


def _conform(value, ann, key: str):
    """``value`` made to fit the annotation ``ann`` of the argument ``key`` (numbers from numeric
    strings, integral floats as ints, "nn.X" as the torch.nn class); _Mismatch if it cannot."""
    import collections.abc
    import types
    import typing

    origin, args = typing.get_origin(ann), typing.get_args(ann)
    if ann is inspect.Parameter.empty or ann is typing.Any:
        return value
    if origin in (typing.Union, types.UnionType):
        # plain values first: a numeric string is a number, not a name
        order = sorted(args, key=lambda a: (a is str, typing.get_origin(a) is collections.abc.Callable))
        for a in order:
            try:
                return _conform(value, a, key)
            except _Mismatch:
                pass
        raise _Mismatch
    if ann is type(None):
        if value is None:
            return None
        raise _Mismatch
    if ann is bool:
        if isinstance(value, bool):
            return value
        raise _Mismatch
    if ann in (int, float):
        return _number(value, ann is int)
    if ann is str:
        if isinstance(value, str):
            return value
        raise _Mismatch
    if origin is list:
        if not isinstance(value, (list, tuple)):
            raise _Mismatch
        return [_conform(v, args[0], key) for v in value] if args else list(value)
    if origin is tuple:
        if not (isinstance(value, (list, tuple)) and len(value) == len(args)):
            raise _Mismatch
        return [_conform(v, a, key) for v, a in zip(value, args, strict=True)]
    if origin is dict or ann is dict:
        if not (isinstance(value, dict) and all(isinstance(k, str) for k in value)):
            raise _Mismatch
        return dict(value) if len(args) < 2 else {k: _conform(v, args[1], key) for k, v in value.items()}
    if origin is collections.abc.Callable or ann is collections.abc.Callable:
        if key in SCHEDULES and isinstance(value, str) and value.startswith("lin_"):
            try:
                linear_schedule(value, key)
            except UserError:
                raise _Mismatch from None
            return value
        raise _Mismatch
    if origin is type:
        if isinstance(value, str) and value.startswith("nn."):  # as config.yml stores torch.nn classes
            import torch.nn as nn

            value = getattr(nn, value[3:], None) if not value[3:].startswith("_") else None
        if isinstance(value, type) and (not args or not isinstance(args[0], type) or issubclass(value, args[0])):
            return value
        raise _Mismatch
    if isinstance(ann, type):
        if isinstance(value, ann):
            return value
        raise _Mismatch
    return value  # an annotation this check does not know: left to the library


def _in_range(key: str, value, what: str) -> None:
    lo, hi, lo_open = RANGES.get(key, (None, None, False))
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    if (lo is None or value > lo or (value == lo and not lo_open)) and (hi is None or value <= hi):
        return
    if hi is None:
        allowed = f"{'>' if lo_open else '>='} {lo:g}"
    else:
        allowed = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
    raise UserError(f"{what}: {key} must be {allowed}, got {value!r}")


def _special(key: str, value, what: str):
    """The arguments whose allowed values a signature does not tell."""
    if key == "train_freq" and isinstance(value, list):
        n, unit = value
        if n < 1 or unit not in ("step", "episode"):
            raise UserError(f"{what}: train_freq must be [n >= 1, 'step' or 'episode'], got {_brief(value)}")
    elif key == "train_freq" and value < 1:
        raise UserError(f"{what}: train_freq must be >= 1, got {_brief(value)}")
    elif key == "ent_coef" and isinstance(value, str):
        head, _, start = value.partition("_")
        ok = head == "auto"
        if ok and start:
            try:
                ok = math.isfinite(float(start)) and float(start) > 0
            except ValueError:
                ok = False
        if not ok:
            raise UserError(f"{what}: ent_coef must be a number >= 0, 'auto' or 'auto_<start>', got {_brief(value)}")
    elif key == "target_entropy" and isinstance(value, str) and value != "auto":
        raise UserError(f"{what}: target_entropy must be a number or 'auto', got {_brief(value)}")
    elif key == "net_arch" and value is not None:
        layers = value if isinstance(value, list) else [n for v in value.values() for n in v]
        if any(n < 1 for n in layers):
            raise UserError(f"{what}: net_arch layer sizes must be >= 1, got {_brief(value)}")


def check_arguments(values: dict[str, Any], fn, what: str) -> dict[str, Any]:
    """``values`` (keyword arguments of ``fn``) checked against ``fn``'s annotations and
    :data:`RANGES`; returned with numbers read from numeric strings. A value of the wrong type or out
    of range is a one-line UserError naming ``what`` and the argument; keys ``fn`` does not take are
    left to the caller (its message lists what is allowed)."""
    params = inspect.signature(fn).parameters
    out = dict(values)
    for key, value in values.items():
        if key not in params:
            continue
        ann = params[key].annotation
        try:
            out[key] = _conform(value, ann, key)
        except _Mismatch:
            raise UserError(f"{what}: {key} must be {_describe(ann)}, got {_brief(value)}") from None
        _in_range(key, out[key], what)
        _special(key, out[key], what)
    return out


def linear_schedule(text: str, what: str):
    """Zoo's "lin_3e-4" learning-rate schedules."""
    try:
        start = float(text.split("_", 1)[1])
    except (IndexError, ValueError):
        raise UserError(f"{what}: cannot read schedule {text!r} (expected e.g. 'lin_3e-4')") from None
    if not (math.isfinite(start) and start > 0):
        raise UserError(f"{what}: the schedule {text!r} must start at a positive number")

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * start

    return schedule


def algo_kwargs(cfg: RunConfig) -> dict[str, Any]:
    """The algorithm's keyword arguments, Zoo schedules made callables."""
    kwargs = dict(cfg.algo_kwargs)
    for key in SCHEDULES:
        if isinstance(kwargs.get(key), str) and kwargs[key].startswith("lin_"):
            kwargs[key] = linear_schedule(kwargs[key], key)
    return kwargs


def _int(value, what: str, lo: int, hi: int | None = None) -> int:
    """An integer in [lo, hi] (a float with an integer value, as YAML's 1e6, is one)."""
    ok = not isinstance(value, bool)
    if ok and isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            ok = False
    if ok:
        try:
            ok = float(value) == int(float(value))
        except (TypeError, ValueError, OverflowError):
            ok = False
    if ok and lo <= int(float(value)) and (hi is None or int(float(value)) <= hi):
        return int(float(value))
    allowed = f">= {lo}" if hi is None else f"in {lo}..{hi}"
    raise UserError(f"{what} must be an integer {allowed}, got {value!r}")


def _normalize(value, source: str) -> dict[str, Any] | None:
    """The ``normalize`` entry as VecNormalize's keyword arguments (None: no normalisation), each
    checked against VecNormalize's signature."""
    if isinstance(value, str):
        value = parse_kwargs_string(value, f"{source}: normalize")
    elif value is True:
        value = {}
    elif value is False or value is None:
        return None
    if not isinstance(value, dict):
        raise UserError(f"{source}: normalize must be true/false or a mapping, got {_brief(value)}")
    from stable_baselines3.common.vec_env import VecNormalize

    allowed = set(inspect.signature(VecNormalize.__init__).parameters) - {"self", "venv"}
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown:
        raise UserError(f"{source}: unknown normalize argument(s) {', '.join(unknown)}; "
                        f"allowed: {', '.join(sorted(allowed))}")
    return check_arguments(value, VecNormalize.__init__, f"{source}: normalize")


def _mapping(value, source: str, key: str) -> dict[str, Any]:
    if value is None:
        return {}
    if isinstance(value, str):
        value = parse_kwargs_string(value, f"{source}: {key}")
    if not (isinstance(value, dict) and all(isinstance(k, str) for k in value)):
        raise UserError(f"{source}: {key} must be a mapping of names to values, got {_brief(value)}")
    return value


def _policy(value, cls, source: str) -> str:
    """The ``policy`` entry: one of the algorithm's policy names."""
    names = sorted(cls.policy_aliases)
    if not (isinstance(value, str) and value in cls.policy_aliases):
        raise UserError(f"{source}: invalid hyperparameters for {cls.__name__}: policy must be one of "
                        f"{', '.join(names)}, got {_brief(value)}")
    return value


def _policy_kwargs(value, policy: str, cls, source: str) -> dict[str, Any]:
    """The ``policy_kwargs`` entry checked against the policy class's signature (torch.nn classes
    given by name, as config.yml stores them, are resolved)."""
    pk = _mapping(value, source, "policy_kwargs")
    pcls = cls.policy_aliases[policy]
    allowed = set(inspect.signature(pcls.__init__).parameters) - {
        "self", "observation_space", "action_space", "lr_schedule"}
    unknown = sorted(set(pk) - allowed)
    if unknown:
        raise UserError(f"{source}: unknown policy_kwargs argument(s) {', '.join(unknown)} for {pcls.__name__}; "
                        f"allowed: {', '.join(sorted(allowed))}")
    return check_arguments(pk, pcls.__init__, f"{source}: policy_kwargs")


def _algo_kwargs(kwargs: dict[str, Any], cls, source: str) -> dict[str, Any]:
    """The algorithm's hyperparameters: known names (:func:`_check_keys`), values checked against its
    signature and :data:`RANGES`."""
    _check_keys(kwargs, cls, source)
    return check_arguments(kwargs, cls.__init__, f"{source}: invalid hyperparameters for {cls.__name__}")


#: episodes drawn once when a run's environment is checked (:func:`check_episode_draws`): seeds
#: seed .. seed + DRAW_CHECK - 1
DRAW_CHECK = 32


def check_episode_draws(env, seeds, what: str, progress=None) -> None:
    """``env.reset(seed=s)`` for each seed: a seed whose episode the task cannot draw under the
    environment's arguments (the task's ValueError at reset) is a one-line UserError naming ``what``
    (e.g. "--env-kwargs") and the seed. ``progress()`` after each draw."""
    for s in seeds:
        try:
            env.reset(seed=int(s))
        except ValueError as e:
            env_id = env.spec.id if env.spec is not None else "the environment"
            raise UserError(f"{what}: {env_id} cannot draw the episode of seed {s}: {' '.join(str(e).split())}") \
                from None
        if progress is not None:
            progress()


#: (eval_freq, eval_episodes, checkpoint_freq) by default: a step-level episode is hundreds of steps, a
#: manoeuvre-level one (TruckCrane/SlewSafeManoeuvre-v0) is one
SCHEDULE_DEFAULTS = {"step": (100_000, 1000, 50_000), "manoeuvre": (4_096, 256, 8_192)}


def schedule_defaults(env_id: str) -> tuple[int, int, int]:
    """(eval_freq, eval_episodes, checkpoint_freq) of ``env_id`` when the command line gives none."""
    from crane_env.envs.registry import ENVIRONMENTS

    level = ENVIRONMENTS[env_id].level if env_id in ENVIRONMENTS else "step"
    return SCHEDULE_DEFAULTS["manoeuvre" if level == "manoeuvre" else "step"]


def build_config(env_id: str, algo: str, *, config: str | Path | None = None, timesteps: int | None = None,
                 seed: int = 0, n_envs: int | None = None, eval_freq: int | None = None,
                 eval_episodes: int | None = None, checkpoint_freq: int | None = None, threads: int = 1,
                 env_kwargs: dict[str, Any] | None = None) -> RunConfig:
    """The validated configuration of a new run: the Zoo file's entry for ``env_id`` with the
    command line's values over it (``env_kwargs``, from --env-kwargs, replaces the file's
    ``env_kwargs`` as rl_zoo3's does; eval_freq, eval_episodes, checkpoint_freq None:
    :data:`SCHEDULE_DEFAULTS`). Everything that can be refused is refused here, before any file is
    written (the environment and the demonstrator are built once to check them)."""
    import gymnasium as gym

    from crane_env.envs.registry import ENVIRONMENTS

    ids = list(ENVIRONMENTS)
    if env_id not in ids:  # another package's id would not run on the crane's vector env
        raise UserError(f"unknown environment id {env_id!r}; crane_env provides: {', '.join(ids)}")
    if not isinstance(algo, str):
        raise UserError(f"unknown algorithm {algo!r}; allowed: {', '.join(ALGOS)}")
    algo = algo.lower()
    cls = algo_class(algo)
    seed = _int(seed, "--seed", 0, 2**32 - 1)
    defaults = schedule_defaults(env_id)
    given = (eval_freq, eval_episodes, checkpoint_freq)
    eval_freq, eval_episodes, checkpoint_freq = (d if v is None else v for v, d in zip(given, defaults, strict=True))
    cfg_path = Path(config) if config else HYPERPARAMS_DIR / f"{algo}.yml"
    hp = load_hyperparams(cfg_path, env_id)
    source = str(cfg_path)
    # the file's values are checked whether or not the command line overrides them
    file_timesteps = None if hp.get("n_timesteps") is None else _int(hp["n_timesteps"], f"{source}: n_timesteps", 1)
    file_envs = _int(hp.get("n_envs", 1), f"{source}: n_envs", 1, MAX_ENVS)
    if timesteps is None and file_timesteps is None:
        raise UserError(f"{source}: no n_timesteps for {env_id!r} and no --timesteps given")
    n_timesteps = file_timesteps if timesteps is None else _int(timesteps, "--timesteps", 1)
    n_envs = file_envs if n_envs is None else _int(n_envs, "--n-envs", 1, MAX_ENVS)
    eval_freq = _int(eval_freq, "--eval-freq", 0)
    checkpoint_freq = _int(checkpoint_freq, "--checkpoint-freq", 0)
    eval_episodes = _int(eval_episodes, "--eval-episodes", 1)
    threads = _int(threads, "--threads", 1)
    if "pretrain" in hp:
        raise UserError(f"{source}: 'pretrain' is no longer a hyperparameter (rl_zoo3 would pass it to "
                        f"{cls.__name__}); write it as callback: [{{{BEHAVIOUR_CLONING}: {{...the same fields}}}}], "
                        "as agents/hyperparams/ppo.yml does")
    here = [k for k in ZOO_KEYS_NOT_HERE if k in hp]
    if here:
        raise UserError(f"{source}: train.py does not apply {', '.join(here)}; train with python -m rl_zoo3.train")
    vec_env = hp.get("vec_env", "batched")
    if vec_env not in ("batched", "dummy"):
        raise UserError(f"{source}: vec_env must be 'batched' or 'dummy', got {_brief(vec_env)}")
    normalize = _normalize(hp.get("normalize", False), source)
    policy = _policy(hp.get("policy", "MlpPolicy"), cls, source)
    pk = _policy_kwargs(hp.get("policy_kwargs"), policy, cls, source)
    kwargs = _algo_kwargs({k: v for k, v in hp.items() if k not in ZOO_KEYS}, cls, source)
    file_env_kwargs = check_env_kwargs(env_id, _mapping(hp.get("env_kwargs"), source, "env_kwargs"),
                                       f"{source}: env_kwargs")
    if env_kwargs is None:
        env_kwargs, what = file_env_kwargs, f"{source}: env_kwargs"
    else:
        env_kwargs, what = check_env_kwargs(env_id, env_kwargs, "--env-kwargs"), "--env-kwargs"
    env = gym.make(env_id, **env_kwargs)
    try:
        check_episode_draws(env, range(seed, seed + DRAW_CHECK), what)
        callback, pretrain = _callback_config(hp.get("callback"), algo, source, env)
        vec_env_wrapper = _vec_env_wrapper_config(hp.get("vec_env_wrapper"), source, env)
        _check_lagrangian(callback, vec_env_wrapper, source)
    finally:
        env.close()
    from .io import versions

    return RunConfig(
        env_id=env_id, algo=algo, seed=seed, total_timesteps=n_timesteps, n_envs=n_envs,
        policy=policy, normalize=normalize, policy_kwargs=_serialisable(pk),
        algo_kwargs=kwargs, env_kwargs=env_kwargs, vec_env=vec_env, eval_freq=eval_freq,
        eval_episodes=eval_episodes, checkpoint_freq=checkpoint_freq, threads=threads,
        hyperparams_source=source, versions=versions(), pretrain=pretrain, callback=callback,
        vec_env_wrapper=vec_env_wrapper,
    )


def _callback_items(value, source: str, key: str = "callback") -> list[tuple[str, dict[str, Any]]]:
    """A Zoo ``callback:`` (or ``vec_env_wrapper:``) entry as (class name, keyword arguments) pairs, read
    as rl_zoo3.utils.get_callback_list (get_wrapper_class) reads it: a name, a {name: kwargs} mapping,
    or a list of those."""
    if value is None:
        return []
    items = value if isinstance(value, list) else [value]
    out = []
    for item in items:
        if isinstance(item, str):
            out.append((item, {}))
        elif isinstance(item, dict) and len(item) == 1 and isinstance(next(iter(item)), str):
            name, kwargs = next(iter(item.items()))
            kwargs = {} if kwargs is None else kwargs
            if not isinstance(kwargs, dict):
                raise UserError(f"{source}: {key} {name}: its arguments must be a mapping, got {kwargs!r}")
            out.append((name, dict(kwargs)))
        else:
            raise UserError(f"{source}: {key} entries are class names or {{class name: arguments}} mappings "
                            f"(one key each), got {item!r}")
    return out


def _callback_class(name: str, source: str, key: str = "callback"):
    """The callback class (``key`` "vec_env_wrapper": the VecEnvWrapper class) of a dotted name, as
    rl_zoo3 imports it; a UserError if it is none."""
    import importlib

    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecEnvWrapper

    base, kind = (BaseCallback, "an SB3 callback class") if key == "callback" else (VecEnvWrapper,
                                                                                    "an SB3 VecEnvWrapper class")
    module, _, attr = name.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), attr) if module else None
    except ImportError as e:
        raise UserError(f"{source}: {key} {name}: cannot import {module} ({e})") from None
    except AttributeError:
        cls = None
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise UserError(f"{source}: {key} {name} is not {kind} (module.Class)")
    return cls


def _vec_env_wrapper_config(value, source: str, env) -> list[dict[str, Any]] | None:
    """The checked ``vec_env_wrapper`` entry as a list of {name: kwargs}: each wrapper is built once,
    in order, around a one-environment VecEnv of ``env``, so that a bad argument fails before
    anything is written."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    items = _callback_items(value, source, "vec_env_wrapper")
    venv = DummyVecEnv([lambda: env]) if items else None
    for name, kwargs in items:
        cls = _callback_class(name, source, "vec_env_wrapper")
        try:
            venv = cls(venv, **kwargs)
        except (TypeError, ValueError) as e:
            raise UserError(f"{source}: vec_env_wrapper {name}: {e}") from None
    return [{name: kwargs} for name, kwargs in items] or None


def _check_lagrangian(callback, vec_env_wrapper, source: str) -> None:
    """The Lagrangian's two halves come together: the wrapper without the callback would never move
    its multiplier, the callback without the wrapper has nothing to update."""
    from .lagrangian import LagrangianCallback, LagrangianVecEnv

    def has(items, key, base):
        return any(issubclass(_callback_class(name, source, key), base)
                   for name, _ in _callback_items(items, source, key))

    wrapper = has(vec_env_wrapper, "vec_env_wrapper", LagrangianVecEnv)
    if wrapper != has(callback, "callback", LagrangianCallback):
        given, missing = (("vec_env_wrapper", "callback agents.lagrangian.LagrangianCallback") if wrapper else
                          ("callback", "vec_env_wrapper agents.lagrangian.LagrangianVecEnv"))
        raise UserError(f"{source}: the Lagrangian's {given} is given without its {missing}")


def wrap_vec_env(venv, cfg: RunConfig):
    """``venv`` inside the config's ``vec_env_wrapper`` entry (in order, as rl_zoo3 wraps its VecEnv)."""
    for name, kwargs in _callback_items(cfg.vec_env_wrapper, cfg.hyperparams_source, "vec_env_wrapper"):
        venv = _callback_class(name, cfg.hyperparams_source, "vec_env_wrapper")(venv, **kwargs)
    return venv


def _callback_config(value, algo: str, source: str, env) -> tuple[list[dict[str, Any]] | None, dict[str, Any] | None]:
    """The checked ``callback`` entry (as a list of {name: kwargs}) and the settings of its behaviour
    cloning, if any. The demonstrator is built once on ``env`` so that a bad one fails before anything
    is written; any other callback is built once to check its arguments."""
    from .pretrain import SUPPORTED_ALGOS, PretrainConfig

    items = _callback_items(value, source)
    pretrain = None
    for name, kwargs in items:
        cls = _callback_class(name, source)
        from .callbacks import BehaviourCloning

        if issubclass(cls, BehaviourCloning):
            if pretrain is not None:
                raise UserError(f"{source}: callback lists behaviour cloning twice")
            if algo not in SUPPORTED_ALGOS:
                raise UserError(f"{source}: {name} (behaviour cloning) is supported for "
                                f"{', '.join(SUPPORTED_ALGOS)}, not {algo}")
            unknown = sorted({"run_dir", "progress"} & set(kwargs))
            if unknown:
                raise UserError(f"{source}: callback {name}: {', '.join(unknown)} is set by train.py, not the config")
            try:
                pc = PretrainConfig.from_mapping(kwargs)
                pc.make_expert(env)
            except (TypeError, ValueError) as e:
                raise UserError(f"{source}: callback {name}: {e}") from None
            pretrain = pc.to_dict()
        else:
            try:
                cls(**kwargs)
            except (TypeError, ValueError) as e:
                raise UserError(f"{source}: callback {name}: {e}") from None
    return ([{name: kwargs} for name, kwargs in items] or None), pretrain


def zoo_callbacks(cfg: RunConfig, run_dir: Path | None = None, progress: bool = True) -> list:
    """The callbacks of a run's ``callback`` entry, built as rl_zoo3 builds them; behaviour cloning also
    writes into ``run_dir`` (a run folder of an earlier version, with ``pretrain`` and no
    ``callback``, gets its behaviour cloning the same way)."""
    from .callbacks import BehaviourCloning

    if cfg.callback is None:
        return [BehaviourCloning(run_dir=run_dir, progress=progress, **cfg.pretrain)] if cfg.pretrain else []
    out = []
    for name, kwargs in _callback_items(cfg.callback, cfg.hyperparams_source):
        cls = _callback_class(name, cfg.hyperparams_source)
        if issubclass(cls, BehaviourCloning):
            out.append(cls(run_dir=run_dir, progress=progress, **kwargs))
        else:
            out.append(cls(**kwargs))
    return out


def _serialisable(pk: dict[str, Any]) -> dict[str, Any]:
    """policy_kwargs with torch.nn classes stored by name (config.yml stays plain YAML)."""
    return {k: f"nn.{v.__name__}" if isinstance(v, type) else v for k, v in pk.items()}


def policy_kwargs(cfg: RunConfig) -> dict[str, Any]:
    """policy_kwargs with the torch.nn classes named in config.yml."""
    import torch.nn as nn

    return {k: getattr(nn, v[3:]) if isinstance(v, str) and v.startswith("nn.") else v
            for k, v in cfg.policy_kwargs.items()}


# ------------------------------------------------------------------------------------------------
# the run folder
# ------------------------------------------------------------------------------------------------
def started(out: Path) -> bool:
    """A run has started once its first checkpoint is recorded."""
    return (Path(out) / LATEST).exists()


def check_new_run_dir(out: Path, cfg: RunConfig) -> None:
    """Accept a new or empty folder, or an unstarted attempt at this very run (removed by
    :func:`clear_unstarted`); refuse anything else. Writes nothing."""

    def refuse(out: Path) -> str | None:
        cfg_file = out / CONFIG
        if not cfg_file.exists():
            return f"--out {out} is not empty and holds no crane_env run; choose another folder"
        try:
            old = yaml.safe_load(cfg_file.read_text(encoding="utf-8"))
        except (yaml.YAMLError, ValueError, OSError):
            old = None
        if not (isinstance(old, dict) and _identity(old) == cfg.identity()):
            return f"--out {out} holds a different run (see {cfg_file}); choose another folder"
        if started(out):
            return f"--out {out} already holds this run; continue it with --resume {out}"
        if any(p.name not in RUN_ENTRIES for p in out.iterdir()):
            return f"--out {out} holds this run's config beside other files; choose another folder"
        return None  # an attempt that never reached its first checkpoint: started afresh

    check_out_dir(out, "--out", refuse)


def clear_unstarted(out: Path, keep: tuple[str, ...] = ()) -> None:
    """Remove what an attempt at a run wrote before its first checkpoint (only the run's own
    entries but those in ``keep``; never anything of a started run)."""
    out = Path(out)
    if not out.is_dir() or started(out):
        return
    for name in set(RUN_ENTRIES) - set(keep):
        p = out / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


def write_config(out: Path, cfg: RunConfig) -> None:
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / CONFIG, yaml.safe_dump(asdict(cfg), sort_keys=False))


def read_run_config(run_dir: Path, what: str) -> RunConfig:
    """DIR/config.yml as a RunConfig, every value checked as :func:`build_config` checks it
    (:func:`check_run_config`); ``what`` (e.g. "--resume DIR") prefixes the errors."""
    from dataclasses import MISSING, fields

    cfg_file = Path(run_dir) / CONFIG
    if not cfg_file.is_file():
        raise UserError(f"{what}: no readable config.yml (is this a train.py output folder?)")
    data = read_yaml(cfg_file, f"{what}: config")
    if not isinstance(data, dict):
        raise UserError(f"{what}: config.yml does not describe a run (a mapping of the run's settings)")
    names = [f.name for f in fields(RunConfig)]
    required = [f.name for f in fields(RunConfig) if f.default is MISSING and f.default_factory is MISSING]
    missing = [n for n in required if n not in data]
    unknown = sorted(str(k) for k in data if k not in names)
    if missing or unknown:
        detail = "; ".join(part for part in (f"missing {', '.join(missing)}" if missing else "",
                                             f"unknown {', '.join(unknown)}" if unknown else "") if part)
        raise UserError(f"{what}: config.yml does not describe a run ({detail})")
    return check_run_config(RunConfig(**data), f"{what}: config.yml")


def check_run_config(cfg: RunConfig, what: str) -> RunConfig:
    """``cfg`` (e.g. read from a run folder) with every value checked (types and ranges, the
    environment and its arguments, hyperparameters, normalisation, callbacks) and numbers read
    from numeric strings; a bad value is a one-line UserError naming ``what`` and the field."""
    import dataclasses

    import gymnasium as gym

    from crane_env.envs.registry import ENVIRONMENTS

    ids = list(ENVIRONMENTS)
    if not (isinstance(cfg.env_id, str) and cfg.env_id in ids):
        raise UserError(f"{what}: env_id must be one of {', '.join(ids)}, got {_brief(cfg.env_id)}")
    if cfg.algo not in ALGOS:
        raise UserError(f"{what}: algo must be one of {', '.join(ALGOS)}, got {_brief(cfg.algo)}")
    cls = algo_class(cfg.algo)
    checked: dict[str, Any] = {
        "seed": _int(cfg.seed, f"{what}: seed", 0, 2**32 - 1),
        "total_timesteps": _int(cfg.total_timesteps, f"{what}: total_timesteps", 1),
        "n_envs": _int(cfg.n_envs, f"{what}: n_envs", 1, MAX_ENVS),
        "eval_freq": _int(cfg.eval_freq, f"{what}: eval_freq", 0),
        "eval_episodes": _int(cfg.eval_episodes, f"{what}: eval_episodes", 1),
        "checkpoint_freq": _int(cfg.checkpoint_freq, f"{what}: checkpoint_freq", 0),
        "threads": _int(cfg.threads, f"{what}: threads", 1),
    }
    if cfg.vec_env not in ("batched", "dummy"):
        raise UserError(f"{what}: vec_env must be 'batched' or 'dummy', got {_brief(cfg.vec_env)}")
    for key in ("hyperparams_source",):
        if not isinstance(getattr(cfg, key), str):
            raise UserError(f"{what}: {key} must be a string, got {_brief(getattr(cfg, key))}")
    if not isinstance(cfg.versions, dict):
        raise UserError(f"{what}: versions must be a mapping, got {_brief(cfg.versions)}")
    checked["normalize"] = _normalize(cfg.normalize, what)
    checked["policy"] = _policy(cfg.policy, cls, what)
    checked["policy_kwargs"] = _serialisable(_policy_kwargs(cfg.policy_kwargs, checked["policy"], cls, what))
    checked["algo_kwargs"] = _algo_kwargs(_mapping(cfg.algo_kwargs, what, "algo_kwargs"), cls, what)
    env_kwargs = check_env_kwargs(cfg.env_id, _mapping(cfg.env_kwargs, what, "env_kwargs"), f"{what}: env_kwargs")
    checked["env_kwargs"] = env_kwargs
    if cfg.callback is not None and not isinstance(cfg.callback, list):
        raise UserError(f"{what}: callback must be a list of {{class name: arguments}} mappings or null, "
                        f"got {_brief(cfg.callback)}")
    if cfg.pretrain is not None and not isinstance(cfg.pretrain, dict):
        raise UserError(f"{what}: pretrain must be a mapping or null, got {_brief(cfg.pretrain)}")
    env = gym.make(cfg.env_id, **env_kwargs)
    try:
        check_episode_draws(env, range(checked["seed"], checked["seed"] + DRAW_CHECK), f"{what}: env_kwargs")
        _callback_config(cfg.callback, cfg.algo, what, env)
        if cfg.pretrain is not None:
            from .pretrain import PretrainConfig

            try:
                PretrainConfig.from_mapping(cfg.pretrain).make_expert(env)
            except (TypeError, ValueError) as e:
                raise UserError(f"{what}: pretrain: {' '.join(str(e).split())}") from None
    finally:
        env.close()
    return dataclasses.replace(cfg, **checked)


def read_latest(run_dir: Path, what: str) -> dict[str, Any] | None:
    """The run's latest checkpoint record (steps, model, vecnormalize, train_seconds), its files
    checked to exist; None if the run has no checkpoint yet."""
    path = Path(run_dir) / LATEST
    if not path.exists():
        return None
    try:
        ck = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise UserError(f"{what}: {path} is unreadable or not JSON (delete it to restart the run)") from None

    def plain_name(v) -> bool:  # a file beside latest.json, not a path elsewhere
        return isinstance(v, str) and v not in ("", ".", "..") and Path(v).name == v

    if not (isinstance(ck, dict) and isinstance(ck.get("steps"), int) and not isinstance(ck["steps"], bool)
            and ck["steps"] >= 0 and plain_name(ck.get("model"))
            and (ck.get("vecnormalize") is None or plain_name(ck.get("vecnormalize")))):
        raise UserError(f"{what}: {path} does not record a checkpoint (needs steps >= 0, and model and "
                        "vecnormalize file names in checkpoints/)")
    seconds = ck.get("train_seconds", 0.0)
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not math.isfinite(seconds) or seconds < 0:
        raise UserError(f"{what}: {path}: train_seconds must be a number of seconds >= 0, got {_brief(seconds)}")
    ck.setdefault("vecnormalize", None)
    for key in ("model", "vecnormalize"):
        if ck[key] is not None and not (path.parent / ck[key]).is_file():
            raise UserError(f"{what}: the checkpoint file {path.parent / ck[key]} named in {path} is missing")
    return ck


def save_model(model, folder: Path, name: str = "model.zip", norm_name: str | None = "vecnormalize.pkl") -> None:
    """The model and, when it normalises, its VecNormalize statistics into ``folder``, atomically."""
    folder.mkdir(parents=True, exist_ok=True)
    atomic_save(model.save, folder / name)
    venv = model.get_vec_normalize_env()
    if venv is not None and norm_name is not None:
        atomic_save(venv.save, folder / norm_name)


def save_checkpoint(model, out: Path, steps: int, train_seconds: float) -> None:
    """Model and VecNormalize statistics into checkpoints/, then latest.json pointing at them
    (with the training time so far, so that a resumed run can report its total)."""
    ck = Path(out) / "checkpoints"
    name, norm = f"model_{steps}_steps.zip", f"vecnormalize_{steps}_steps.pkl"
    save_model(model, ck, name, norm)
    norm = norm if model.get_vec_normalize_env() is not None else None
    atomic_write_text(ck / "latest.json", json.dumps({"steps": steps, "model": name, "vecnormalize": norm,
                                                      "train_seconds": train_seconds}))


def make_vec_env(cfg: RunConfig, n_envs: int, seed: int):
    """An SB3 VecEnv: crane_env's compiled batch where available, else DummyVecEnv, monitored (the
    environment's own returns), inside the config's ``vec_env_wrapper`` entry (:func:`wrap_vec_env`)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    if cfg.vec_env == "batched":
        try:
            from crane_env.envs.sb3 import make_sb3_vec_env
        except ImportError:
            make_sb3_vec_env = None
        if make_sb3_vec_env is not None:
            return wrap_vec_env(make_sb3_vec_env(cfg.env_id, n_envs=n_envs, seed=seed, **cfg.env_kwargs), cfg)
    # VecMonitor like the batched path, so that train and eval envs have the same wrapper stack
    # (SB3's sync_envs_normalization walks both in step)
    venv = DummyVecEnv([lambda: gym.make(cfg.env_id, **cfg.env_kwargs) for _ in range(n_envs)])
    venv.seed(seed)
    return wrap_vec_env(VecMonitor(venv), cfg)


def wrap_normalize(venv, cfg: RunConfig, training: bool, stats: Path | None = None, what: str = "run"):
    """``venv`` behind VecNormalize as the config says (statistics loaded from ``stats``)."""
    from stable_baselines3.common.vec_env import VecNormalize

    if cfg.normalize is None:
        return venv
    if stats is not None:
        v = load_vecnormalize(stats, venv, what)
        v.training = training
        v.norm_reward = v.norm_reward and training
        return v
    kwargs = dict(cfg.normalize)
    if "gamma" in cfg.algo_kwargs:  # as rl_zoo3: the returns are normalised with the algorithm's discount
        kwargs["gamma"] = cfg.algo_kwargs["gamma"]
    if not training:
        kwargs["norm_reward"] = False
    try:
        v = VecNormalize(venv, **kwargs)
    except (TypeError, ValueError) as e:
        raise UserError(f"{cfg.hyperparams_source}: normalize {cfg.normalize!r} not accepted: {e}") from None
    v.training = training
    return v


def load_vecnormalize(path: Path, venv, what: str):
    """VecNormalize statistics from a file; a missing or corrupt file is a UserError."""
    from stable_baselines3.common.vec_env import VecNormalize

    try:
        return VecNormalize.load(str(path), venv)
    except Exception as e:  # noqa: BLE001 (a corrupt or foreign pickle: one line for the user)
        raise UserError(f"{what}: cannot load {path}: {type(e).__name__}: {e}") from None


def load_model(cls, path: Path, what: str, **kwargs):
    """An SB3 model from a file; a missing or corrupt file is a UserError."""
    if not Path(path).is_file():
        raise UserError(f"{what}: no {path}")
    try:
        return cls.load(str(path), device="cpu", **kwargs)
    except Exception as e:  # noqa: BLE001 (a corrupt or foreign zip: one line for the user)
        raise UserError(f"{what}: cannot load {path}: {type(e).__name__}: {e}") from None


def evaluation_log(run_dir: Path, what: str = "run") -> dict[str, Any] | None:
    """The periodic evaluation of a run (SB3 EvalCallback's ``evaluations.npz``: train.py writes it in
    DIR/eval/, rl_zoo3 in DIR/): timesteps (k,), returns and successes (k, episodes); None if the run
    has none (or it holds no evaluation yet). A file that is there but damaged (truncated, empty, not
    an SB3 evaluation log) is a one-line UserError naming ``what`` and the file."""
    import numpy as np

    for path in (Path(run_dir) / "eval" / "evaluations.npz", Path(run_dir) / "evaluations.npz"):
        if not path.is_file():
            continue
        bad = f"{what}: {path} is not a readable evaluation log"
        try:
            with np.load(path) as data:
                log = {"timesteps": np.asarray(data["timesteps"]), "returns": np.asarray(data["results"]),
                       "successes": np.asarray(data["successes"]) if "successes" in data.files else None}
        except KeyError as e:
            raise UserError(f"{bad} (no {e} array; delete it or the folder's eval/)") from None
        except Exception as e:  # noqa: BLE001 (zip, zlib, pickle and npy format errors: one line for the user)
            raise UserError(f"{bad} ({type(e).__name__}; delete it or the folder's eval/)") from None
        t, r, s = log["timesteps"], log["returns"], log["successes"]
        shape_ok = (t.ndim == 1 and np.issubdtype(t.dtype, np.number) and r.ndim == 2 and len(r) == len(t)
                    and np.issubdtype(r.dtype, np.number) and (s is None or s.shape[:1] == t.shape))
        if shape_ok and s is not None:  # a run whose episodes report no is_success logs an empty (k, 0)
            shape_ok = s.ndim == 2 and (s.shape[1] in (0, r.shape[1])) and s.dtype.kind in "biuf"
        if not shape_ok:
            raise UserError(f"{bad} (timesteps (k,), results (k, episodes) and successes (k, episodes) "
                            f"expected; got {t.shape}, {r.shape}, {None if s is None else s.shape})")
        if t.size == 0:
            return None
        if s is not None and s.shape[1] == 0:
            log["successes"] = None
        return log
    return None
