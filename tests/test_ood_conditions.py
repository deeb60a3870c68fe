"""Every shipped condition of tools/ood_table.py is accepted by its task's environment (with and
without the safety filter): a range narrowed in crane_env must not leave a condition that only
fails when its turn comes in a long run."""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import crane_env  # noqa: E402,F401  (registers the ids)
from agents.runs import check_env_kwargs, parse_key_values  # noqa: E402
from tools.ood_table import CONDITION_SETS  # noqa: E402

CASES = [(set_name, env_id, name, items) for set_name, (env_id, conditions) in CONDITION_SETS.items()
         for name, _, items in conditions]


@pytest.mark.parametrize("set_name,env_id,name,items", CASES, ids=[f"{c[0]}-{c[2]}" for c in CASES])
def test_every_shipped_condition_builds_its_environment(set_name, env_id, name, items):
    kwargs = parse_key_values(items, f"condition {name}")
    check_env_kwargs(env_id, kwargs, f"condition {name}")
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()
    if set_name == "slew-safe":  # make slew-safe runs these inside the deployable filter too
        check_env_kwargs(env_id, {**kwargs, "safety_filter": {"variant": "deployable", "margin": 0.02}},
                         f"condition {name}")


def test_only_re_runs_some_conditions_and_keeps_the_other_rows(tmp_path):
    """``--only`` into a folder holding a table of the same episodes: the re-run condition's rows
    are replaced, the others kept in the conditions' order, and both commands recorded."""
    import json

    from tools import ood_table

    out = tmp_path / "table"
    common = ["--conditions", "slew-safe", "--policy", "bring-in", "--episodes", "2", "--seed", "1000", "--out",
              str(out)]
    assert ood_table.main([*common, "--only", "default", "--only", "soft_soil"]) == 0
    first = json.loads((out / "ood.json").read_text())
    assert ood_table.main([*common, "--only", "default"]) == 0
    second = json.loads((out / "ood.json").read_text())
    assert [r["condition"] for r in second["rows"]] == ["default", "soft_soil"]
    assert second["rows"][1] == first["rows"][1]
    assert len(second["commands"]) == 2 and "--only soft_soil" in second["commands"][0]
    assert ood_table.main([*common[:-4], "--seed", "7", "--out", str(out), "--only", "default"]) == 0
    assert [r["condition"] for r in json.loads((out / "ood.json").read_text())["rows"]] == ["default"]
