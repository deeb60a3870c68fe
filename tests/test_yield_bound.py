"""tools/yield_bound.py: what the yielding soil leaves possible, checked against the environment's own
dynamics."""

import importlib.util
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import crane_env  # noqa: F401

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("yield_bound", ROOT / "tools" / "yield_bound.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _first_lift_held(seed: int) -> float | None:
    """The first time [s] a support of the crane held at rest in its start pose is lifted."""
    env = gym.make("TruckCrane/SlewSafe-v0", soil_yield=True)
    env.reset(seed=seed)
    while True:
        _, _, term, trunc, info = env.step(np.zeros(4, np.float32))
        if info["stability_class"] != 0:
            return info["time"]
        if term or trunc:
            return None


def test_the_yield_bound_finds_the_lost_goal_and_agrees_with_the_crane_held_at_rest(tmp_path):
    """Test episodes 1031-1033 and 1002: at 1032 the goal pose lifts a support at rest 0.8 s into the
    pad's sinking, long before the drives could bring the load there; at 1002 the start pose lifts one
    once the pad has sunk, and the environment's crane held there lifts one at that moment too (its
    dynamics within a control period or two of the statics)."""
    tool = _tool()
    out = tmp_path / "yb"
    assert tool.main(["--episodes", "3", "--seed", "1031", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "yield_bound.json").read_text())
    assert doc["lost"] == [1032] and doc["host"]["cores"] and doc["date"]
    row = {r["seed"]: r for r in doc["rows"]}[1032]
    assert row["yield_onset"] < row["goal_lifts_at"] < row["yield_onset"] + row["yield_duration"]
    assert row["goal_lifts_at"] < row["bound"] and row["goal_least_share_sunk"] == 0.0
    md = (out / "yield_bound.md").read_text()
    assert "| the most clean successes any controller can have | 2 of 3 (67 %) |" in md
    assert tool.main(["--episodes", "1", "--seed", "1002", "--out", str(out), "--quiet"]) == 0  # its own folder
    start = json.loads((out / "yield_bound.json").read_text())["rows"][0]["start_lifts_at"]
    assert start is not None and abs(_first_lift_held(1002) - start) <= 0.25
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "keep.txt").write_text("x")
    assert tool.main(["--episodes", "1", "--out", str(tmp_path / "other"), "--quiet"]) == 2
    assert (tmp_path / "other" / "keep.txt").read_text() == "x"
    assert tool.main(["--episodes", "0", "--out", str(tmp_path / "new"), "--quiet"]) == 2
    assert not (tmp_path / "new").exists()
