"""Evaluate trained crane_env policies and the baselines on the same seeded episodes; write a report.

    python evaluate.py --env TruckCrane/Slew-v0 --policy runs/ppo --policy paper --policy max-rate \\
        --episodes 100 --seed 0 --out results/eval            # DIR/report.md, figures, evaluation.json
    python evaluate.py --policy paper --policy shaped --episodes 20 --json   # metrics as JSON only

Policies (--policy, repeatable, at least one):

  paper      the paper's fixed profile (agents.baselines.PaperProfile: smooth start, 0.0675 rad/s)
  max-rate   the same profile shape at the actuator limits (LimitProfile)
  shaped     the limit profile through a ZVD shaper tuned to the dominant mode (ShapedLimitProfile)
  bring-in   slew at the limits while luffing up through the weak sector (BringInProfile, slew only)
  feedback   the closed-loop braking-curve law (BrakingFeedback; the default PPO config's demonstrator)
  <name>     any other key of agents.baselines.BASELINES (e.g. limit_profile)
  DIR        the output folder of a train.py run: the algorithm is read from DIR/config.yml and the
             model from DIR/best_model/best_model.zip (--which best), DIR/model.zip (--which final)
             or DIR/pretrained/model.zip (--which pretrained: the policy right after behaviour
             cloning, when the run's config has pretrain); the default, --which auto, takes the best
             model when the run has one, else the final one. DIR@WHICH picks the model of one
             policy (e.g. --policy runs/ppo@pretrained --policy runs/ppo@final). Observations
             are normalised with the VecNormalize statistics saved beside the model
             (best_model/, pretrained/ or the run folder's vecnormalize.pkl), frozen.
             A baseline name wins over a folder of that name: write ./paper for the folder.

Episode i (i = 0 .. N-1) starts from env.reset(seed=S + i) for every policy, so all policies face
the same cranes, loads and goals. Actions are deterministic.

--out DIR must be new, empty, or a previous evaluation report (it holds evaluation.json), which is
then rewritten; anything else is refused with a one-line error and exit status 2, as are unknown
environment ids or policy names and unreadable run folders. Nothing is written before all
policies have been evaluated. The progress bar goes to stderr; with --json, stdout holds only the
JSON object of the metrics keyed by policy name.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from train import UserError, algo_class, atomic_write_text

#: short policy names of the issue -> keys of agents.baselines.BASELINES
SHORT_NAMES = {"paper": "paper_profile", "max-rate": "limit_profile", "shaped": "zvd_shaped_limit_profile",
               "bring-in": "bring_in_profile", "feedback": "braking_feedback"}
PAPER_KEY = "paper_profile"
#: which model of a run folder (--which, or DIR@WHICH)
WHICH = ("auto", "best", "final", "pretrained")
MAX_RATE_KEY = "limit_profile"
#: evaluation.json marks a folder as an evaluation report (and holds the metrics and episodes)
MARKER = "evaluation.json"
REPORT_KIND = "crane_env evaluation report"
FIG_XI = "xi_vs_time.png"
FIG_MOTION = "slew_radius_vs_time.png"
FIG_TIMES = "completion_time.png"
TRACE_CSV = "figure_episode.csv"
DEFAULT_SETTLE = 5.0  # [s] zero-command window after the stop (residual oscillation)
SUPPORTS = ("S0 rear right", "S1 front right", "S2 front left", "S3 rear left")

METRIC_DEFINITIONS = """\
Metrics (per policy, over the N episodes; times in s, deflections in m, angles in rad in the JSON):

  success_rate                 share of episodes that reach the goal and stop (terminated, is_success)
  tip_over_rate                share that end unstable (two or more supports lifted in a control period,
                               or a diverged integration)
  lift_rate                    share in which at least one support lifted at some time
  conditionally_stable_share   share of all control periods (pooled over the episodes, up to each
                               episode's end) in which exactly one support was lifted
  completion_time_mean/p95     mean and 95th percentile (linear interpolation) of the time of success,
                               over the successful episodes
  bound_ratio_mean             mean over the successful episodes of completion time / the episode's
                               actuator-limited lower bound (agents.baselines.lower_bound_time: the
                               slowest drive's time-optimal rest-to-rest move, stability ignored)
  min_xi_mean/min              per episode the smallest ground deflection of any support at any RK4
                               substep (info["min_xi"]; <= 0 means a support lifted); mean and minimum
                               over the episodes
  max_abs_xi4_mean/max         per episode the largest |xi4| (bearing tilt, static part included) at
                               any substep (info["max_tilt"]); mean and maximum over the episodes
  residual_xi4_mean/p95        residual oscillation after the stop: once an episode has succeeded the
                               same environment is stepped on for --settle seconds (default 5 s)
                               with zero rate commands (the drives are at rest: success needs every
                               rate <= 1 % of its limit), and the residual is max |xi4(t) - xi4_static|
                               over that window, xi4_static being the static-equilibrium tilt of the
                               crane at its final pose (Newton's method on the compiled model); mean
                               and 95th percentile over the successful episodes (undefined otherwise)
  mean_return                  mean undiscounted episode return

Undefined values (no successful episode) are null in the JSON and '-' in the table."""


# ------------------------------------------------------------------------------------------------
# policies
# ------------------------------------------------------------------------------------------------
@dataclass
class PolicySpec:
    name: str  # as shown in the table and keyed in the JSON
    kind: str  # "baseline" or "run"
    source: str  # what it is, for the report
    make: Any  # make(env) -> object with SB3's predict
    baseline: str | None = None  # key of BASELINES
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


def baseline_names() -> dict[str, str]:
    """Every accepted baseline name -> key of BASELINES (short names, the keys, the keys with dashes)."""
    from agents.baselines import BASELINES

    names = dict(SHORT_NAMES)
    for key in BASELINES:
        names.setdefault(key, key)
        names.setdefault(key.replace("_", "-"), key)
    return names


def _baseline_spec(name: str, key: str) -> PolicySpec:
    from agents.baselines import BASELINES

    def make(env):
        try:
            return BASELINES[key](env)
        except ValueError as e:
            raise UserError(f"--policy {name}: {e}") from None

    return PolicySpec(name=name, kind="baseline", source=f"baseline agents.baselines {key}", make=make,
                      baseline=key)


def read_run(run_dir: Path) -> dict[str, Any]:
    """The config.yml of a train.py run folder, checked for what evaluation needs."""
    what = f"--policy {run_dir}"
    cfg_file = run_dir / "config.yml"
    try:
        text = cfg_file.read_text()
    except OSError:
        raise UserError(f"{what}: no readable config.yml (is this a train.py output folder?)") from None
    try:
        cfg = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise UserError(f"{what}: config.yml is not valid YAML ({str(e).splitlines()[0]})") from None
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


def _run_spec(spec: str, run_dir: Path, which: str, env_id: str) -> PolicySpec:
    cfg = read_run(run_dir)
    what = f"--policy {spec}"
    if cfg["env_id"] != env_id:
        raise UserError(f"{what}: the run was trained on {cfg['env_id']}, not {env_id} (pass --env {cfg['env_id']})")
    cls = algo_class(str(cfg["algo"]).lower())
    model_file, stats_file, chosen = run_files(run_dir, which)
    if not model_file.is_file():
        hint = {"best": " (no best model: the run had no periodic evaluation; use --which final)",
                "pretrained": " (the run's config has no pretrain)"}.get(
            chosen, " (unfinished run? continue it with train.py --resume)")
        raise UserError(f"{what}: no {model_file}{hint}")
    normalize = cfg.get("normalize") is not None
    if normalize and not stats_file.is_file():
        raise UserError(f"{what}: the run normalises observations but {stats_file} is missing")
    details = {"run": str(run_dir), "algo": cfg["algo"], "model": str(model_file), "which": chosen,
               "vecnormalize": str(stats_file) if normalize else None}

    def make(env):
        import gymnasium as gym
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        try:
            model = cls.load(str(model_file), device="cpu")
        except Exception as e:  # noqa: BLE001 (a corrupt or foreign zip: one line for the user)
            raise UserError(f"{what}: cannot load {model_file}: {type(e).__name__}: {e}") from None
        vecnorm = None
        if normalize:
            try:
                vecnorm = VecNormalize.load(str(stats_file), DummyVecEnv([lambda: gym.make(env_id)]))
            except Exception as e:  # noqa: BLE001
                raise UserError(f"{what}: cannot load {stats_file}: {type(e).__name__}: {e}") from None
            vecnorm.training = False
            vecnorm.norm_reward = False
        if model.observation_space.shape != env.observation_space.shape:
            raise UserError(f"{what}: the model observes {model.observation_space.shape}, "
                            f"{env_id} gives {env.observation_space.shape}")
        details["timesteps"] = int(model.num_timesteps)
        return TrainedPolicy(model, vecnorm)

    source = f"{cfg['algo']} run {run_dir} ({chosen} model {model_file.relative_to(run_dir)})"
    return PolicySpec(name=run_dir.name or str(run_dir), kind="run", source=source, make=make, details=details)


def resolve_policies(specs: list[str], which: str, env_id: str) -> list[PolicySpec]:
    names = baseline_names()
    out: list[PolicySpec] = []
    for spec in specs:
        if spec in names:
            p = _baseline_spec(spec, names[spec])
        elif Path(spec).is_dir():
            p = _run_spec(spec, Path(spec), which, env_id)
        elif "@" in spec and Path(spec.rsplit("@", 1)[0]).is_dir():
            folder, own = spec.rsplit("@", 1)
            if own not in WHICH:
                raise UserError(f"--policy {spec}: unknown model {own!r}; allowed after @: {', '.join(WHICH)}")
            p = _run_spec(spec, Path(folder), own, env_id)
            p.name = f"{Path(folder).name or folder}@{own}"
        else:
            short = ", ".join(SHORT_NAMES)
            raise UserError(f"unknown policy {spec!r}: not a baseline ({short}, or a key of "
                            "agents.baselines.BASELINES) nor a train.py run folder")
        if any(q.name == p.name for q in out):
            p.name = spec  # two runs with the same folder name: use the paths as given
        if any(q.name == p.name for q in out):
            raise UserError(f"--policy {spec} is given twice")
        out.append(p)
    return out


# ------------------------------------------------------------------------------------------------
# episodes
# ------------------------------------------------------------------------------------------------
@dataclass
class Episode:
    index: int
    seed: int
    success: bool
    tipped: bool
    lifted: bool
    end_time: float  # [s]
    completion_time: float | None  # [s] time of success
    lower_bound: float  # [s]
    min_xi: float  # [m]
    max_abs_xi4: float  # [rad]
    steps: int  # control periods of the episode
    cond_steps: int  # of which conditionally stable
    residual_xi4: float | None  # [rad]
    episode_return: float
    trace: dict[str, np.ndarray] = field(repr=False, default_factory=dict)

    @property
    def bound_ratio(self) -> float | None:
        if self.completion_time is None or not self.lower_bound > 0:
            return None
        return self.completion_time / self.lower_bound

    def record(self) -> dict[str, Any]:
        return _finite_or_none({
            "index": self.index, "seed": self.seed, "success": self.success, "tipped": self.tipped,
            "lifted": self.lifted, "end_time": self.end_time, "completion_time": self.completion_time,
            "lower_bound": self.lower_bound, "bound_ratio": self.bound_ratio, "min_xi": self.min_xi,
            "max_abs_xi4": self.max_abs_xi4, "conditionally_stable_steps": self.cond_steps,
            "steps": self.steps, "residual_xi4": self.residual_xi4, "return": self.episode_return})


class _Recorder:
    """Per control period: observation, stability class, operating values and rates."""

    def __init__(self, base):
        self.base = base
        self.obs, self.cls, self.u, self.ud = [], [], [], []
        self.info: dict[str, Any] = {}

    def __call__(self, obs, info) -> None:
        u, ud = self.base.operating_values
        self.obs.append(np.asarray(obs, dtype=np.float32))
        self.cls.append(int(info["stability_class"]))
        self.u.append(u[:4])
        self.ud.append(ud[:4])
        self.info = info

    def arrays(self, n_episode: int, dt: float) -> dict[str, np.ndarray]:
        from crane_env.envs.observation import decode_observation

        d = decode_observation(np.array(self.obs), self.base.config)
        u, ud = np.array(self.u), np.array(self.ud)
        return {"t": np.arange(len(self.obs)) * dt, "xi": d["xi"], "xi4": d["xi4"],
                "stability_class": np.array(self.cls, dtype=np.int8), "theta1": u[:, 0], "theta2": u[:, 1],
                "radius": d["radius"], "rates": ud, "settling": np.arange(len(self.obs)) > n_episode}


def settle(base, seconds: float, recorder: _Recorder) -> float:
    """Residual oscillation (module doc): step on with zero commands for ``seconds`` after the stop;
    max |xi4 - xi4_static| over the window, the static tilt at the final pose."""
    from crane_env.envs import core as C

    zero = np.zeros(4)
    n = max(int(round(seconds / base.config.dt)), 1)
    x4 = [float(base.state[4])]
    for _ in range(n):
        obs, _, _, _, info = base.step(zero)
        recorder(obs, info)
        x4.append(float(base.state[4]))
    u, _ = base.operating_values
    q = np.zeros(5)
    ok = C.static_state(base.parameter_vector, u, q, False)
    ref = float(q[4]) if ok else float(np.mean(x4[len(x4) // 2:]))  # no equilibrium found: late mean
    return float(np.max(np.abs(np.array(x4) - ref)))


def run_policy_episode(env, policy, index: int, seed: int, settle_s: float) -> Episode:
    from agents.evaluate import run_episode
    from crane_env.physics.stability import STABILITY_NAMES

    base = env.unwrapped
    rec = _Recorder(base)
    r = run_episode(env, policy, seed, on_step=rec)
    info = rec.info
    n = len(rec.obs) - 1  # control periods of the episode (the first entry is the reset)
    cls = np.array(rec.cls[1:])
    residual = settle(base, settle_s, rec) if r.success else None
    worst = STABILITY_NAMES.index(info["worst_stability"])
    return Episode(index=index, seed=seed, success=r.success, tipped=worst == 2, lifted=worst >= 1,
                   end_time=r.time, completion_time=r.time if r.success else None,
                   lower_bound=r.lower_bound, min_xi=r.min_xi, max_abs_xi4=float(info["max_tilt"]),
                   steps=n, cond_steps=int(np.sum(cls == 1)), residual_xi4=residual,
                   episode_return=r.episode_return, trace=rec.arrays(n, base.config.dt))


def _mean(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def _p95(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.percentile(v, 95)) if v else None


def summarize(spec: PolicySpec, episodes: list[Episode]) -> dict[str, Any]:
    steps = sum(e.steps for e in episodes)
    ok = [e for e in episodes if e.success]
    return _finite_or_none({
        "source": spec.source,
        "episodes": len(episodes),
        "success_rate": float(np.mean([e.success for e in episodes])),
        "tip_over_rate": float(np.mean([e.tipped for e in episodes])),
        "lift_rate": float(np.mean([e.lifted for e in episodes])),
        "conditionally_stable_share": sum(e.cond_steps for e in episodes) / steps if steps else 0.0,
        "completion_time_mean": _mean(e.completion_time for e in ok),
        "completion_time_p95": _p95(e.completion_time for e in ok),
        "bound_ratio_mean": _mean(e.bound_ratio for e in ok),
        "lower_bound_mean": float(np.mean([e.lower_bound for e in episodes])),
        "min_xi_mean": float(np.mean([e.min_xi for e in episodes])),
        "min_xi_min": float(np.min([e.min_xi for e in episodes])),
        "max_abs_xi4_mean": float(np.mean([e.max_abs_xi4 for e in episodes])),
        "max_abs_xi4_max": float(np.max([e.max_abs_xi4 for e in episodes])),
        "residual_xi4_mean": _mean(e.residual_xi4 for e in ok),
        "residual_xi4_p95": _p95(e.residual_xi4 for e in ok),
        "mean_return": float(np.mean([e.episode_return for e in episodes])),
    })


def _finite_or_none(d: dict[str, Any]) -> dict[str, Any]:
    """NaN or inf (not JSON) as None."""
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in d.items()}


def figure_episode(specs: list[PolicySpec], results: dict[str, list[Episode]], forced: int | None):
    """(episode index, why): the first episode in which max-rate lifts a support, else the first in
    which any policy does, else episode 0; --figure-episode overrides."""
    if forced is not None:
        return forced, "chosen with --figure-episode"
    n = len(next(iter(results.values())))
    order = sorted(specs, key=lambda s: s.baseline != MAX_RATE_KEY)  # max-rate first, then as given
    for s in order:
        for i in range(n):
            if results[s.name][i].lifted:
                return i, f"the first episode in which {s.name} lifts a support"
    return 0, "no policy lifts a support in any episode: the first episode"


# ------------------------------------------------------------------------------------------------
# figures and report
# ------------------------------------------------------------------------------------------------
def _shade(ax, tr) -> None:
    cls = tr["stability_class"]
    xt = ax.get_xaxis_transform()
    if (cls == 1).any():
        ax.fill_between(tr["t"], 0, 1, where=cls == 1, transform=xt, color="tab:red", alpha=0.15, step="mid",
                        lw=0, label="conditionally stable")
    if (cls == 2).any():
        ax.fill_between(tr["t"], 0, 1, where=cls == 2, transform=xt, color="black", alpha=0.3, step="mid",
                        lw=0, label="unstable")
    if tr["settling"].any():
        t0 = tr["t"][~tr["settling"]][-1]
        ax.axvline(t0, color="0.3", ls="--", lw=0.8, label="stop (success), then zero commands")


def plot_xi(path: Path, pair: list[tuple[str, Episode]], why: str) -> None:
    import matplotlib.pyplot as plt

    cols = len(pair)
    fig, axes = plt.subplots(2, cols, figsize=(6.0 * cols, 6.5), sharex="col", sharey="row", squeeze=False)
    for c, (name, ep) in enumerate(pair):
        tr = ep.trace
        ax = axes[0, c]
        for i in range(4):
            ax.plot(tr["t"], tr["xi"][:, i] * 1e3, lw=1.0, label=f"xi{i} ({SUPPORTS[i]})")
        ax.axhline(0.0, color="k", lw=0.6)
        _shade(ax, tr)
        ax.set_title(f"{name}: episode {ep.index} (seed {ep.seed})")
        ax.set_ylabel("ground deflection xi0..xi3 [mm]")
        ax = axes[1, c]
        ax.plot(tr["t"], tr["xi4"] * 1e3, color="tab:purple", lw=1.0, label="xi4")
        _shade(ax, tr)
        ax.set_ylabel("bearing tilt xi4 [mrad]")
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[1, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"Ground deflections and bearing tilt ({why}); <= 0 mm: support lifted", fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def plot_motion(path: Path, runs: list[tuple[str, Episode]]) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True)
    for name, ep in runs:
        tr = ep.trace
        k = ~tr["settling"]  # the episode only, not the zero-command window after the stop
        line, = axes[0].plot(tr["t"][k], np.degrees(tr["theta1"][k]), lw=1.2, label=name)
        axes[1].plot(tr["t"][k], tr["radius"][k], lw=1.2, color=line.get_color())
        if ep.completion_time is not None:
            for ax in axes:
                ax.axvline(ep.completion_time, color=line.get_color(), ls=":", lw=0.8)
    ep0 = runs[0][1]
    axes[0].set_ylabel("slew angle theta1 [deg]")
    axes[1].set_ylabel("load radius [m]")
    axes[1].set_xlabel("time [s]")
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"Episode {ep0.index} (seed {ep0.seed}); dotted: time of success", fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def plot_times(path: Path, results: dict[str, list[Episode]]) -> None:
    import matplotlib.pyplot as plt

    names = list(results)
    data = [[e.completion_time for e in eps if e.completion_time is not None] for eps in results.values()]
    bound = [e.lower_bound for e in next(iter(results.values()))]
    labels = [f"{n}\n({len(d)} of {len(results[n])})" for n, d in zip(names, data, strict=True)]
    fig, ax = plt.subplots(figsize=(1.6 * (len(names) + 1) + 2.0, 4.5))
    pos = np.arange(1, len(names) + 2)
    series = [*data, bound]
    for p, d in zip(pos, series, strict=True):
        if d:
            ax.boxplot([d], positions=[p], widths=0.5, whis=(5, 95), showmeans=True)
    ax.set_xticks(pos, [*labels, "lower bound\n(all)"], fontsize=8)
    ax.set_xlim(0.4, pos[-1] + 0.6)
    ax.set_ylabel("completion time [s]")
    ax.set_title("Completion time of the successful episodes (box: quartiles, whiskers: 5-95 %, "
                 "triangle: mean)", fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def _fmt(v, kind: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if kind == "pct":
        return f"{100 * v:.0f} %" if v == 0 or v >= 0.01 else f"{100 * v:.2f} %"
    if kind == "s":
        return f"{v:.1f}"
    if kind == "x":
        return f"{v:.2f}"
    if kind == "mm":
        return f"{v * 1e3:.2f}"
    if kind == "mrad":
        return f"{v * 1e3:.3f}" if abs(v) < 1e-3 else f"{v * 1e3:.2f}"
    return str(v)


TABLE = (("success", "success_rate", "pct"), ("tip-over", "tip_over_rate", "pct"),
         ("any lift", "lift_rate", "pct"), ("time cond. stable", "conditionally_stable_share", "pct"),
         ("completion mean [s]", "completion_time_mean", "s"), ("completion p95 [s]", "completion_time_p95", "s"),
         ("/ bound", "bound_ratio_mean", "x"), ("min xi mean [mm]", "min_xi_mean", "mm"),
         ("min xi worst [mm]", "min_xi_min", "mm"), ("max abs(xi4) mean [mrad]", "max_abs_xi4_mean", "mrad"),
         ("max abs(xi4) worst [mrad]", "max_abs_xi4_max", "mrad"),
         ("residual xi4 mean [mrad]", "residual_xi4_mean", "mrad"),
         ("residual xi4 p95 [mrad]", "residual_xi4_p95", "mrad"))


def metrics_table(metrics: dict[str, dict[str, Any]]) -> str:
    head = "| policy | " + " | ".join(h for h, _, _ in TABLE) + " |"
    rule = "|---|" + "---:|" * len(TABLE)
    rows = ["| " + name + " | " + " | ".join(_fmt(m[k], f) for _, k, f in TABLE) + " |"
            for name, m in metrics.items()]
    return "\n".join([head, rule, *rows])


def report_md(meta: dict[str, Any], specs: list[PolicySpec], metrics: dict[str, dict[str, Any]],
              fig: dict[str, Any]) -> str:
    n, s = meta["episodes"], meta["seed"]
    lines = [
        f"# Evaluation on {meta['env_id']}",
        "",
        "Produced by",
        "",
        f"    {meta['command']}",
        "",
        f"{n} episodes: episode i starts from `env.reset(seed={s} + i)`, seeds {s}..{s + n - 1}, the same "
        f"episodes for every policy; deterministic actions. Written {meta['written']}, "
        f"evaluation took {meta['seconds']:.0f} s.",
        "",
        "## Policies",
        "",
        "| policy | what |",
        "|---|---|",
    ]
    for p in specs:
        what = p.source
        if p.kind == "run":
            d = p.details
            norm = f", observations normalised with `{d['vecnormalize']}`" if d["vecnormalize"] else ""
            what = f"{d['algo']} run `{d['run']}`: {d['which']} model `{d['model']}` ({d['timesteps']} steps){norm}"
        lines.append(f"| {p.name} | {what} |")
    lines += ["", "## Metrics", "", metrics_table(metrics), "",
              f"Full metrics and every episode: [`{MARKER}`]({MARKER}).", "",
              "## Definitions", "", "```", METRIC_DEFINITIONS, "```", "",
              "## Figures", "",
              f"Figures 1 and 2 show episode {fig['index']} (seed {fig['seed']}): {fig['why']}. "
              f"Their data: [`{TRACE_CSV}`]({TRACE_CSV}).", "",
              f"**Figure 1.** Ground deflections xi0..xi3 and bearing tilt xi4 against time, "
              f"{fig['pair']} (after the paper's Figs. 6-7). Shaded: a support lifted (conditionally "
              "stable); dashed: the stop, after which the crane is held with zero commands for the "
              "residual-oscillation window.", "",
              f"![xi against time]({FIG_XI})", "",
              "**Figure 2.** Slew angle and load radius against time, every policy, same episode.", "",
              f"![slew angle and radius]({FIG_MOTION})", "",
              "**Figure 3.** Completion time of the successful episodes per policy, with the "
              "actuator-limited lower bound of all episodes.", "",
              f"![completion time]({FIG_TIMES})", ""]
    v = meta["versions"]
    lines.append("Versions: " + ", ".join(f"{k} {val}" for k, val in v.items()) + ".")
    return "\n".join(lines) + "\n"


def trace_csv(runs: list[tuple[str, Episode]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["policy", "t_s", "xi0_m", "xi1_m", "xi2_m", "xi3_m", "xi4_rad", "stability_class",
                "theta1_rad", "theta2_rad", "radius_m", "rate_theta1", "rate_theta2", "rate_eta1",
                "rate_eta2", "after_stop"])
    for name, ep in runs:
        tr = ep.trace
        for k in range(tr["t"].size):
            w.writerow([name, f"{tr['t'][k]:.1f}", *(f"{x:.6g}" for x in tr["xi"][k]), f"{tr['xi4'][k]:.6g}",
                        int(tr["stability_class"][k]), f"{tr['theta1'][k]:.6g}", f"{tr['theta2'][k]:.6g}",
                        f"{tr['radius'][k]:.6g}", *(f"{x:.6g}" for x in tr["rates"][k]),
                        int(tr["settling"][k])])
    return buf.getvalue()


def check_out_dir(out: Path) -> None:
    """Accept a new or empty folder or a previous report; refuse anything else (before any work)."""
    if not out.exists():
        return
    if not out.is_dir():
        raise UserError(f"--out {out} exists and is not a folder")
    if not any(out.iterdir()):
        return
    try:
        data = json.loads((out / MARKER).read_text())
    except (OSError, ValueError):
        data = None
    if isinstance(data, dict) and data.get("kind") == REPORT_KIND:
        return
    if (out / "config.yml").exists():
        raise UserError(f"--out {out} holds a train.py run, not an evaluation report; choose another folder")
    raise UserError(f"--out {out} is not empty and holds no evaluation report ({MARKER}); choose another folder")


def write_report(out: Path, meta, specs, metrics, results, fig_index: int, why: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    names = [s.name for s in specs]
    paper = next((s.name for s in specs if s.baseline == PAPER_KEY), None)
    learned = next((s.name for s in specs if s.kind == "run"), None) or next(
        (s.name for s in specs if s.name != paper), None)
    pair = [n for n in (learned, paper) if n is not None]
    pair_text = " beside ".join(pair) if len(pair) == 2 else pair[0]
    runs = [(n, results[n][fig_index]) for n in names]
    ep = runs[0][1]
    fig = {"index": fig_index, "seed": ep.seed, "why": why, "pair": pair_text}
    doc = {"kind": REPORT_KIND, **meta, "figure_episode": fig, "metric_definitions": METRIC_DEFINITIONS,
           "metrics": metrics, "episodes_by_policy": {n: [e.record() for e in results[n]] for n in names}}
    atomic_write_text(out / MARKER, json.dumps(doc, indent=1) + "\n")
    plot_xi(out / FIG_XI, [(n, results[n][fig_index]) for n in pair], why)
    plot_motion(out / FIG_MOTION, runs)
    plot_times(out / FIG_TIMES, results)
    atomic_write_text(out / TRACE_CSV, trace_csv(runs))
    atomic_write_text(out / "report.md", report_md(meta, specs, metrics, fig))


# ------------------------------------------------------------------------------------------------
# main
# ------------------------------------------------------------------------------------------------
def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="evaluate.py", description=__doc__, epilog=METRIC_DEFINITIONS,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="TruckCrane/Slew-v0", help="Gymnasium id (default %(default)s)")
    p.add_argument("--policy", action="append", required=True, metavar="P",
                   help="a baseline name or a train.py run folder (repeat for more policies)")
    p.add_argument("--episodes", type=int, default=100, help="episodes per policy (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="episode i uses seed S + i (default %(default)s)")
    p.add_argument("--out", metavar="DIR", help="report folder: report.md, PNG figures, evaluation.json")
    p.add_argument("--json", action="store_true", help="print only the metrics, as JSON keyed by policy")
    p.add_argument("--which", choices=WHICH, default="auto",
                   help="model of a run: best_model/best_model.zip, model.zip, or best if present "
                        "(default %(default)s)")
    p.add_argument("--settle", type=float, default=DEFAULT_SETTLE,
                   help="zero-command window after the stop for the residual oscillation [s] "
                        "(default %(default)s)")
    p.add_argument("--figure-episode", type=int, metavar="I",
                   help="episode of figures 1-2 (default: the first in which max-rate lifts a support)")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be >= 1")
    if not args.settle > 0:
        p.error("--settle must be positive")
    if args.figure_episode is not None and not 0 <= args.figure_episode < args.episodes:
        p.error(f"--figure-episode must be in 0..{args.episodes - 1}")
    if args.threads < 1:
        p.error("--threads must be >= 1")
    return args


def evaluate(args, argv: list[str]) -> dict[str, dict[str, Any]]:
    import gymnasium as gym
    from tqdm import tqdm

    import crane_env  # noqa: F401  (registers the ids)
    from crane_env.envs import ENV_IDS

    if args.env not in ENV_IDS:
        raise UserError(f"unknown environment id {args.env!r}; crane_env provides: {', '.join(ENV_IDS)}")
    out = Path(args.out) if args.out else None
    if out is not None:
        check_out_dir(out)
    specs = resolve_policies(args.policy, args.which, args.env)
    if any(s.kind == "run" for s in specs):
        import torch

        torch.set_num_threads(args.threads)
    env = gym.make(args.env)
    policies = [s.make(env) for s in specs]  # loads models: errors before any episode
    t0 = time.perf_counter()
    results: dict[str, list[Episode]] = {}
    with tqdm(total=len(specs) * args.episodes, file=sys.stderr, disable=args.no_progress,
              desc="episodes", unit="ep") as bar:
        for spec, policy in zip(specs, policies, strict=True):
            bar.set_postfix_str(spec.name)
            eps = []
            for i in range(args.episodes):
                eps.append(run_policy_episode(env, policy, i, args.seed + i, args.settle))
                bar.update()
            results[spec.name] = eps
    env.close()
    seconds = time.perf_counter() - t0
    metrics = {s.name: summarize(s, results[s.name]) for s in specs}
    if out is not None:
        import train

        fig_index, why = figure_episode(specs, results, args.figure_episode)
        meta = {"env_id": args.env, "episodes": args.episodes, "seed": args.seed,
                "seeds": [args.seed + i for i in range(args.episodes)], "settle_seconds": args.settle,
                "which": args.which, "policies": {s.name: {"kind": s.kind, "source": s.source, **s.details}
                                                  for s in specs},
                "command": "python evaluate.py " + shlex.join(argv),
                "written": time.strftime("%Y-%m-%d %H:%M:%S %z"), "seconds": seconds,
                "versions": train._versions()}
        write_report(out, meta, specs, metrics, results, fig_index, why)
    return metrics


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    try:
        metrics = evaluate(args, argv)
    except UserError as e:
        print(f"evaluate.py: error: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        print(metrics_table(metrics))
    if args.out:
        print(f"report: {Path(args.out) / 'report.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
