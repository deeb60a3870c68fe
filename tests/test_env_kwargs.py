"""--env-kwargs of evaluate.py and train.py: RL Zoo's ``key:value`` syntax, checked against the
environment's arguments (one-line errors, exit status 2), recorded in the results."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import evaluate as ev  # noqa: E402  (top-level scripts of the repository)
import train  # noqa: E402
from agents import runs  # noqa: E402
from agents.io import UserError  # noqa: E402

ENV = "TruckCrane/Slew-v0"
SOFT = "ground_stiffness_range:(3e6, 4e6)"


def _one_line(err: str, prog: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), err
    return lines[0]


def test_the_zoo_syntax_reads_python_literals_without_eval():
    got = runs.parse_key_values([SOFT, "observation_noise:0.02", "time_cost:-0.0", "task_distribution:dict(a=1)"],
                                "--env-kwargs")
    assert got == {"ground_stiffness_range": [3e6, 4e6], "observation_noise": 0.02, "time_cost": -0.0,
                   "task_distribution": {"a": 1}}
    for bad, needle in [("noise", "is not key:value"), (":1", "is not key:value"),
                        ("time_cost:__import__('os')", "unsupported expression"), ("time_cost:(1,", "not a valid")]:
        with pytest.raises(UserError, match=needle):
            runs.parse_key_values([bad], "--env-kwargs")
    with pytest.raises(UserError, match="time_cost is given twice"):
        runs.parse_key_values(["time_cost:1", "time_cost:2"], "--env-kwargs")


def test_evaluate_on_softer_soil_records_the_arguments(tmp_path, capsys):
    """The issue's command: five episodes of max-rate on 3-4 MN/m soil (the defaults draw 5-40 MN/m),
    recorded in evaluation.json and report.md; the soil changes what the crane does."""
    args = ["--env", ENV, "--policy", "max-rate", "--episodes", "5", "--no-progress"]
    assert ev.main([*args, "--json"]) == 0
    default = json.loads(capsys.readouterr().out)["max-rate"]
    assert ev.main([*args, "--env-kwargs", SOFT, "--json"]) == 0
    soft = json.loads(capsys.readouterr().out)["max-rate"]
    assert soft["episodes"] == 5 and soft["success_rate"] == 1.0
    assert soft["max_abs_xi4_mean"] != default["max_abs_xi4_mean"]  # the same episodes on other soil
    out = tmp_path / "rep"
    assert ev.main([*args, "--env-kwargs", SOFT, "observation_noise:0.01", "--out", str(out)]) == 0
    doc = json.loads((out / "evaluation.json").read_text())
    assert doc["env_kwargs"] == {"ground_stiffness_range": [3e6, 4e6], "observation_noise": 0.01}
    assert "`ground_stiffness_range=[3000000.0, 4000000.0]`" in (out / "report.md").read_text()


@pytest.mark.parametrize("items,needle", [
    (["ground_stifness_range:(3e6, 4e6)"], "unknown environment argument(s) ground_stifness_range"),
    (["ground_stiffness_range:(4e6, 3e6)"], "must have low <= high"),
    (["ground_stiffness_range:(3e6,)"], "must be a range"),
    (["observation_noise:-1"], "observation_noise = -1 is outside"),
    (["task:'luff'"], "unknown environment argument(s) task"),
    (["soil"], "is not key:value"),
])
def test_bad_env_kwargs_are_one_line_exit_2(tmp_path, capsys, items, needle):
    out = tmp_path / "rep"
    assert ev.main(["--policy", "max-rate", "--episodes", "1", "--env-kwargs", *items, "--out", str(out)]) == 2
    assert needle in _one_line(capsys.readouterr().err, "evaluate.py")
    assert not out.exists()
    run = tmp_path / "run"
    assert train.main(["--timesteps", "64", "--out", str(run), "--env-kwargs", *items, "--no-progress"]) == 2
    assert needle in _one_line(capsys.readouterr().err, "train.py")
    assert not run.exists()


def test_train_env_kwargs_replace_the_configs_and_reach_the_run_config(tmp_path):
    cfg = tmp_path / "c.yml"
    cfg.write_text(f"{ENV}:\n  policy: MlpPolicy\n  n_envs: 2\n  env_kwargs: {{time_limit: 20.0}}\n")
    assert runs.build_config(ENV, "ppo", config=cfg, timesteps=64).env_kwargs == {"time_limit": 20.0}
    rc = runs.build_config(ENV, "ppo", config=cfg, timesteps=64,
                           env_kwargs=runs.parse_key_values([SOFT], "--env-kwargs"))
    assert rc.env_kwargs == {"ground_stiffness_range": [3e6, 4e6]}  # replaced, as rl_zoo3 does
    venv = runs.make_vec_env(rc, 2, 0)
    try:
        assert venv.get_attr("setup")[0].distribution.ground_stiffness == (3e6, 4e6)
    finally:
        venv.close()


def test_a_policy_and_the_same_policy_inside_the_safety_filter_in_one_report(tmp_path, capsys):
    """``--policy P+filter`` flies P inside the safety filter of ``--filter`` on the same episodes: on
    heavy SlewSafe cranes the stability-blind law lifts supports, inside the filter it lifts none, and
    the report names the filter and counts its interventions."""
    out = tmp_path / "rep"
    args = ["--env", "TruckCrane/SlewSafe-v0", "--policy", "feedback", "--policy", "feedback+filter",
            "--episodes", "3", "--seed", "1000", "--no-progress", "--settle", "0.5",
            "--filter", "dict(variant='privileged', margin=0.0)", "--out", str(out)]
    assert ev.main(args) == 0
    doc = json.loads((out / "evaluation.json").read_text())
    plain, filtered = doc["metrics"]["feedback"], doc["metrics"]["feedback+filter"]
    assert plain["lift_rate"] > 0 and plain["filter_interventions_mean"] is None
    assert filtered["lift_rate"] == 0 and filtered["tip_over_rate"] == 0
    assert filtered["filter_interventions_mean"] > 0 and filtered["filter_ground_error_mean"] == 0.0
    assert doc["filter"] == {"variant": "privileged", "margin": 0.0}
    assert "inside the safety filter" in (out / "report.md").read_text()
    capsys.readouterr()


@pytest.mark.parametrize("args,needle", [
    (["--policy", "oracle+filter"], "an oracle plans on the true crane"),
    (["--policy", "feedback+filter", "--filter", "dict(variant='psychic')"], "safety filter variant"),
    (["--policy", "feedback+filter", "--filter", "dict(margin=2)"], "margin"),
    (["--policy", "feedback+filter", "--env-kwargs", "safety_filter:True"], "already puts every policy"),
])
def test_bad_filtered_policies_are_one_line_exit_2(tmp_path, capsys, args, needle):
    out = tmp_path / "rep"
    assert ev.main(["--env", "TruckCrane/SlewSafe-v0", "--episodes", "1", *args, "--out", str(out)]) == 2
    assert needle in _one_line(capsys.readouterr().err, "evaluate.py")
    assert not out.exists()
