"""benchmarks/ab_pinned.py: the order in which the two checkouts are launched and pinned, and the
start barrier of their timed rounds (with stand-in checkouts whose Python is this one)."""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "ab_pinned.py"
_spec = importlib.util.spec_from_file_location("ab_pinned", _PATH)
AB = importlib.util.module_from_spec(_spec)
sys.modules["ab_pinned"] = AB
_spec.loader.exec_module(AB)

needs_taskset = pytest.mark.skipif(shutil.which("taskset") is None or (os.cpu_count() or 1) < 2,
                                   reason="needs Linux taskset and 2 cores")

#: a stand-in for the probe: warm, "ready", then what it read on stdin and where it runs
FAKE = r"""
import json, os, sys
print("ready", flush=True)
line = sys.stdin.readline()
print(json.dumps({"got": line, "cores": sorted(os.sched_getaffinity(0)), "who": os.getcwd(),
                  "single": [1.0], "vec": [2.0]}))
"""


def _checkout(root: Path, name: str) -> Path:
    d = root / name
    (d / ".venv" / "bin").mkdir(parents=True)
    (d / ".venv" / "bin" / "python").symlink_to(sys.executable)
    return d


def test_sessions_swap_cores_every_session_and_the_launch_order_every_pair(monkeypatch):
    calls = []

    def fake_both(a, b, a_core, a_first, args, barrier):
        calls.append((a_core, a_first, args[0] == "-c", barrier))
        if args[0] == "-c":
            return {"single": [1.0], "vec": [1.0]}, {"single": [2.0], "vec": [4.0]}
        return {"steps_per_s_trials": [1.0, 1.0]}, {"steps_per_s_trials": [3.0, 3.0]}

    monkeypatch.setattr(AB, "_both", fake_both)
    result = AB.compare(Path("A"), Path("B"), sessions=8, rounds=2)
    probe = [(c, f) for c, f, is_probe, barrier in calls if is_probe and barrier]
    model = [(c, f) for c, f, is_probe, barrier in calls if not is_probe and not barrier]
    # each core-swapped pair has one launch order, and both orders are there equally often
    expected = [(0, True), (1, True), (0, False), (1, False)] * 2
    assert probe == expected and model == expected and len(calls) == 16
    assert result["single"]["ratio"] == 2.0 and result["vec"]["ratio"] == 4.0 and result["model"]["ratio"] == 3.0
    assert len(result["vec"]["ratio_per_pair"]) == 4


@needs_taskset
@pytest.mark.parametrize("a_first", [True, False])
@pytest.mark.parametrize("a_core", [0, 1])
def test_both_pins_each_checkout_and_lets_them_start_together(tmp_path, a_core, a_first):
    a, b = _checkout(tmp_path, "a"), _checkout(tmp_path, "b")
    ra, rb = AB._both(a, b, a_core, a_first, ["-c", FAKE], barrier=True)
    assert ra["got"] == rb["got"] == "go\n"  # released only by the barrier
    assert ra["cores"] == [a_core] and rb["cores"] == [1 - a_core]
    assert Path(ra["who"]) == a and Path(rb["who"]) == b  # A's result is A's whatever the launch order


@needs_taskset
def test_a_checkout_that_fails_before_ready_is_named(tmp_path):
    a, b = _checkout(tmp_path, "good"), _checkout(tmp_path, "bad")
    crash = "import os, sys\nif os.path.basename(os.getcwd()) == 'bad': sys.exit(3)\n" + FAKE
    with pytest.raises(SystemExit, match=r"^ab_pinned.py: the env probe failed in .*bad \(exit 3\)$"):
        AB._both(a, b, 0, True, ["-c", crash], barrier=True)


def test_sessions_must_be_a_multiple_of_four(capsys):
    with pytest.raises(SystemExit):
        AB.main(["--a", ".", "--b", ".", "--sessions", "6"])
    assert "--sessions must be a multiple of 4" in capsys.readouterr().err
