"""RL Baselines3 Zoo runs the shipped hyperparameter files as they are (``python -m rl_zoo3.train
--gym-packages crane_env -conf agents/hyperparams/<algo>.yml``), its run folders evaluate in
evaluate.py and replay in ``rl_zoo3.enjoy``, and two ``-optimize`` workers on the shipped ppo.yml share
one Optuna study and one set of cached demonstrations.

Budgets are tiny: the files are passed unchanged, and only the run's size is made small on the Zoo's
own command line (``-n``, ``--hyperparams n_envs:2 ...``, and behaviour cloning's episode counts,
its demonstrator settings taken from the file; ``--env-kwargs time_limit:5.0`` for short episodes).
Every training is ``python -m rl_zoo3.train ARGS`` run by ``runpy`` in one process, because each new
process pays about 15 s to import torch, SB3 and the compiled crane.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("rl_zoo3")
optuna = pytest.importorskip("optuna")

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import evaluate as ev  # noqa: E402  (top-level script of the repository)
from agents.residual import residual_settings  # noqa: E402
from agents.runs import BEHAVIOUR_CLONING, HYPERPARAMS_DIR  # noqa: E402
from crane_env.envs.registry import ENVIRONMENTS  # noqa: E402

ENV = "TruckCrane/Slew-v0"
#: every entry of every shipped file, as (file relative to agents/hyperparams, env id): one file per
#: algorithm (the Zoo's convention: the file's name is the algorithm) and variants in folders beside
#: them (filtered/ppo.yml)
ENTRIES = [(str(path.relative_to(HYPERPARAMS_DIR)), env_id) for path in sorted(HYPERPARAMS_DIR.rglob("*.yml"))
           for env_id in yaml.safe_load(path.read_text())]
#: the Zoo's -n: a few updates of each algorithm
STEPS = 64
#: behaviour cloning's counts for a test (the file's demonstrator, its arguments and noise are kept)
TINY_CLONING = {"episodes": 2, "dagger_rounds": 1, "dagger_episodes": 1, "epochs": 1, "value_warmup_rollouts": 1}
#: episodes of at most 5 s (50 steps) for training and evaluation, in the Zoo's --env-kwargs syntax
SHORT = "time_limit:5.0"


def _algo(file: str) -> str:
    return Path(file).stem


def _entry(file: str, env_id: str) -> dict:
    return yaml.safe_load((HYPERPARAMS_DIR / file).read_text())[env_id]


def _small(file: str, env_id: str) -> list[str]:
    """The Zoo's --hyperparams items that shrink one entry of the shipped files to seconds."""
    algo, entry = _algo(file), _entry(file, env_id)
    items = ["n_envs:2"]
    if algo == "ppo":
        items += ["n_steps:16", "batch_size:32"]
    else:
        items += ["buffer_size:1000", "learning_starts:16", "batch_size:16"]
    for cb in entry.get("callback") or []:
        if isinstance(cb, dict) and BEHAVIOUR_CLONING in cb:
            items.append("callback:" + repr([{BEHAVIOUR_CLONING: {**cb[BEHAVIOUR_CLONING], **TINY_CLONING}}]))
    return items


def _zoo_args(file: str, env_id: str, folder: Path) -> list[str]:
    """One training of the Zoo; a variant's runs go to their own log folder (the Zoo numbers the
    runs of one algorithm and id in a folder)."""
    return ["--algo", _algo(file), "--env", env_id, "--gym-packages", "crane_env",
            "-conf", str(HYPERPARAMS_DIR / file), "-n", str(STEPS), "-f", str(folder / Path(file).parent), "--seed",
            "0", "--num-threads", "1", "--eval-freq", "32", "--eval-episodes", "1", "--verbose", "0",
            "--env-kwargs", SHORT, "--hyperparams", *_small(file, env_id)]


def _cloning_summaries(stderr: str) -> list[str]:
    """The one line each behaviour cloning prints at its end (off a terminal it also logs progress
    lines, which start the same way)."""
    return [line for line in stderr.splitlines() if line.startswith("behaviour cloning: ") and " samples in " in line]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}


def test_the_zoo_builds_the_behaviour_cloning_callback_from_the_unchanged_file():
    """rl_zoo3's own parser turns ppo.yml's callback entry into our callback with the file's
    settings (copied by hand here), and leaves nothing the Zoo would pass to PPO unasked."""
    from rl_zoo3.utils import get_callback_list

    from agents.callbacks import BehaviourCloning

    entry = yaml.safe_load((HYPERPARAMS_DIR / "ppo.yml").read_text())[ENV]
    (cb,) = get_callback_list(entry)
    assert isinstance(cb, BehaviourCloning) and cb.run_dir is None
    c = cb.config
    assert (c.expert, c.expert_kwargs, c.episodes, c.dagger_rounds, c.dagger_episodes, c.epochs,
            c.value_warmup_rollouts, c.noise) == ("feedback", {"beta": 0.6}, 512, 3, 256, 30, 10, [0.0, 0.1, 0.1, 0.1])
    with pytest.raises(ValueError, match="unknown pretrain field"):
        get_callback_list({"callback": [{BEHAVIOUR_CLONING: {"epizodes": 3}}]})


