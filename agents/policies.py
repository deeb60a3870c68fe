"""Policy resolution for the evaluation: a baseline by its one name (``agents.baselines.BASELINES``),
an optimal-control reference (``oracle``, ``oracle-one-lift``: :mod:`agents.oracle`; ``oracle-free``:
:mod:`agents.oracle_free`), or a train.py or rl_zoo3 run folder ``DIR`` (with ``--which`` or
``DIR@WHICH`` choosing its model)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .io import UserError
from .runs import CONFIG, algo_class, load_model, load_vecnormalize, read_yaml

#: which model of a run folder (--which, or DIR@WHICH)
WHICH = ("auto", "best", "final", "pretrained")


@dataclass
class PolicySpec:
    name: str  # as shown in the table and keyed in the JSON
    kind: str  # "baseline" or "run"
    source: str  # what it is, for the report
    make: Any  # make(env) -> object with SB3's predict
    baseline: str | None = None  # name of the baseline
    details: dict[str, Any] = field(default_factory=dict)


class TrainedPolicy:
    """An SB3 model with its frozen VecNormalize statistics applied to the observations."""

    def __init__(self, model, vecnorm=None):
        self.model = model
        self.vecnorm = vecnorm

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        if self.vecnorm is not None:
            obs = self.vecnorm.normalize_obs(obs).astype(np.float32)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


def baseline_spec(name: str) -> PolicySpec:
    from .baselines import BASELINES

    key = BASELINES.canonical(name)

    def make(env):
        try:
            return BASELINES[key](env)
        except ValueError as e:
            raise UserError(f"--policy {name}: {e}") from None

    return PolicySpec(name=key, kind="baseline", source=f"baseline agents.baselines {key}", make=make,
                      baseline=key)


#: the optimal-control references (agents.oracle): name -> variant
ORACLES = {"oracle": "clean", "oracle-one-lift": "one-lift"}


def oracle_spec(name: str) -> PolicySpec:
    from .oracle import OraclePolicy

    def make(env):
        try:
            return OraclePolicy(env, ORACLES[name])
        except ValueError as e:
            raise UserError(f"--policy {name}: {e}") from None

    return PolicySpec(name=name, kind="oracle", source=f"optimal-control reference agents.oracle ({ORACLES[name]})",
                      make=make)


#: the free-form optimal-control reference (agents.oracle_free)
FREE_ORACLE = "oracle-free"


def free_oracle_spec() -> PolicySpec:
    from .oracle_free import OracleFreePolicy

    def make(env):
        try:
            return OracleFreePolicy(env)
        except ValueError as e:
            raise UserError(f"--policy {FREE_ORACLE}: {e}") from None

    return PolicySpec(name=FREE_ORACLE, kind="oracle",
                      source="optimal-control reference agents.oracle_free (free-form rate profiles, clean)",
                      make=make)


def read_run(run_dir: Path, what: str) -> dict[str, Any]:
    """The config.yml of a train.py run folder, checked for what evaluation needs."""
    cfg_file = run_dir / CONFIG
    if not cfg_file.is_file():
        raise UserError(f"{what}: no readable config.yml (is this a train.py or rl_zoo3 run folder?)")
    cfg = read_yaml(cfg_file, f"{what}: config")
    if not isinstance(cfg, dict) or not isinstance(cfg.get("algo"), str) or not isinstance(cfg.get("env_id"), str):
        raise UserError(f"{what}: config.yml does not describe a train.py run (needs algo and env_id)")
    return cfg


def run_files(run_dir: Path, which: str) -> tuple[Path, Path, str]:
    """(model file, VecNormalize statistics file, 'best', 'final' or 'pretrained') of a run for --which."""
    best = run_dir / "best_model" / "best_model.zip"
    if which == "pretrained":
        return run_dir / "pretrained" / "model.zip", run_dir / "pretrained" / "vecnormalize.pkl", "pretrained"
    if which == "auto":
        which = "best" if best.exists() else "final"
    if which == "best":
        return best, run_dir / "best_model" / "vecnormalize.pkl", "best"
    return run_dir / "model.zip", run_dir / "vecnormalize.pkl", "final"


class _ZooLoader(yaml.SafeLoader):
    """YAML as rl_zoo3 writes args.yml and config.yml (yaml.dump of OrderedDicts and tuples), read
    without yaml's unsafe loader."""


_ZooLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
                           lambda loader, node: dict(loader.construct_sequence(node, deep=True)[0]))
