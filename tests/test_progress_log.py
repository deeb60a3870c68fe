"""train.py's periodic log line (agents.callbacks.ProgressLog) when its output is not a terminal."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: a tiny PPO run on SlewSafe: 8 cranes in the compiled batch, 2 s episodes (20 steps), so that
#: episodes end within its 1,280 steps
CONFIG = """\
TruckCrane/SlewSafe-v0:
  policy: MlpPolicy
  n_envs: 8
  n_steps: 32
  batch_size: 128
  n_epochs: 1
  policy_kwargs: "dict(net_arch=[16, 16])"
"""
LINE = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d train: steps (\d+)/(\d+) \(\d+ %\) \| (\d+) steps/s \| "
                  r"episodes (\d+) (?:\| return (-?[\d.]+) \| success (\d+) % \| clean success (\d+) % \| "
                  r"cost ([\d.]+) )?\| left (.+)$")  # the episodes' means once one has ended


def test_train_py_piped_logs_periodic_lines_with_the_run_s_progress(tmp_path):
    cfg = tmp_path / "tiny.yml"
    cfg.write_text(CONFIG)
    out = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "train.py", "--env", "TruckCrane/SlewSafe-v0", "--config", str(cfg), "--timesteps", "1280",
         "--out", str(out), "--eval-freq", "0", "--threads", "1", "--env-kwargs", "time_limit:2.0",
         "--log-interval", "0.05"],
        cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"},
        capture_output=True, text=True, timeout=600)  # pipes: not a terminal
    assert done.returncode == 0, done.stderr[-3000:]
    lines = [line for line in done.stderr.splitlines() if " train: " in line]
    assert len(lines) >= 2, done.stderr[-3000:]  # one or more on the interval, and one at the end
    fields = [LINE.match(line) for line in lines]
    assert all(fields), lines
    steps = [int(m.group(1)) for m in fields]
    assert steps == sorted(steps) and steps[-1] == 1280 and {int(m.group(2)) for m in fields} == {1280}
    assert all((m.group(5) is None) == (m.group(4) == "0") for m in fields), lines
    last = fields[-1]
    assert int(last.group(4)) >= 8 * (1280 // 8 // 20) - 8  # 2 s episodes of 8 cranes
    assert 0 <= int(last.group(6)) <= 100 and 0 <= int(last.group(7)) <= int(last.group(6))
    assert float(last.group(8)) >= 0 and float(last.group(5)) < 0  # -1 per second at least
    assert last.group(9) == "0 s"


@pytest.mark.parametrize("tty,given,expected", [(False, None, 60.0), (True, None, 0.0), (True, 5.0, 5.0),
                                                (False, 0.0, 0.0)])
def test_the_log_interval_defaults_to_a_minute_off_a_terminal_and_none_on_one(monkeypatch, tty, given, expected):
    from agents.callbacks import LOG_INTERVAL, log_interval

    class Stream:
        def isatty(self):
            return tty

    monkeypatch.setattr(sys, "stderr", Stream())
    assert LOG_INTERVAL == 60.0
    assert log_interval(given) == expected


@pytest.mark.parametrize("value", ["-1", "nan", "inf", "soon"])
def test_a_bad_log_interval_is_one_line_and_exit_2(value, capsys):
    sys.path.insert(0, str(ROOT))
    import train

    with pytest.raises(SystemExit) as e:
        train.parse_args(["--out", "x", "--log-interval", value])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--log-interval" in err[-1] and value in err[-1]


def test_behaviour_cloning_off_a_terminal_logs_lines_not_a_redrawn_bar(capsys):
    from agents.pretrain import LogLines

    bar = LogLines(512, "behaviour cloning")
    bar.update(256)  # within the interval: no line
    bar.set_postfix_str("fitting 195584 samples")  # a stage: a line
    bar.update(256)
    bar.close()
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert "\r" not in err and len(lines) == 2, err
    assert re.search(r"behaviour cloning: 256/512 episodes \| fitting 195584 samples \| \d+ s$", lines[0])
    assert re.search(r"behaviour cloning: 512/512 episodes \| done \| \d+ s$", lines[1])
