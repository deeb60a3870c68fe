"""Bad input of the command lines that used to end in a traceback (a fuzzing audit's reproducers and
their kin): each is one line on stderr naming the argument, exit status 2, and nothing written or
overwritten; damaged run folders and evaluation logs are refused before any work.

The commands run in this process through their ``main`` (what ``python train.py ...`` calls), the
helpers of tests/test_train_evaluate.py check the one line and the untouched files; one case runs
as a real process. No test trains: a run folder is a config.yml (and an untrained model) by hand.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from test_train_evaluate import (  # noqa: E402  (the command lines tests' helpers)
    ENV,
    NO_NORM,
    TINY,
    _other_run_config,
    one_line_error,
    snapshot,
)

import evaluate as ev  # noqa: E402  (top-level scripts of the repository)
import train  # noqa: E402
from agents import runs  # noqa: E402
from agents.io import UserError  # noqa: E402

PAPER = "python -m crane_env.paper"
CHART = "python -m crane_env.chart"


def refused(err: str, prog: str, *needles: str) -> str:
    """The one ``prog: error:`` line of ``err``, checked to name every needle."""
    line = one_line_error(err, prog)
    for needle in needles:
        assert needle in line, line
    return line


# ------------------------------------------------------------------------------------------------
# --env-kwargs (train.py, evaluate.py): the value parser is total
# ------------------------------------------------------------------------------------------------
PARSER_REPRODUCERS = {
    "unhashable key": ("task_distribution:{[1]: 2}", "mapping key"),  # was TypeError
    "** unpacking": ("task_distribution:{**{'a': 1}}", "unpacking"),  # was AttributeError
    "2000 minus signs": ("observation_noise:" + "-" * 2000 + "1", "nested"),  # was RecursionError
}


@pytest.mark.parametrize("case", PARSER_REPRODUCERS)
def test_env_kwargs_parser_refuses_the_reproducers_in_one_line(case):
    item, needle = PARSER_REPRODUCERS[case]
    key = item.partition(":")[0]
    with pytest.raises(UserError) as e:
        runs.parse_key_values([item], "--env-kwargs")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"--env-kwargs {key}: ") and needle in msg, msg
    assert len(msg) < 300, msg  # the 2,000 signs are not echoed back


@pytest.mark.parametrize("case", PARSER_REPRODUCERS)
@pytest.mark.parametrize("script", ["train.py", "evaluate.py"])
def test_env_kwargs_reproducers_are_exit_2_and_one_line(script, case, tmp_path, capsys):
    item, needle = PARSER_REPRODUCERS[case]
    out = tmp_path / "out"
    argv = (["--timesteps", "256", "--out", str(out), "--no-progress", "--env-kwargs", item] if script == "train.py"
            else ["--policy", "paper", "--episodes", "1", "--out", str(out), "--no-progress", "--env-kwargs", item])
    before = snapshot(tmp_path)
    assert (train.main if script == "train.py" else ev.main)(argv) == 2
    refused(capsys.readouterr().err, script, "--env-kwargs", needle)
    assert snapshot(tmp_path) == before


#: pieces of Zoo-style expressions, glued at random: most are not valid, some are
PIECES = ["dict(", ")", "(", "[", "]", "{", "}", ",", ":", "=", "-", "+", "**", "*", "1", "2.5e3", "1e400", "'s'",
          "nn.", "Tanh", "__class__", "a", "True", "None", "lambda", "x", " ", "\\", "\x00", "...", "#", "\n"]
ATOMS = st.sampled_from(["1", "-2.5", "1e400", "'s'", "True", "None", "nn.Tanh", "nn.functional", "nn.__class__",
                         "1j", "b'x'", "...", "x", "f(1)", "not 1", "1 + 1"])


def _compound(inner):
    items = st.lists(inner, max_size=3).map(", ".join)
    pairs = st.lists(st.tuples(inner, inner), max_size=3).map(lambda kv: ", ".join(f"{k}: {v}" for k, v in kv))
    names = st.lists(st.tuples(st.sampled_from(["a", "b", "a"]), inner), max_size=3)
    return st.one_of(items.map(lambda x: f"[{x}]"), items.map(lambda x: f"({x},)"), pairs.map(lambda x: f"{{{x}}}"),
                     inner.map(lambda x: f"{{**{x}}}"), inner.map(lambda x: f"dict(**{x})"),
                     names.map(lambda kv: "dict(" + ", ".join(f"{k}={v}" for k, v in kv) + ")"),
                     st.tuples(st.integers(1, 3000), inner).map(lambda nx: "-" * nx[0] + nx[1]))


#: well-formed Python expressions of every kind the parser sees, allowed or not
EXPRESSIONS = st.recursive(ATOMS, _compound, max_leaves=12)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.text(max_size=40), st.lists(st.sampled_from(PIECES), max_size=30).map("".join), EXPRESSIONS))
def test_the_env_kwargs_parser_is_total(text):
    """Any text after ``key:`` either parses (to plain values, lists, mappings and torch.nn module
    classes) or is a one-line UserError naming the key; no other exception escapes."""
    try:
        value = runs.parse_key_values([f"k:{text}"], "--env-kwargs")["k"]
    except UserError as e:
        assert "\n" not in str(e) and str(e).startswith("--env-kwargs k: "), str(e)
        return
    import torch.nn as nn

    def plain(v) -> bool:
        if isinstance(v, list):
            return all(plain(x) for x in v)
        if isinstance(v, dict):
            return all(isinstance(k, (str, int, float, bool, type(None))) and plain(x) for k, x in v.items())
        return isinstance(v, (str, int, float, bool, type(None))) or (isinstance(v, type) and issubclass(v, nn.Module))

    assert plain(value), value


# ------------------------------------------------------------------------------------------------
# train.py: every config value checked when the config is read
# ------------------------------------------------------------------------------------------------
def _config_with(tmp_path: Path, *lines: str) -> Path:
    """TINY with these ``key: value`` lines instead of its own for the same keys."""
    keys = {ln.split(":")[0] for ln in lines}
    text = "\n".join(ln for ln in TINY.splitlines() if ln.strip().split(":")[0] not in keys)
    path = tmp_path / "cfg.yml"
    path.write_text(text + "\n" + "".join(f"  {ln}\n" for ln in lines))
    return path


@pytest.mark.parametrize("line,needles", [
    ("normalize: \"dict(gamma='x')\"", ("normalize", "gamma", "number")),  # was a numpy traceback in training
    ("n_timesteps: lots", ("n_timesteps", "lots")),  # overridden by --timesteps, still checked
    ("n_envs: 0", ("n_envs",)),  # overridden by --n-envs, still checked
    ("gamma: x", ("invalid hyperparameters", "gamma")),
    ("gamma: 1.5", ("gamma", "[0, 1]")),
    ("n_steps: 64.5", ("n_steps", "integer")),
    ("learning_rate: fast", ("learning_rate", "schedule")),
    ("normalize_advantage: \"yes\"", ("normalize_advantage", "true/false")),
    ("target_kl: .nan", ("target_kl", "finite")),
    ("policy: 3", ("policy", "MlpPolicy")),
    ("policy_kwargs: \"dict(net_arch=[16, 'x'])\"", ("policy_kwargs", "net_arch")),
    ("policy_kwargs: \"dict(activation_fn=nn.functional)\"", ("policy_kwargs", "nn.functional")),
    ("policy_kwargs: \"dict(ortho_init='no')\"", ("policy_kwargs", "ortho_init")),
    ("policy_kwargs: \"dict(optimizer_class=nn.Tanh)\"", ("policy_kwargs", "optimizer_class")),
    ("policy_kwargs: \"dict(no_such=1)\"", ("policy_kwargs", "no_such")),
    ("policy_kwargs: 0", ("policy_kwargs", "mapping")),
    ("env_kwargs: \"dict(observation_noise='x')\"", ("env_kwargs", "observation_noise")),  # --env-kwargs given
])
def test_train_config_values_are_checked_when_the_config_is_read(tmp_path, capsys, line, needles):
    cfg = _config_with(tmp_path, line)
    out = tmp_path / "out"
    before = snapshot(tmp_path)
    argv = ["--config", str(cfg), "--timesteps", "256", "--n-envs", "2", "--out", str(out), "--no-progress",
            "--eval-freq", "0", "--env-kwargs", "observation_noise:0.01"]
    assert train.main(argv) == 2
    refused(capsys.readouterr().err, "train.py", str(cfg), *needles)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("field,value,needles", [
    ("total_timesteps", "lots", ("total_timesteps", "lots")),  # was a TypeError traceback
    ("env_id", "TruckCrane/NoSuchTask-v0", ("env_id", "TruckCrane/NoSuchTask-v0")),  # was gymnasium's traceback
    ("seed", "-3", ("seed",)),
    ("n_envs", "many", ("n_envs",)),
    ("vec_env", "subproc", ("vec_env",)),
    ("normalize", "{gamma: x}", ("normalize", "gamma")),
    ("algo_kwargs", "{n_steps: lots}", ("n_steps",)),
    ("algo_kwargs", "[1, 2]", ("algo_kwargs", "mapping")),
    ("policy_kwargs", "{activation_fn: nn.NoSuch}", ("policy_kwargs", "activation_fn")),
    ("env_kwargs", "{load_mass_range: 5}", ("env_kwargs", "load_mass_range")),
    ("callback", "agents.callbacks.NoSuch", ("callback",)),
    ("pretrain", "{episodes: 0}", ("pretrain",)),
    ("eval_episodes", "0", ("eval_episodes",)),
    ("no_such_field", "1", ("no_such_field",)),
])
def test_resume_checks_every_value_of_the_runs_config(tmp_path, capsys, field, value, needles):
    cfg = tmp_path / "tiny.yml"
    cfg.write_text(NO_NORM)
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.yml").write_text(_replace_top_level(_other_run_config(cfg, 0), field, value))
    before = snapshot(tmp_path)
    assert train.main(["--resume", str(out), "--no-progress"]) == 2
    refused(capsys.readouterr().err, "train.py", f"--resume {out}", *needles)
    assert snapshot(tmp_path) == before


def _replace_top_level(config_text: str, field: str, value: str) -> str:
    """A YAML mapping's text with the top-level ``field`` (and its indented block) set to ``value``."""
    out, skipping = [], False
    for ln in config_text.splitlines():
        if skipping and (ln.startswith(" ") or ln.startswith("-")):
            continue
        skipping = ln.startswith(f"{field}:")
        if not skipping:
            out.append(ln)
    return "\n".join(out) + f"\n{field}: {value}\n"


