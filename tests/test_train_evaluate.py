"""train.py and evaluate.py end to end: a tiny training run that is interrupted and resumed, what its
folder holds, evaluation against the paper's profile with the report, config parsing, the
bad-input errors of both commands (one line, exit status 2, nothing written or overwritten) and
the run folders of issue 9 (interrupted or failed starts restart, broken checkpoints are refused).

No test trains to convergence: the run is 4,096 steps of a 16x16 PPO on four cranes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import evaluate as ev  # noqa: E402  (top-level scripts of the repository)
import train  # noqa: E402
from agents import callbacks, report, runs  # noqa: E402
from agents.io import UserError  # noqa: E402

ENV = "TruckCrane/Slew-v0"
#: a Zoo-format config small enough for seconds of training (rollouts of 4 x 64 steps). SB3's
#: DummyVecEnv rather than the compiled batch: four cranes gain nothing from the batch's parallel
#: loop, which slows down several-fold when another process keeps both cores busy.
TINY = f"""\
{ENV}:
  policy: MlpPolicy
  vec_env: dummy
  n_envs: 4
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  n_steps: 64
  batch_size: 64
  n_epochs: 1
  learning_rate: lin_3e-4
  policy_kwargs: "dict(net_arch=[16, 16], activation_fn=nn.Tanh)"