_ZooLoader.add_constructor("tag:yaml.org,2002:python/tuple",
                           lambda loader, node: tuple(loader.construct_sequence(node, deep=True)))


def zoo_params_folder(run_dir: Path) -> Path | None:
    """The ``ENV`` folder of an rl_zoo3 run folder (it holds args.yml and config.yml), or None."""
    found = [d for d in sorted(run_dir.iterdir()) if d.is_dir() and (d / "args.yml").is_file()
             and (d / "config.yml").is_file()] if run_dir.is_dir() else []
    return found[0] if len(found) == 1 else None


def read_zoo_run(run_dir: Path, params: Path, what: str) -> dict[str, Any]:
    """algo, env_id and normalize of an rl_zoo3 run folder (from ENV/args.yml and ENV/config.yml)."""
    try:
        args = yaml.load((params / "args.yml").read_text(encoding="utf-8"), Loader=_ZooLoader)
        hp = yaml.load((params / "config.yml").read_text(encoding="utf-8"), Loader=_ZooLoader)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise UserError(f"{what}: cannot read the rl_zoo3 files in {params}: {str(e).splitlines()[0]}") from None
    if not (isinstance(args, dict) and isinstance(args.get("algo"), str) and isinstance(args.get("env"), str)
            and isinstance(hp, dict)):
        raise UserError(f"{what}: {params / 'args.yml'} does not describe an rl_zoo3 run (needs algo and env)")
    return {"algo": args["algo"], "env_id": args["env"], "normalize": hp.get("normalize") or None,
            "vec_env_wrapper": hp.get("vec_env_wrapper")}


def zoo_run_files(run_dir: Path, params: Path, which: str) -> tuple[Path, Path, str]:
    """(model file, VecNormalize statistics, which) of an rl_zoo3 run folder: ENV.zip (auto, final) or
    best_model.zip (best), and the one ENV/vecnormalize.pkl the Zoo keeps."""
    if which == "pretrained":
        raise UserError(f"--policy {run_dir}: an rl_zoo3 run folder keeps no pretrained model "
                        "(the behaviour-cloning callback writes one only in train.py runs)")
    chosen = "best" if which == "best" else "final"
    model = run_dir / "best_model.zip" if chosen == "best" else run_dir / f"{params.name}.zip"
    return model, params / "vecnormalize.pkl", chosen


def run_spec(spec: str, run_dir: Path, which: str, env_id: str) -> PolicySpec:
    what = f"--policy {spec}"
    params = None if (run_dir / CONFIG).is_file() else zoo_params_folder(run_dir)
    cfg = read_run(run_dir, what) if params is None else read_zoo_run(run_dir, params, what)
    from crane_env.envs.registry import ENVIRONMENTS

    trained_on = cfg["env_id"]
    trained = ENVIRONMENTS.get(trained_on)
    manoeuvre_level = trained is not None and trained.level == "manoeuvre"
    step_id = trained.step_id if trained is not None else trained_on
    if step_id != env_id:
        raise UserError(f"{what}: the run was trained on {trained_on}, not {env_id} (pass --env {step_id})")
    cls = algo_class(str(cfg["algo"]).lower())
    if params is None:
        model_file, stats_file, chosen = run_files(run_dir, which)
    else:
        model_file, stats_file, chosen = zoo_run_files(run_dir, params, which)
    if not model_file.is_file():
        hint = {"best": " (no best model: the run had no periodic evaluation; use --which final)",
                "pretrained": " (the run's config has no behaviour cloning)"}.get(
            chosen, " (unfinished run? continue it with train.py --resume)" if params is None else
            " (an unfinished rl_zoo3 run saves its model only at the end)")
        raise UserError(f"{what}: no {model_file}{hint}")
    normalize = cfg.get("normalize") is not None
    if normalize and not stats_file.is_file():
        raise UserError(f"{what}: the run normalises observations but {stats_file} is missing")
    from .residual import DEFAULT_BASE, residual_settings

    residual = residual_settings(cfg.get("vec_env_wrapper"))
    details = {"run": str(run_dir), "algo": cfg["algo"], "model": str(model_file), "which": chosen,
               "vecnormalize": str(stats_file) if normalize else None, "residual": residual}

    def make(env):
        import gymnasium as gym
        from stable_baselines3.common.vec_env import DummyVecEnv

        model = load_model(cls, model_file, what)
        vecnorm = None
        if normalize:
            # the statistics' space is the evaluated environment's (the swing's four entries with load_sway)
            setup = getattr(getattr(env, "unwrapped", env), "setup", None)
            shape = {"load_sway": True} if getattr(setup, "load_sway", False) else {}
            vecnorm = load_vecnormalize(stats_file, DummyVecEnv([lambda: gym.make(trained_on, **shape)]), what)
            vecnorm.training = False
            vecnorm.norm_reward = False
        if model.observation_space.shape != env.observation_space.shape:
            raise UserError(f"{what}: the model observes {model.observation_space.shape}, "
                            f"{env_id} gives {env.observation_space.shape}")
        details["timesteps"] = int(model.num_timesteps)
        if manoeuvre_level:
            from .manoeuvre import ManoeuvrePolicy

            return ManoeuvrePolicy(env, TrainedPolicy(model, vecnorm))
        if residual is not None:  # the model learned a correction to a hand-written law: the sum commands
            from .residual import ResidualPolicy

            try:
                return ResidualPolicy(env, TrainedPolicy(model, vecnorm), **residual)
            except (TypeError, ValueError) as e:
                raise UserError(f"{what}: its residual wrapper: {e}") from None
        return TrainedPolicy(model, vecnorm)

    source = f"{cfg['algo']} run {run_dir} ({chosen} model {model_file.relative_to(run_dir)})"
    if manoeuvre_level:
        source += f", trained on {trained_on}: its manoeuvre flown step by step"
    if residual is not None:
        source += f", a correction to {residual.get('base', DEFAULT_BASE)} (agents.residual)"
    return PolicySpec(name=run_dir.name or str(run_dir), kind="run", source=source, make=make, details=details)