def test_new_run_options_beside_resume_are_refused(tmp_path, capsys):
    """--resume continues the run as its config.yml says: --timesteps (or any option that defines a
    run) beside it was ignored without a word."""
    before = snapshot(tmp_path)
    with pytest.raises(SystemExit) as e:
        train.main(["--resume", str(tmp_path / "run"), "--timesteps", "1000000", "--no-progress"])
    assert e.value.code == 2
    refused(capsys.readouterr().err, "train.py", "--resume", "--timesteps")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("argv,needles", [
    (["--timesteps", "lots"], ("--timesteps", "lots")),
    (["--no-such-option"], ("--no-such-option",)),
])
def test_argparse_errors_are_one_line(tmp_path, capsys, argv, needles):
    """argparse's own errors print the whole usage first; the commands' parser prints one line."""
    with pytest.raises(SystemExit) as e:
        train.main([*argv, "--out", str(tmp_path / "out")])
    assert e.value.code == 2
    refused(capsys.readouterr().err, "train.py", *needles)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("latest,needle", [
    ('{"steps": 256, "model": "model_256_steps.zip", "vecnormalize": null, "train_seconds": "lots"}',
     "train_seconds"),  # was float("lots"): a ValueError traceback after the model loaded
    ('{"steps": true, "model": "model_256_steps.zip", "vecnormalize": null}', "does not record a checkpoint"),
    ('{"steps": 256, "model": "../../elsewhere.zip", "vecnormalize": null}', "does not record a checkpoint"),
])
def test_resume_refuses_a_damaged_checkpoint_record(tmp_path, capsys, latest, needle):
    cfg = tmp_path / "tiny.yml"
    cfg.write_text(NO_NORM)
    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    (out / "config.yml").write_text(_other_run_config(cfg, 0))
    (out / "checkpoints" / "latest.json").write_text(latest)
    (out / "checkpoints" / "model_256_steps.zip").write_bytes(b"never read")
    before = snapshot(tmp_path)
    assert train.main(["--resume", str(out), "--no-progress"]) == 2
    refused(capsys.readouterr().err, "train.py", f"--resume {out}", needle)
    assert snapshot(tmp_path) == before