"""
TOTAL = 4096
CHECKPOINT = 1024
STOP_AT = 2300  # the interruption, mid-rollout: the latest checkpoint is at 2048 steps


class Interrupted(Exception):
    """Stands for a killed training process: raised from inside model.learn."""


def _interrupting(at: int, exc: type[BaseException] = Interrupted):
    """callbacks.run_callbacks plus one that raises ``exc`` once ``at`` steps are reached."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    original = callbacks.run_callbacks

    class Stop(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= at:
                raise exc(self.num_timesteps)
            return True

    def with_stop(cfg, out, eval_env, *args):
        return CallbackList([original(cfg, out, eval_env, *args), Stop()])

    return with_stop


def snapshot(root: Path) -> dict[str, object]:
    """Every file (bytes, mtime) and folder below root."""
    snap: dict[str, object] = {}
    for p in sorted(root.rglob("*")):
        key = str(p.relative_to(root))
        snap[key] = (p.read_bytes(), p.stat().st_mtime_ns) if p.is_file() else "dir"
    return snap


def one_line_error(err: str, prog: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"{prog}: error: "), lines[0]
    return lines[0]


# ------------------------------------------------------------------------------------------------
# a tiny run: trained, interrupted, resumed
# ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("train")
    cfg = tmp / "tiny.yml"
    cfg.write_text(TINY)
    out = tmp / "ppo_tiny"
    argv = ["--env", ENV, "--algo", "ppo", "--config", str(cfg), "--timesteps", str(TOTAL), "--seed", "0",
            "--out", str(out), "--eval-freq", "1024", "--eval-episodes", "1",
            "--checkpoint-freq", str(CHECKPOINT), "--no-progress"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(callbacks, "run_callbacks", _interrupting(STOP_AT))
        with pytest.raises(Interrupted):
            train.main(argv)
    interrupted = {
        "latest": json.loads((out / "checkpoints" / "latest.json").read_text()),
        "has_model": (out / "model.zip").exists(),
        "files": sorted(str(p.relative_to(out)) for p in out.rglob("*")),
    }
    assert train.main(["--resume", str(out), "--no-progress"]) == 0
    return {"out": out, "interrupted": interrupted, "config": cfg}


def test_interrupted_run_resumes_to_exactly_the_configured_step_count(run):
    from stable_baselines3 import PPO

    out, before = run["out"], run["interrupted"]
    assert not before["has_model"]  # the interruption came before the final save
    assert before["latest"]["steps"] == 2 * CHECKPOINT
    assert "config.yml" in before["files"]
    latest = json.loads((out / "checkpoints" / "latest.json").read_text())
    assert latest["steps"] == TOTAL
    assert (out / "checkpoints" / latest["model"]).is_file()
    assert (out / "checkpoints" / latest["vecnormalize"]).is_file()
    assert PPO.load(out / "model.zip", device="cpu").num_timesteps == TOTAL
    summary = json.loads((out / "train_summary.json").read_text())
    assert summary["timesteps"] == TOTAL
    # the total training time includes the interrupted part, recorded at its last checkpoint
    assert before["latest"]["train_seconds"] > 0
    assert summary["train_seconds_total"] == pytest.approx(before["latest"]["train_seconds"]
                                                           + summary["train_seconds"])
    # the resumed run kept the checkpoint grid of the interrupted one
    steps = sorted(int(p.name.split("_")[1]) for p in (out / "checkpoints").glob("model_*_steps.zip"))
    assert all(s % CHECKPOINT == 0 for s in steps), steps


def test_run_folder_holds_the_configured_run(run):
    """The files of the run hold what the config says: the model's hyperparameters and network, the
    VecNormalize settings and the number of observations it saw, a checkpoint every CHECKPOINT
    steps holding a model of that step count, and a best model from the periodic evaluation."""
    import numpy as np
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    out = run["out"]
    cfg = runs.RunConfig(**yaml.safe_load((out / "config.yml").read_text()))
    assert (cfg.env_id, cfg.algo, cfg.seed, cfg.total_timesteps, cfg.n_envs) == (ENV, "ppo", 0, TOTAL, 4)
    assert cfg.policy_kwargs == {"net_arch": [16, 16], "activation_fn": "nn.Tanh"}
    model = PPO.load(out / "model.zip", device="cpu")
    assert (model.n_steps, model.batch_size, model.n_epochs, model.n_envs) == (64, 64, 1, 4)
    assert (model.lr_schedule(1.0), model.lr_schedule(0.5)) == (pytest.approx(3e-4), pytest.approx(1.5e-4))
    hidden = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    assert [m.out_features for m in hidden] == [16, 16]
    assert any(isinstance(m, torch.nn.Tanh) for m in model.policy.mlp_extractor.policy_net)
    import gymnasium as gym

    norm = VecNormalize.load(str(out / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make(ENV)]))
    assert (norm.norm_obs, norm.norm_reward, norm.clip_obs) == (True, True, 10.0)
    # every step's 4 observations, plus the 4 of the reset of each of the two processes
    assert norm.obs_rms.count == pytest.approx(TOTAL + 2 * 4, abs=1e-3)
    steps = sorted(int(p.name.split("_")[1]) for p in (out / "checkpoints").glob("model_*_steps.zip"))
    assert steps == [CHECKPOINT, 2 * CHECKPOINT, 3 * CHECKPOINT, 4 * CHECKPOINT]
    for s in steps:
        assert PPO.load(out / "checkpoints" / f"model_{s}_steps.zip", device="cpu").num_timesteps == s
        assert (out / "checkpoints" / f"vecnormalize_{s}_steps.pkl").is_file()
    # evaluations every 1024 steps; this process (the resumed one) logged those after 2048
    ev_log = np.load(out / "eval" / "evaluations.npz")
    assert list(ev_log["timesteps"]) == [3 * CHECKPOINT, 4 * CHECKPOINT]
    assert ev_log["results"].shape == (2, 1)
    best = PPO.load(out / "best_model" / "best_model.zip", device="cpu").num_timesteps
    assert best in (CHECKPOINT, 2 * CHECKPOINT, 3 * CHECKPOINT, 4 * CHECKPOINT)
    assert (out / "best_model" / "vecnormalize.pkl").is_file()
    assert len(list((out / "tb").rglob("events.out.tfevents.*"))) == 2  # one per process


def test_resuming_a_finished_run_is_refused_and_changes_nothing(run, capsys):
    out = run["out"]
    before = snapshot(out)
    assert train.main(["--resume", str(out), "--no-progress"]) == 2
    assert "has finished" in one_line_error(capsys.readouterr().err, "train.py")
    assert snapshot(out) == before


def test_evaluate_a_run_beside_the_paper_profile_writes_the_report(run, tmp_path, capsys):
    out, rep = run["out"], tmp_path / "report"
    argv = ["--env", ENV, "--policy", str(out), "--policy", "paper", "--episodes", "2", "--seed", "3",
            "--out", str(rep), "--json", "--no-progress"]
    assert ev.main(argv) == 0
    captured = capsys.readouterr()
    metrics = json.loads(captured.out)  # stdout holds the JSON only
    assert list(metrics) == [out.name, "paper"]
    for m in metrics.values():
        assert m["episodes"] == 2
        for key in ("success_rate", "tip_over_rate", "conditionally_stable_share", "completion_time_mean",
                    "completion_time_p95", "bound_ratio_mean", "min_xi_mean", "max_abs_xi4_max",
                    "residual_xi4_mean", "residual_xi4_p95"):
            assert key in m
    paper = metrics["paper"]
    assert paper["success_rate"] == 1.0
    assert paper["bound_ratio_mean"] > 1.0
    assert 0.0 < paper["residual_xi4_mean"] < paper["max_abs_xi4_max"]
    assert "best model" in metrics[out.name]["source"]

    text = (rep / "report.md").read_text()
    assert "| policy | success | clean success | tip-over |" in text
    assert "seeds 3..4" in text and "python evaluate.py --env" in text
    assert "residual oscillation" in text
    for png in (report.FIG_XI, report.FIG_MOTION, report.FIG_TIMES, report.FIG_SAFETY):
        assert f"]({png})" in text
        assert (rep / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((rep / report.MARKER).read_text())
    assert doc["kind"] == report.REPORT_KIND and doc["seeds"] == [3, 4]
    assert doc["metrics"] == metrics
    assert [e["seed"] for e in doc["episodes_by_policy"]["paper"]] == [3, 4]

    # a previous report folder may be rewritten; --which final takes model.zip
    assert ev.main(["--policy", str(out), "--policy", "max-rate", "--episodes", "1", "--out", str(rep),
                    "--which", "final", "--no-progress"]) == 0
    doc = json.loads((rep / report.MARKER).read_text())
    assert list(doc["metrics"]) == [out.name, "max-rate"]
    assert doc["policies"][out.name]["model"] == str(out / "model.zip")


def test_evaluate_refuses_an_out_folder_holding_something_else(run, tmp_path, capsys):
    out = run["out"]
    before = snapshot(out)
    assert ev.main(["--policy", "paper", "--episodes", "1", "--out", str(out), "--no-progress"]) == 2
    assert "holds a train.py run" in one_line_error(capsys.readouterr().err, "evaluate.py")
    assert snapshot(out) == before
    other = tmp_path / "notes"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    before = snapshot(other)
    assert ev.main(["--policy", "paper", "--episodes", "1", "--out", str(other), "--no-progress"]) == 2
    one_line_error(capsys.readouterr().err, "evaluate.py")
    assert snapshot(other) == before


def _fake_run(root: Path, config_text: str | None) -> Path:
    d = root / "fake_run"
    d.mkdir()
    if config_text is not None:
        (d / "config.yml").write_text(config_text)
    return d


@pytest.mark.parametrize("case,needle", [
    ("unknown name", "unknown policy"),
    ("no config", "no readable config.yml"),
    ("malformed config", "not valid YAML"),
    ("not a run", "does not describe a train.py run"),
    ("unknown algo", "unknown algorithm"),
    ("other env", "was trained on TruckCrane/Luff-v0"),
    ("no model", "model.zip"),
    ("no pretrained model", "has no behaviour cloning"),
    ("unknown model after @", "allowed after @"),
])
def test_evaluate_refuses_bad_policies(tmp_path, capsys, case, needle):
    no_model = f"algo: ppo\nenv_id: {ENV}\nnormalize: null\n"
    configs = {"no config": None, "malformed config": "algo: [ppo\n", "not a run": "- 1\n- 2\n",
               "unknown algo": f"algo: a2c\nenv_id: {ENV}\n", "other env": "algo: ppo\nenv_id: TruckCrane/Luff-v0\n",
               "no model": no_model, "no pretrained model": no_model, "unknown model after @": no_model}
    policy = "no-such-policy" if case == "unknown name" else str(_fake_run(tmp_path, configs[case]))
    if case == "no pretrained model":
        policy += "@pretrained"
    elif case == "unknown model after @":
        policy += "@latest"
    rep = tmp_path / "rep"
    before = snapshot(tmp_path)
    assert ev.main(["--policy", "paper", "--policy", policy, "--episodes", "1", "--out", str(rep),
                    "--no-progress"]) == 2
    assert needle in one_line_error(capsys.readouterr().err, "evaluate.py")
    assert snapshot(tmp_path) == before  # no report folder created


def test_a_baseline_has_one_name_everywhere():
    """The key of BASELINES is the class's name, the --policy name of evaluate.py, the --policies
    name of python -m agents.evaluate and the key of both reports; former names still resolve."""
    import gymnasium as gym

    from agents.baselines import BASELINES, FORMER_NAMES
    from agents.policies import resolve_policies

    assert list(BASELINES) == ["paper", "max-rate", "shaped", "bring-in", "feedback", "lmi", "lmi-keep", "lmi-pass"]
    env = gym.make(ENV)
    for name, make in BASELINES.items():
        assert make(env).name == name
    assert [p.name for p in resolve_policies(list(BASELINES), "auto", ENV)] == list(BASELINES)
    # every baseline of the earlier versions (all but lmi) still resolves from its former name
    assert [p.name for p in resolve_policies(list(FORMER_NAMES), "auto", ENV)] == list(BASELINES)[:5]
    assert {FORMER_NAMES[k]: BASELINES[k] for k in FORMER_NAMES} == {k: BASELINES[k] for k in list(BASELINES)[:5]}
    assert "limit_profile" in BASELINES and "no-such" not in BASELINES


# ------------------------------------------------------------------------------------------------
# train.py: config parsing and bad input
# ------------------------------------------------------------------------------------------------
def test_zoo_policy_kwargs_strings_parse():
    import torch.nn as nn

    parse = runs.parse_kwargs_string
    assert parse("dict(net_arch=[64, 64], activation_fn=nn.Tanh)", "pk") == {
        "net_arch": [64, 64], "activation_fn": nn.Tanh}
    assert parse("dict(net_arch=dict(pi=[64, 64], vf=[32]), log_std_init=-0.5, ortho_init=False)", "pk") == {
        "net_arch": {"pi": [64, 64], "vf": [32]}, "log_std_init": -0.5, "ortho_init": False}
    assert parse("{'norm_obs': True, 'clip_obs': 10.0}", "normalize") == {"norm_obs": True, "clip_obs": 10.0}


@pytest.mark.parametrize("text", [
    "__import__('os')",
    "__import__('os').system('true')",
    "dict(a=__import__('os'))",
    "os.system('true')",
    "dict(activation_fn=nn.NoSuchLayer)",
    "dict(f=lambda: 0)",
    "dict(1, 2)",
    "[64, 64]",
    "dict(net_arch=[64,",
])
def test_unsafe_or_malformed_kwargs_strings_are_refused(text):
    with pytest.raises(UserError):
        runs.parse_kwargs_string(text, "policy_kwargs")


def _build(config, **kw):
    kw.setdefault("timesteps", 2000)
    return runs.build_config(kw.pop("env", ENV), kw.pop("algo", "ppo"), config=config, **kw)


def test_a_zoo_config_file_builds_the_run_config(tmp_path):
    cfg = tmp_path / "tiny.yml"
    cfg.write_text(TINY)
    with pytest.raises(UserError, match="no n_timesteps"):
        _build(cfg, timesteps=None)  # the file has no n_timesteps: --timesteps is then required
    rc = _build(cfg, n_envs=2, timesteps=1000)
    assert (rc.env_id, rc.algo, rc.n_envs, rc.policy, rc.total_timesteps) == (ENV, "ppo", 2, "MlpPolicy", 1000)
    assert rc.policy_kwargs == {"net_arch": [16, 16], "activation_fn": "nn.Tanh"}
    assert rc.normalize == {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0}
    assert rc.algo_kwargs == {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "learning_rate": "lin_3e-4"}
    assert (rc.vec_env, rc.env_kwargs, rc.pretrain) == ("dummy", {}, None)


#: the default PPO config's entry, copied by hand from agents/hyperparams/ppo.yml
PPO_SLEW = {"n_steps": 128, "batch_size": 2048, "n_epochs": 5, "gamma": 0.99, "gae_lambda": 0.95, "ent_coef": 0.0,
            "clip_range": 0.2, "max_grad_norm": 0.5}


#: every shipped Zoo file: one per algorithm, and variants in folders beside them (filtered/ppo.yml)
SHIPPED = sorted((ROOT / "agents" / "hyperparams").rglob("*.yml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT / "agents" / "hyperparams")))
def test_every_shipped_hyperparameter_file_reaches_the_algorithm(path):
    """Each entry of each shipped file builds a model whose hyperparameters are the file's numbers
    (read back from the SB3 model, not from the parser), its networks the file's sizes."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv

    for env_id, entry in yaml.safe_load(path.read_text()).items():
        rc = runs.build_config(env_id, path.stem, config=path)  # the Zoo's file name is the algorithm
        assert rc.total_timesteps == entry["n_timesteps"] and rc.n_envs == entry["n_envs"]
        venv = DummyVecEnv([lambda env_id=env_id: gym.make(env_id)])
        model = runs.algo_class(rc.algo)(rc.policy, venv, device="cpu", policy_kwargs=runs.policy_kwargs(rc),
                                         **{**runs.algo_kwargs(rc), "buffer_size": 1000}
                                         if "buffer_size" in entry else runs.algo_kwargs(rc))
        for key, value in entry.items():
            if key in runs.ZOO_KEYS or key == "buffer_size":
                continue
            got = getattr(model, key)
            if key == "learning_rate" and isinstance(value, str):  # lin_X: X at the start, 0 at the end
                start = float(value.split("_")[1])
                assert (model.lr_schedule(1.0), model.lr_schedule(0.0)) == (pytest.approx(start), 0.0)
            elif key == "clip_range":
                assert got(1.0) == value
            elif key == "train_freq":
                assert (got.frequency, got.unit.value) == (value, "step")
            else:
                assert got == value, key
        # the hidden layers are the file's sizes (outputs: the actions (4, or 5 manoeuvre numbers), 1 value
        # or Q, 25 quantiles of TQC)
        sizes = {m.out_features for m in model.policy.modules() if isinstance(m, torch.nn.Linear)}
        arch = rc.policy_kwargs.get("net_arch", [64, 64])
        hidden = {n for v in (arch.values() if isinstance(arch, dict) else [arch]) for n in v}
        assert sizes - {1, venv.action_space.shape[0], 25} == hidden, (sizes, arch)
        if path.stem == "ppo" and env_id == ENV:
            assert {k: entry[k] for k in PPO_SLEW} == PPO_SLEW
            assert rc.normalize == {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0}
            assert (rc.pretrain["expert"], rc.pretrain["expert_kwargs"], rc.pretrain["episodes"],
                    rc.pretrain["noise"]) == ("feedback", {"beta": 0.6}, 512, [0.0, 0.1, 0.1, 0.1])
        venv.close()


def _other_run_config(cfg_file: Path, seed: int) -> str:
    return yaml.safe_dump(asdict(_build(cfg_file, seed=seed)), sort_keys=False)


@pytest.mark.parametrize("case,needle", [
    ("unknown env", "unknown environment id"),
    ("unknown algo", "unknown algorithm"),
    ("missing config", "cannot read config"),
    ("config is a folder", "cannot read config"),
    ("malformed yaml", "not valid YAML"),
    ("config without the env id", "has no entry for"),
    ("unknown hyperparameter", "unknown hyperparameter"),
    ("folder holds a different run", "holds a different run"),
    ("folder holds this run", "--resume"),
    ("folder holds other files", "not empty"),
    ("pretrain with sac", "supported for ppo"),
    ("bad pretrain field", "unknown pretrain field"),
    ("bad pretrain value", "pretrain.episodes"),
    ("bad demonstrator argument", "beta"),
    ("unknown demonstrator argument", "pretrain.expert_kwargs"),
    ("old pretrain key", "no longer a hyperparameter"),
    ("unknown callback", "not an SB3 callback class"),
    ("env_wrapper", "does not apply env_wrapper"),
    # issue 9: each of these wrote a folder that could be neither resumed nor restarted, or a traceback
    ("seed -1", "--seed must be an integer"),
    ("unknown policy", "invalid hyperparameters"),
    ("batch_size 0", "invalid hyperparameters"),
    ("junk normalize", "unknown normalize argument"),
    ("normalize a number", "normalize must be"),
    ("non-utf8 config", "not UTF-8"),
    ("n_envs many", "n_envs must be an integer"),
    ("config entry for another env id", "crane_env provides"),
    ("out below a file", "is a file"),
    ("n-envs 100000000", "--n-envs must be an integer in 1..4096"),
])
def test_train_bad_input_is_one_line_exit_2_and_nothing_changes(tmp_path, capsys, case, needle):
    good = tmp_path / "good.yml"
    good.write_text(TINY)
    out = tmp_path / "out"
    config = good
    extra: list[str] = []
    if case == "unknown env":
        extra = ["--env", "TruckCrane/NoSuchTask-v0"]
    elif case == "unknown algo":
        extra = ["--algo", "a2c"]
    elif case == "missing config":
        config = tmp_path / "missing.yml"
    elif case == "config is a folder":
        config = tmp_path
    elif case == "malformed yaml":
        config = tmp_path / "bad.yml"
        config.write_text(f"{ENV}:\n  n_steps: [64\n")
    elif case == "config without the env id":
        config = tmp_path / "luff.yml"
        config.write_text("TruckCrane/Luff-v0:\n  n_steps: 64\n")
    elif case == "unknown hyperparameter":
        config = tmp_path / "typo.yml"
        config.write_text(TINY + "  n_stepz: 64\n")
    elif case == "pretrain with sac":
        config = tmp_path / "sac.yml"
        config.write_text(f"{ENV}:\n  policy: MlpPolicy\n" + _cloning("episodes: 2"))
        extra = ["--algo", "sac"]
    elif case == "old pretrain key":
        config = tmp_path / "old.yml"
        config.write_text(TINY + '  pretrain: "dict(episodes=2)"\n')
    elif case == "unknown callback":
        config = tmp_path / "cb.yml"
        config.write_text(TINY + "  callback: agents.callbacks.NoSuchCallback\n")
    elif case == "env_wrapper":
        config = tmp_path / "wrap.yml"
        config.write_text(TINY + "  env_wrapper: gymnasium.wrappers.FlattenObservation\n")
    elif "pretrain" in case or "demonstrator" in case:
        config = tmp_path / "pretrain.yml"
        entry = {"bad pretrain field": "epochz: 2", "bad pretrain value": "episodes: 0",
                 "bad demonstrator argument": "expert_kwargs: {beta: 3.0}",
                 "unknown demonstrator argument": "expert_kwargs: {gain: 3.0}"}[case]
        config.write_text(TINY + _cloning(entry))
    elif case.startswith("folder holds"):
        out.mkdir()
        if case == "folder holds other files":
            (out / "notes.txt").write_text("mine")
        else:
            seed = 1 if case == "folder holds a different run" else 0
            (out / "config.yml").write_text(_other_run_config(good, seed))
            (out / "model.zip").write_bytes(b"a model")
            (out / "checkpoints").mkdir()
            (out / "checkpoints" / "latest.json").write_text('{"steps": 2000, "model": "model.zip"}')
    elif case == "seed -1":
        extra = ["--seed", "-1"]
    elif case in ("unknown policy", "batch_size 0", "junk normalize", "normalize a number", "n_envs many"):
        config = tmp_path / "bad.yml"
        line = {"unknown policy": "policy: NoSuchPolicy", "batch_size 0": "batch_size: 0",
                "junk normalize": 'normalize: "dict(norm_obs=True, clip=3)"', "normalize a number": "normalize: 5",
                "n_envs many": "n_envs: many"}[case]
        key = line.split(":")[0]
        config.write_text("\n".join(ln for ln in TINY.splitlines() if not ln.strip().startswith(key + ":"))
                          + f"\n  {line}\n")
    elif case == "non-utf8 config":
        config = tmp_path / "latin1.yml"
        config.write_bytes(TINY.replace("MlpPolicy", "MlpPolicy # Größe").encode("latin-1"))
    elif case == "config entry for another env id":
        config = tmp_path / "cartpole.yml"
        config.write_text(TINY.replace(ENV, "CartPole-v1"))
        extra = ["--env", "CartPole-v1"]
    elif case == "out below a file":
        (tmp_path / "afile").write_text("a file")
        out = tmp_path / "afile" / "sub"
    elif case == "n-envs 100000000":
        extra = ["--n-envs", "100000000"]
    before = snapshot(tmp_path)
    argv = ["--config", str(config), "--timesteps", "2000", "--seed", "0", "--out", str(out), "--no-progress",
            *extra]
    assert train.main(argv) == 2
    assert needle in one_line_error(capsys.readouterr().err, "train.py")
    assert snapshot(tmp_path) == before


def test_the_commands_exit_with_status_2_and_one_line(tmp_path):
    for cmd, prog in ((["train.py", "--env", "NoSuchEnv-v0", "--out", str(tmp_path / "o")], "train.py"),
                      (["evaluate.py", "--policy", "no-such-policy", "--out", str(tmp_path / "r")], "evaluate.py")):
        p = subprocess.run([sys.executable, *cmd], cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert p.returncode == 2, p.stderr
        one_line_error(p.stderr, prog)
        assert p.stdout == ""
    assert not any(tmp_path.iterdir())


def test_training_on_the_compiled_batch_with_periodic_evaluation(tmp_path):
    """The default path: the batched crane VecEnv for training and for evaluation; both behind
    VecMonitor + VecNormalize so that SB3 can synchronise the normalisation statistics."""
    cfg = tmp_path / "batched.yml"
    cfg.write_text(TINY.replace("vec_env: dummy", "vec_env: batched"))
    out = tmp_path / "batched"
    argv = ["--env", ENV, "--config", str(cfg), "--timesteps", "512", "--out", str(out),
            "--eval-freq", "256", "--eval-episodes", "1", "--checkpoint-freq", "256", "--no-progress"]
    import numpy as np
    from stable_baselines3 import PPO

    from crane_env.envs.sb3 import make_sb3_vec_env

    assert train.main(argv) == 0
    rc = runs.read_run_config(out, "test")
    venv = runs.make_vec_env(rc, 4, 0)
    assert isinstance(venv, type(make_sb3_vec_env(ENV, n_envs=1, seed=0)))  # the compiled batch, not Dummy
    venv.close()
    # an evaluation every 256 steps (64 calls of 4 cranes), on one fixed episode
    log = np.load(out / "eval" / "evaluations.npz")
    assert list(log["timesteps"]) == [256, 512] and log["results"].shape == (2, 1)
    # the best model is that of the first evaluation with the highest return (SB3 keeps a new best
    # only when it is strictly better)
    first_best = int(log["timesteps"][int(np.argmax(log["results"][:, 0]))])
    assert PPO.load(out / "best_model" / "best_model.zip", device="cpu").num_timesteps == first_best
    assert json.loads((out / "checkpoints" / "latest.json").read_text())["steps"] == 512


# ------------------------------------------------------------------------------------------------
# a run warm-started by behaviour cloning
# ------------------------------------------------------------------------------------------------
def _cloning(*fields: str) -> str:
    """A config's callback entry for behaviour cloning with these fields (YAML lines)."""
    return "  callback:\n    - agents.callbacks.BehaviourCloning:\n" + "".join(f"        {f}\n" for f in fields)


PRETRAIN = TINY + _cloning("episodes: 4", "dagger_rounds: 1", "dagger_episodes: 2", "epochs: 2",
                           "value_warmup_rollouts: 1")


def test_a_pretrained_run_keeps_the_cloned_policy_and_resumes_after_it(tmp_path, capsys):
    from stable_baselines3 import PPO

    cfg = tmp_path / "pretrain.yml"
    cfg.write_text(PRETRAIN)
    out = tmp_path / "bc"
    argv = ["--config", str(cfg), "--timesteps", "768", "--seed", "0", "--out", str(out), "--eval-freq", "256",
            "--eval-episodes", "1", "--checkpoint-freq", "256", "--no-progress"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(callbacks, "run_callbacks", _interrupting(300))
        with pytest.raises(Interrupted):
            train.main(argv)
    stats = json.loads((out / "pretrain.json").read_text())
    assert [r["stage"] for r in stats["rounds"]] == ["demonstrator", "dagger 1 (learner before refit)"]
    assert stats["rounds"][0]["success_rate"] == 1.0 and stats["seconds"] > 0
    assert PPO.load(out / "pretrained" / "model.zip", device="cpu").num_timesteps == 0
    assert (out / "pretrained" / "vecnormalize.pkl").is_file()
    assert (out / "checkpoints" / "model_0_steps.zip").is_file()  # resumable right after the cloning
    latest = json.loads((out / "checkpoints" / "latest.json").read_text())
    assert latest["steps"] == 256 and latest["train_seconds"] > stats["seconds"]  # the cloning counts
    # the cloned policy itself was evaluated first: a candidate for the best model
    import numpy as np

    assert np.load(out / "eval" / "evaluations.npz")["timesteps"][0] == 0
    cloned = (out / "pretrained" / "model.zip").read_bytes()
    # resuming goes on with PPO and never repeats the cloning
    assert train.main(["--resume", str(out), "--no-progress"]) == 0
    assert json.loads((out / "pretrain.json").read_text()) == stats
    assert (out / "pretrained" / "model.zip").read_bytes() == cloned
    summary = json.loads((out / "train_summary.json").read_text())
    assert summary["timesteps"] == 768 and summary["train_seconds_total"] > stats["seconds"]
    assert runs.RunConfig(**yaml.safe_load((out / "config.yml").read_text())).pretrain["episodes"] == 4
    capsys.readouterr()
    # both models of the run side by side in one evaluation
    rep = tmp_path / "rep"
    assert ev.main(["--policy", f"{out}@pretrained", "--policy", f"{out}@final", "--episodes", "1",
                    "--out", str(rep), "--json", "--no-progress"]) == 0
    assert list(json.loads(capsys.readouterr().out)) == ["bc@pretrained", "bc@final"]


# ------------------------------------------------------------------------------------------------
# issue 9: folders that can always be resumed or restarted, one-line errors for broken ones
# ------------------------------------------------------------------------------------------------
def _started_run(root: Path, config_text: str, latest: str | None, files: dict[str, bytes]) -> tuple[Path, Path]:
    """A run folder as train.py leaves it after a checkpoint (config.yml of ``config_text``)."""
    cfg = root / "cfg.yml"
    cfg.write_text(config_text)
    out = root / "run"
    (out / "checkpoints").mkdir(parents=True)
    (out / "config.yml").write_text(_other_run_config(cfg, 0))
    if latest is not None:
        (out / "checkpoints" / "latest.json").write_text(latest)
    for name, data in files.items():
        (out / "checkpoints" / name).write_bytes(data)
    return cfg, out


NO_NORM = TINY.replace('  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"\n', "")
LATEST = '{"steps": 1024, "model": "model_1024_steps.zip", "vecnormalize": %s, "train_seconds": 1.0}'


@pytest.mark.parametrize("case,needle", [
    ("empty latest.json", "not JSON"),
    ("latest.json of another shape", "does not record a checkpoint"),
    ("missing checkpoint", "is missing"),
    ("corrupt checkpoint", "cannot load"),
    ("missing VecNormalize file", "is missing"),
    ("corrupt VecNormalize file", "cannot load"),
])
def test_resuming_a_broken_run_is_one_line_exit_2_and_changes_nothing(tmp_path, capsys, case, needle):
    norm = '"vecnormalize_1024_steps.pkl"'
    latest, text, files = LATEST % norm, TINY, {"model_1024_steps.zip": b"not a zip",
                                                "vecnormalize_1024_steps.pkl": b"not a pickle"}
    if case == "empty latest.json":
        latest = ""
    elif case == "latest.json of another shape":
        latest = "[1024]"
    elif case == "missing checkpoint":
        del files["model_1024_steps.zip"]
    elif case == "corrupt checkpoint":
        latest, text, files = LATEST % "null", NO_NORM, {"model_1024_steps.zip": b"not a zip"}
    elif case == "missing VecNormalize file":
        del files["vecnormalize_1024_steps.pkl"]
    _, out = _started_run(tmp_path, text, latest, files)
    before = snapshot(tmp_path)
    assert train.main(["--resume", str(out), "--no-progress"]) == 2
    assert needle in one_line_error(capsys.readouterr().err, "train.py")
    assert snapshot(tmp_path) == before


def test_an_interrupted_start_leaves_a_folder_that_the_same_command_restarts(tmp_path, capsys):
    """Ctrl-C before the first checkpoint: one line, exit 130, nothing kept; a hard kill's leftovers
    (config and logs, no checkpoint) are started afresh by the same command; Ctrl-C after a
    checkpoint: one line naming --resume, which then finishes the run."""
    cfg = tmp_path / "tiny.yml"
    cfg.write_text(NO_NORM)
    out = tmp_path / "run"
    argv = ["--config", str(cfg), "--timesteps", "512", "--out", str(out), "--eval-freq", "0",
            "--checkpoint-freq", "256", "--no-progress"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(callbacks, "run_callbacks", _interrupting(100, KeyboardInterrupt))
        assert train.main(argv) == 130
    assert capsys.readouterr().err.strip().splitlines() == [
        "train.py: interrupted before the first checkpoint; nothing was kept (run the same command again)"]
    assert not out.exists()
    # what a killed process leaves before its first checkpoint
    out.mkdir()
    (out / "config.yml").write_text(_other_run_config(cfg, 0).replace("total_timesteps: 2000",
                                                                      "total_timesteps: 512")
                                    .replace("eval_freq: 100000", "eval_freq: 0")
                                    .replace("checkpoint_freq: 50000", "checkpoint_freq: 256"))
    (out / "tb").mkdir()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(callbacks, "run_callbacks", _interrupting(300, KeyboardInterrupt))
        assert train.main(argv) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"train.py: interrupted; continue the run with: python train.py --resume {out}"]
    assert json.loads((out / "checkpoints" / "latest.json").read_text())["steps"] == 256
    assert train.main(["--resume", str(out), "--no-progress"]) == 0
    assert json.loads((out / "train_summary.json").read_text())["timesteps"] == 512


def test_resuming_a_run_that_never_reached_a_checkpoint_starts_it_from_its_config(tmp_path):
    cfg = tmp_path / "tiny.yml"
    cfg.write_text(NO_NORM)
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.yml").write_text(_other_run_config(cfg, 3).replace("total_timesteps: 2000", "total_timesteps: 256")
                                    .replace("eval_freq: 100000", "eval_freq: 0"))
    (out / "tb").mkdir()
    (out / "tb" / "events.out.tfevents.stale").write_text("left by a killed process")
    assert train.main(["--resume", str(out), "--no-progress"]) == 0
    assert json.loads((out / "train_summary.json").read_text())["timesteps"] == 256
    assert runs.read_run_config(out, "test").seed == 3  # the folder's own config, kept
    assert not (out / "tb" / "events.out.tfevents.stale").exists()


@pytest.mark.parametrize("case,needle", [
    ("settle inf", "--settle must be"),
    ("settle nan", "--settle must be"),
    ("seed -1", "--seed must be >= 0"),
    ("out below a file", "is a file"),
])
def test_evaluate_bad_arguments_are_refused_before_any_episode(tmp_path, capsys, monkeypatch, case, needle):
    import agents.evaluate

    def no_episodes(*args, **kwargs):
        raise AssertionError("an episode ran before the arguments were checked")

    monkeypatch.setattr(agents.evaluate, "run_episodes", no_episodes)
    extra = {"settle inf": ["--settle", "inf"], "settle nan": ["--settle", "nan"], "seed -1": ["--seed", "-1"],
             "out below a file": ["--out", str(tmp_path / "afile" / "sub")]}[case]
    (tmp_path / "afile").write_text("a file")
    before = snapshot(tmp_path)
    assert ev.main(["--policy", "paper", "--episodes", "1", "--no-progress", *extra]) == 2
    assert needle in one_line_error(capsys.readouterr().err, "evaluate.py")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("script", ["train.py", "evaluate.py"])
def test_ctrl_c_while_the_libraries_load_is_one_line_and_exit_130(script, tmp_path):
    # a stand-in `agents` package whose import is interrupted, as Ctrl-C during numba's or torch's
    # start-up would be; nothing may be written and no traceback printed
    fake = tmp_path / "fake" / "agents"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise KeyboardInterrupt\n")
    out = tmp_path / "out"
    code = (f"import sys, runpy; sys.path.insert(0, {str(fake.parent)!r}); "
            f"sys.argv = [{script!r}, '--out', {str(out)!r}]; runpy.run_path({script!r}, run_name='__main__')")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 130, p.stderr
    assert p.stderr.strip() == f"{script}: interrupted while starting; nothing was written"
    assert not out.exists()