#: the reference policy that holds every drive at rest (agents.baselines.HoldStill)
HOLD = "hold"


def hold_spec() -> PolicySpec:
    from .baselines import HoldStill

    return PolicySpec(name=HOLD, kind="baseline", source="reference agents.baselines.HoldStill (every drive held "
                      "at rest: what the disturbances alone do)", make=HoldStill, baseline=HOLD)


#: the suffix of a policy run inside the safety filter (``--policy feedback+filter``)
FILTERED = "+filter"


def resolve_policies(specs: list[str], which: str, env_id: str) -> list[PolicySpec]:
    """Policy specs (baseline names, run folders, DIR@WHICH, each with an optional ``+filter``: the
    policy inside the safety filter, ``details["safety_filter"]``) in the order given; a baseline
    name wins over a folder of that name."""
    from .baselines import BASELINES

    out: list[PolicySpec] = []
    for given in specs:
        filtered = given.endswith(FILTERED) and not Path(given).is_dir()
        spec = given[: -len(FILTERED)] if filtered else given
        if filtered and (spec in ORACLES or spec == FREE_ORACLE):
            raise UserError(f"--policy {given}: an oracle plans on the true crane and is not filtered; "
                            f"give {spec} without {FILTERED}")
        if spec in BASELINES:
            p = baseline_spec(spec)
        elif spec == HOLD:
            p = hold_spec()
        elif spec in ORACLES:
            p = oracle_spec(spec)
        elif spec == FREE_ORACLE:
            p = free_oracle_spec()
        elif Path(spec).is_dir():
            p = run_spec(spec, Path(spec), which, env_id)
        elif "@" in spec and Path(spec.rsplit("@", 1)[0]).is_dir():
            folder, own = spec.rsplit("@", 1)
            if own not in WHICH:
                raise UserError(f"--policy {spec}: unknown model {own!r}; allowed after @: {', '.join(WHICH)}")
            p = run_spec(spec, Path(folder), own, env_id)
            p.name = f"{Path(folder).name or folder}@{own}"
        else:
            raise UserError(f"unknown policy {spec!r}: not a baseline ({', '.join(BASELINES)}), {HOLD}, an oracle "
                            f"({', '.join([*ORACLES, FREE_ORACLE])}) nor a train.py or rl_zoo3 run folder "
                            f"(any of them but the oracles may end in {FILTERED})")
        if filtered:
            p.name += FILTERED
            p.source += ", inside the safety filter"
            p.details["safety_filter"] = True
        if any(q.name == p.name for q in out):
            p.name = given  # two runs with the same folder name: use the paths as given
        if any(q.name == p.name for q in out):
            raise UserError(f"--policy {given} is given twice")
        out.append(p)
    return out