@pytest.fixture(scope="module")
def zoo_runs(tmp_path_factory):
    """Every shipped entry trained by the Zoo: {(file, env id): run folder}."""
    logs = tmp_path_factory.mktemp("zoo")
    # each run is `python -m rl_zoo3.train ARGS` (runpy.run_module is what -m does), all in one process
    script = ("import json, runpy, sys\n"
              "for argv in json.loads(sys.argv[1]):\n"
              "    sys.argv = ['rl_zoo3.train', *argv]\n"
              "    runpy.run_module('rl_zoo3.train', run_name='__main__', alter_sys=True)\n")
    argvs = [_zoo_args(file, env_id, logs) for file, env_id in ENTRIES]
    done = subprocess.run([sys.executable, "-c", script, json.dumps(argvs)], cwd=ROOT, env=_env(),
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    # the behaviour-cloning callbacks (ppo.yml's Slew-v0, filtered/ppo.yml's SlewSafe-v0) ran inside
    # the Zoo's training, once each
    def clones(file, env_id):
        callbacks = _entry(file, env_id).get("callback") or []
        return any(isinstance(cb, dict) and BEHAVIOUR_CLONING in cb for cb in callbacks)

    cloned = [(f, e) for f, e in ENTRIES if clones(f, e)]
    assert {("ppo.yml", ENV), ("filtered/ppo.yml", "TruckCrane/SlewSafe-v0")} <= set(cloned)
    assert len(_cloning_summaries(done.stderr)) == len(cloned)
    return {(file, env_id): logs / Path(file).parent / _algo(file) / f"{env_id.replace('/', '-')}_1"
            for file, env_id in ENTRIES}


@pytest.mark.parametrize("file,env_id", ENTRIES, ids=[f"{f}-{e.split('/')[1]}" for f, e in ENTRIES])
def test_every_shipped_entry_trains_in_the_zoo_and_its_folder_evaluates(zoo_runs, file, env_id, tmp_path,
                                                                         capsys):
    run, algo = zoo_runs[(file, env_id)], _algo(file)
    name = env_id.replace("/", "-")
    assert (run / f"{name}.zip").is_file() and (run / "best_model.zip").is_file()
    assert (run / name / "vecnormalize.pkl").is_file()  # every shipped entry normalises
    policies = ["--policy", str(run), "--policy", f"{run}@best"]
    # a manoeuvre-level run is evaluated on its step-level task
    common = ["--env", ENVIRONMENTS[env_id].step_id, *policies, "--episodes", "1", "--env-kwargs", SHORT,
              "--no-progress"]
    if (file, env_id) != ("ppo.yml", ENV):  # the metrics only (the report's figures take seconds)
        assert ev.main([*common, "--json"]) == 0
        metrics = json.loads(capsys.readouterr().out)
        manoeuvre = ENVIRONMENTS[env_id].level == "manoeuvre"
        flown = f", trained on {env_id}: its manoeuvre flown step by step" if manoeuvre else ""
        residual = residual_settings(_entry(file, env_id).get("vec_env_wrapper"))
        if residual is not None:  # the base law's command plus the model's
            flown += f", a correction to {residual['base']} (agents.residual)"
        assert metrics[run.name]["source"] == f"{algo} run {run} (final model {name}.zip){flown}"
        assert metrics[f"{run.name}@best"]["source"] == f"{algo} run {run} (best model best_model.zip){flown}"
        return
    out = tmp_path / "rep"
    assert ev.main([*common, "--out", str(out)]) == 0
    capsys.readouterr()
    doc = json.loads((out / "evaluation.json").read_text())
    final, best = (doc["policies"][k] for k in (run.name, f"{run.name}@best"))
    assert (final["algo"], final["which"], Path(final["model"]).name) == (algo, "final", f"{name}.zip")
    assert (best["which"], Path(best["model"]).name) == ("best", "best_model.zip")
    assert final["vecnormalize"] == best["vecnormalize"] == str(run / name / "vecnormalize.pkl")
    assert final["timesteps"] >= STEPS and doc["metrics"][run.name]["episodes"] == 1
    assert doc["env_kwargs"] == {"time_limit": 5.0} and "`time_limit=5.0`" in (out / "report.md").read_text()


def test_a_zoo_folder_of_another_env_or_without_a_pretrained_model_is_refused(zoo_runs, capsys):
    run = zoo_runs[("ppo.yml", ENV)]
    assert ev.main(["--env", "TruckCrane/PickAndPlace-v0", "--policy", str(run), "--episodes", "1"]) == 2
    assert "trained on TruckCrane/Slew-v0" in capsys.readouterr().err
    assert ev.main(["--policy", f"{run}@pretrained", "--episodes", "1"]) == 2
    assert "keeps no pretrained model" in capsys.readouterr().err


def test_rl_zoo3_enjoy_replays_a_zoo_run_folder(zoo_runs, monkeypatch, capsys):
    """``python -m rl_zoo3.enjoy`` on a Zoo run folder (the dev extra installs what its imports need:
    its hub loader imports ``requests``), in this process (runpy is what -m does) for a few steps;
    the run's time_limit:5.0 comes back from the folder's args.yml (episodes of 50 steps)."""
    import runpy

    run = zoo_runs[("ppo.yml", ENV)]
    monkeypatch.setattr(sys, "argv", ["rl_zoo3.enjoy", "--algo", "ppo", "--env", ENV, "--gym-packages", "crane_env",
                                      "-f", str(run.parent.parent), "--exp-id", "1", "--no-render", "-n", "60",
                                      "--num-threads", "1", "--device", "cpu"])
    runpy.run_module("rl_zoo3.enjoy", run_name="__main__", alter_sys=True)
    out = capsys.readouterr().out
    assert f"Loading {run / 'TruckCrane-Slew-v0.zip'}" in out, out[-2000:]
    lengths = [int(line.split()[-1]) for line in out.splitlines() if line.startswith("Episode Length")]
    assert lengths and all(1 <= n <= 50 for n in lengths), out[-2000:]
    assert "Mean reward:" in out


def test_two_optimize_workers_share_one_study_and_one_set_of_demonstrations(tmp_path):
    """Two processes run the Zoo's -optimize on the shipped ppo.yml (its behaviour-cloning callback
    with the file's demonstrator; episode counts, n_envs and the step budget made tiny on the Zoo's
    command line) against one journal storage, two trials each: the study holds four finished
    trials (the README's worker command). Every trial clones; the demonstrator's episodes are
    collected in the compiled batch and cached, so at least each worker's second trial reads them
    (the Zoo's trials are unseeded: all collect with seed 0).

    The workers get different seeds (the README leaves --seed out so that each worker draws its own)
    chosen so that their sampler's first draws are cheap: the Zoo's PPO space reaches rollouts of
    8,192 steps with 20 epochs of batch 4, a minute of CPU per trial; seeds 113 and 52 draw 32-step
    rollouts (a sampler that draws otherwise makes this test slower, not wrong)."""
    storage = tmp_path / "study.log"  # a .log storage is Optuna's JournalStorage (file locks)
    small = [item for item in _small("ppo.yml", ENV) if item.split(":")[0] in ("n_envs", "callback")]
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV, "--gym-packages", "crane_env",
           "-conf", str(HYPERPARAMS_DIR / "ppo.yml"), "-optimize", "--storage", str(storage),
           "--study-name", "crane-sweep", "--n-trials", "2", "--n-evaluations", "1", "--eval-episodes", "2",
           "-n", str(STEPS), "--num-threads", "1", "--no-optim-plots", "-f", str(tmp_path / "logs"),
           "--verbose", "0", "--env-kwargs", SHORT, "--hyperparams", *small]
    env = {**_env(), "CRANE_ENV_CACHE": str(tmp_path / "cache")}
    workers = [subprocess.Popen([*cmd, "--seed", str(seed)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True) for seed in (113, 52)]
    errs = []
    for w in workers:
        _, err = w.communicate(timeout=900)
        assert w.returncode == 0, err[-3000:]
        errs.append(err)
    study = optuna.load_study(study_name="crane-sweep", storage=optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(storage))))
    states = [t.state for t in study.trials]
    assert len(states) == 4 and all(s == optuna.trial.TrialState.COMPLETE for s in states), states
    # the objective is the evaluation return of each trial (finite numbers, not a placeholder)
    assert all(isinstance(t.value, float) and abs(t.value) < 1e4 for t in study.trials)
    assert len({t.params["learning_rate"] for t in study.trials}) == 4  # four different draws
    lines = [line for err in errs for line in _cloning_summaries(err)]
    assert len(lines) == 4 and all("cranes of SB3VecEnv" in line for line in lines), lines
    assert sum("(demonstrations: cache " in line for line in lines) >= 2, lines
    assert len(list((tmp_path / "cache" / "demos").glob("*.npz"))) == 1