# ------------------------------------------------------------------------------------------------
# evaluate.py: a run's damaged evaluation log, episodes the task cannot draw
# ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def untrained_run(tmp_path_factory):
    """A train.py run folder by hand: config.yml and an untrained PPO model (no normalisation)."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    import crane_env  # noqa: F401

    d = tmp_path_factory.mktemp("run") / "ppo_run"
    d.mkdir()
    (d / "config.yml").write_text(f"algo: ppo\nenv_id: {ENV}\nnormalize: null\n")
    env = gym.make(ENV)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, policy_kwargs={"net_arch": [8]}, device="cpu")
    model.save(d / "model.zip")
    env.close()
    return d


def _no_work(monkeypatch):
    """Any episode or oracle search now fails the test: the refusal must come before the work."""
    import agents.evaluate

    def work(*args, **kwargs):
        raise AssertionError("the evaluation started before the input was checked")

    monkeypatch.setattr(agents.evaluate, "run_episodes", work)
    monkeypatch.setattr(agents.evaluate, "prepare_oracles", work)


@pytest.mark.parametrize("damage", ["truncated", "empty", "not an evaluation log"])
def test_evaluate_refuses_a_damaged_evaluation_log_before_evaluating(untrained_run, tmp_path, capsys, monkeypatch,
                                                                    damage):
    import io
    import shutil

    import numpy as np

    run = tmp_path / "run"
    shutil.copytree(untrained_run, run)
    (run / "eval").mkdir()
    buf = io.BytesIO()
    if damage == "not an evaluation log":
        np.savez(buf, timesteps=np.arange(3), results=np.zeros((2, 1)))  # 3 steps, 2 rows of results
    else:
        np.savez(buf, timesteps=np.arange(3), results=np.zeros((3, 1)), successes=np.zeros((3, 1), dtype=bool))
    data = {"truncated": buf.getvalue()[: len(buf.getvalue()) // 2], "empty": b""}.get(damage, buf.getvalue())
    log = run / "eval" / "evaluations.npz"
    log.write_bytes(data)
    _no_work(monkeypatch)
    before = snapshot(tmp_path)
    assert ev.main(["--policy", str(run), "--episodes", "1", "--out", str(tmp_path / "rep"), "--no-progress"]) == 2
    refused(capsys.readouterr().err, "evaluate.py", f"--policy {run}", str(log))
    assert snapshot(tmp_path) == before


def test_evaluate_reads_a_sound_evaluation_log(untrained_run, tmp_path):
    """The check does not refuse what train.py writes (EvalCallback's arrays)."""
    import shutil

    import numpy as np

    run = tmp_path / "run"
    shutil.copytree(untrained_run, run)
    (run / "eval").mkdir()
    np.savez(run / "eval" / "evaluations.npz", timesteps=np.array([256, 512]), results=np.ones((2, 3)),
             ep_lengths=np.ones((2, 3)), successes=np.array([[True, False, True], [True, True, True]]))
    log = runs.evaluation_log(run, "--policy run")
    assert list(log["timesteps"]) == [256, 512] and log["successes"].mean() == pytest.approx(5 / 6)
    assert runs.evaluation_log(tmp_path, "--policy elsewhere") is None  # no log at all: no learning curve


def test_evaluate_refuses_episodes_the_task_cannot_draw_before_evaluating(tmp_path, capsys, monkeypatch):
    """A load of 100 t: at some seeds (3 and 8 of 0..11) no start and goal pose carries it with the
    task's support margin, and the task's reset raises ValueError("no feasible episode ..."); every
    episode is drawn once before the oracle plans or any policy runs."""
    _no_work(monkeypatch)
    before = snapshot(tmp_path)
    argv = ["--env", "TruckCrane/SlewSafe-v0", "--policy", "oracle", "--env-kwargs", "load_mass_range:(1e5, 1e5)",
            "--episodes", "12", "--out", str(tmp_path / "rep"), "--no-progress"]
    assert ev.main(argv) == 2
    refused(capsys.readouterr().err, "evaluate.py", "--env-kwargs", "cannot draw the episode of seed", "feasible")
    assert snapshot(tmp_path) == before


# ------------------------------------------------------------------------------------------------
# python -m crane_env.chart, python -m crane_env.paper
# ------------------------------------------------------------------------------------------------
def _unwritable_places(tmp_path: Path) -> list[Path]:
    places = []
    if Path("/proc/self").is_dir():  # no folder can be made under /proc, not even by root
        places.append(Path("/proc/crane_env_no_such/chart"))
    if os.geteuid() != 0:  # root writes into a read-only folder anyway
        ro = tmp_path / "read-only"
        ro.mkdir()
        ro.chmod(0o555)
        places.append(ro / "chart")
    return places


def test_chart_refuses_an_unwritable_out_before_any_work(tmp_path, capsys, monkeypatch):
    import crane_env.physics.rating
    from crane_env.chart.__main__ import main

    places = _unwritable_places(tmp_path)
    if not places:
        pytest.skip("no unwritable place on this system")

    def no_chart(*args, **kwargs):
        raise AssertionError("the chart was computed before --out was checked")

    monkeypatch.setattr(crane_env.physics.rating, "RatedChart", no_chart)
    for out in places:
        before = snapshot(tmp_path)
        assert main(["--out", str(out), "--no-dynamic", "--grid", "2x2", "--quiet"]) == 2
        refused(capsys.readouterr().err, CHART, f"--out {out}", "cannot")
        assert snapshot(tmp_path) == before and not out.exists()


def test_chart_refuses_a_parameter_given_twice_as_a_command(tmp_path):
    """The real process: `--param load_mass=1000 --param load_mass=2000` let the last one win."""
    out = tmp_path / "chart"
    p = subprocess.run([sys.executable, "-m", "crane_env.chart", "--out", str(out), "--param", "load_mass=1000",
                        "--param", "load_mass=2000", "--no-dynamic", "--quiet"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    refused(p.stderr, CHART, "--param load_mass", "twice")
    assert p.stdout == "" and not any(tmp_path.iterdir())


@pytest.mark.parametrize("flag", ["--bearing-rigidity", "--boom-angle"])
def test_chart_refuses_a_list_value_given_twice(tmp_path, capsys, flag):
    from crane_env.chart.__main__ import main

    value = {"--bearing-rigidity": "1e7,2e7,1e7", "--boom-angle": "40,40.0"}[flag]
    assert main(["--out", str(tmp_path / "chart"), flag, value, "--quiet"]) == 2
    refused(capsys.readouterr().err, CHART, flag, "twice")
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("case,needle", [
    ("not UTF-8", "not UTF-8"),  # was a raw UnicodeDecodeError (exit 1) not naming the file
    ("no generated blocks", "no block"),  # was refused only after every paper case had run
])
def test_paper_update_doc_refuses_a_bad_file_before_any_case(tmp_path, capsys, monkeypatch, case, needle):
    import crane_env.paper.__main__ as paper_main

    def no_runs(*args, **kwargs):
        raise AssertionError("the paper cases ran before --update-doc was checked")

    monkeypatch.setattr(paper_main, "run_all", no_runs)
    doc = tmp_path / "model.md"
    doc.write_bytes("Größe\n".encode("latin-1") if case == "not UTF-8" else b"# a doc with no generated block\n")
    before = snapshot(tmp_path)
    assert paper_main.main(["--update-doc", str(doc), "--quiet"]) == 2
    refused(capsys.readouterr().err, PAPER, f"--update-doc {doc}", needle)
    assert snapshot(tmp_path) == before


# ------------------------------------------------------------------------------------------------
# python -m agents.evaluate, tools/
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv,needles", [
    (["--policies"], ("--policies", "at least one")),  # evaluated nothing
    (["--env", "TruckCrane/Luff-v0", "--policies", "bring-in"], ("--policies bring-in", "slew")),  # a traceback
    (["--env", "NoSuchEnv-v0"], ("--env", "NoSuchEnv-v0")),  # gymnasium's traceback
])
def test_agents_evaluate_refuses_bad_policies_and_envs(capsys, monkeypatch, argv, needles):
    import agents.evaluate

    _no_work(monkeypatch)
    assert agents.evaluate.main([*argv, "--episodes", "1"]) == 2
    refused(capsys.readouterr().err, "python -m agents.evaluate", *needles)


def _tool(name: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"tool_{name}", ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_seed_table_refuses_a_run_given_twice_and_a_malformed_report(tmp_path, capsys):
    tool = _tool("seed_table")
    (tmp_path / "evaluation.json").write_text(json.dumps({"metrics": {"a": 0.5}}))  # was AttributeError
    assert tool.main([str(tmp_path), "--runs", "a"]) == 2
    refused(capsys.readouterr().err, "seed_table.py", "evaluation.json", "not an evaluate.py report")
    with pytest.raises(SystemExit) as e:  # the mean counted the run twice
        tool.main([str(tmp_path), "--runs", "a", "a"])
    assert e.value.code == 2
    refused(capsys.readouterr().err, "seed_table.py", "--runs", "twice")


def test_ood_table_refuses_a_foreign_out_folder_before_any_condition(tmp_path, capsys, monkeypatch):
    """Its ood.json and ood.md were written over whatever the folder held, after every condition ran."""
    _no_work(monkeypatch)
    tool = _tool("ood_table")
    out = tmp_path / "ood"
    out.mkdir()
    (out / "notes.md").write_text("mine")
    before = snapshot(tmp_path)
    assert tool.main(["--policy", "paper", "--episodes", "1", "--out", str(out)]) == 2
    refused(capsys.readouterr().err, "tools/ood_table.py", f"--out {out}", "notes.md")
    assert snapshot(tmp_path) == before


def test_oracle_margins_refuses_a_margin_given_twice(tmp_path, capsys):
    tool = _tool("oracle_margins")
    assert tool.main(["--margins", "0.03", "0.03", "--out", str(tmp_path / "m"), "--quiet"]) == 2
    refused(capsys.readouterr().err, "tools/oracle_margins.py", "--margins", "twice")
    assert not any(tmp_path.iterdir())
