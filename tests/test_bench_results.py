"""The benchmarks' results files and the speed table rendered from them (benchmarks/_results.py,
benchmarks/speed_table.py, benchmarks/run_all.py): what a record holds, which runs the table
quotes, the README block, and one benchmark's ``--out`` end to end (a tiny run)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"
sys.path.insert(0, str(BENCH))

import _results  # noqa: E402
import run_all  # noqa: E402
import speed_table  # noqa: E402

HOST = {"cpu": "Test CPU", "cores": 2, "logical_cpus": 2, "llvm_cpu": "znver3", "simd": "avx2", "simd_doubles": 4,
        "machine": "x86_64", "os": "Linux"}


def record(benchmark, session, date, figures, anchors=None, ratios=None, load=(0.5, 1.0), commit="0123456789" * 4):
    """A record as ``_results.Run.record`` writes it, with a fixed host and date."""
    return {"schema": 1, "benchmark": benchmark, "command": f"python benchmarks/{benchmark}.py --out",
            "session": session, "date": date, "seconds": 10.0,
            "load_average": {"start": [load[0], 0.4, 0.3], "end": [load[1], 0.4, 0.3]},
            "host": HOST, "software": {"python": "3.11.0", "numpy": "2.0"}, "git": {"commit": commit, "dirty": False},
            "figures": figures, "anchors": anchors or {}, "ratios": ratios or {}, "details": {}}


def model_run(session, date, periods, with_error=False):
    S = _results.summary
    trials = [0.9 * periods, periods, 1.1 * periods]
    pend = [100_000.0] * 3
    figures = {"steps_per_s": S(trials, "periods per second", "1/s")}
    if with_error:
        figures["max_rel_error"] = S([5.2e-5], "max relative error", "rel")
    return record("bench_model", session, date, figures,
                  {"pendulum_steps_per_s": S(pend, "Pendulum steps per second", "1/s")},
                  {"ratio_to_pendulum": _results.ratio(trials, pend, "steps_per_s", "pendulum_steps_per_s",
                                                       "periods per Pendulum step")})


def env_run(session, date):
    S = _results.summary
    return record("bench_env", session, date,
                  {"env_steps_per_s": S([54_000], "env.step per second", "1/s"),
                   "vec_env_steps_per_s": S([297_000], "batched steps per second", "1/s")},
                  {"pendulum_steps_per_s": S([90_000], "Pendulum env.step per second", "1/s"),
                   "cartpole_vec_steps_per_s": S([10_600_000], "CartPole batched steps per second", "1/s")},
                  {"env_ratio_to_pendulum": _results.ratio([54_000], [90_000], "env_steps_per_s",
                                                           "pendulum_steps_per_s", "x Pendulum"),
                   "vec_ratio_to_cartpole": _results.ratio([297_000], [10_600_000], "vec_env_steps_per_s",
                                                           "cartpole_vec_steps_per_s", "x CartPole")},
                  load=(1.5, 2.25))


@pytest.fixture
def results(tmp_path):
    """A results folder: two sessions of bench_model (the older one must not be quoted), one run
    of bench_env, nothing of the other benchmarks; and a README with the markers."""
    d = tmp_path / "results"
    d.mkdir()
    model = [model_run("old", "2030-01-01T10:00:00Z", 10_000.0, with_error=True),
             model_run("new", "2030-01-02T10:00:00Z", 80_000.0, with_error=True),
             model_run("new", "2030-01-02T10:05:00Z", 90_000.0),
             model_run("new", "2030-01-02T10:10:00Z", 70_000.0)]
    (d / "bench_model.json").write_text(json.dumps(model), encoding="utf-8")
    (d / "bench_env.json").write_text(json.dumps([env_run("s", "2030-01-02T10:02:00Z")]), encoding="utf-8")
    readme = tmp_path / "README.md"
    readme.write_text(f"# Title\n\n## Speed\n\nIntro.\n\n{speed_table.START}\nold table\n{speed_table.END}\n\n"
                      "## Next\ntext\n", encoding="utf-8")
    return d, readme


EXPECTED_TABLE = """\
| quantity | median (range of the runs) | ratio to the anchor (range) | anchor, same process: median |
|---|---|---|---|
| periods per second | 80,000 (70,000-90,000) | 0.80 (0.70-0.90) | Pendulum steps per second: 100,000 |
| max relative error | 5.2e-05 | | |
| env.step per second | 54,000 | 0.60 | Pendulum env.step per second: 90,000 |
| batched steps per second | 297,000 | 0.028 | CartPole batched steps per second: 10.6 M |
| `bench_train.py` `env_steps_per_s` | not measured (`python benchmarks/bench_train.py --out`) | | |
| `bench_train.py` `env_share` | not measured (`python benchmarks/bench_train.py --out`) | | |
| `bench_train_slewsafe` `env_steps_per_s` | not measured (`python benchmarks/bench_train.py --env \
TruckCrane/SlewSafe-v0 --out`) | | |
| `bench_train_slewsafe` `env_share` | not measured (`python benchmarks/bench_train.py --env \
TruckCrane/SlewSafe-v0 --out`) | | |
| `bench_train_ppo_tested` `env_steps_per_s` | not measured (`python benchmarks/bench_train.py --env \
TruckCrane/SlewSafe-v0 --config agents/hyperparams/tested/ppo.yml --out`) | | |
| `bench_train_ppo_tested` `env_share` | not measured (`python benchmarks/bench_train.py --env \
TruckCrane/SlewSafe-v0 --config agents/hyperparams/tested/ppo.yml --out`) | | |
| `bench_render.py` `rgb_array_s_per_frame` | not measured (`python benchmarks/bench_render.py --out`) | | |
| `bench_chart.py` `chart_tipping_only_s` | not measured (`python benchmarks/bench_chart.py --out`) | | |"""


def test_the_table_quotes_the_newest_session_medians_with_the_ratio_beside_each_figure(results):
    d, readme = results
    changed = speed_table.render(d, readme, d / "README.md")
    assert set(changed) == {readme, d / "README.md"}
    text = readme.read_text(encoding="utf-8")
    block = text.split(speed_table.START + "\n")[1].split(speed_table.END)[0]
    table, line = block.strip().split("\n\n")
    assert table == EXPECTED_TABLE
    # one line below: host, load and commit of the quoted runs (their dates on the results page); no history
    assert line.startswith("Medians of 1-3 runs of each benchmark on Test CPU, 2 cores, AVX2, 4 doubles per vector, "
                           "load average 0.5-2.2, commit 0123456789; written by `make bench`")
    assert "2030-01-0" not in text and "10,000" not in text
    assert "2030-01-02 (UTC)" in (d / "README.md").read_text(encoding="utf-8")
    # the rest of the README is untouched
    assert text.startswith("# Title\n\n## Speed\n\nIntro.\n\n" + speed_table.START + "\n")
    assert text.endswith(speed_table.END + "\n\n## Next\ntext\n")


def test_the_results_page_names_host_date_command_and_every_run(results):
    d, readme = results
    speed_table.render(d, readme, d / "README.md")
    page = (d / "README.md").read_text(encoding="utf-8")
    section = page.split("## bench_model")[1].split("## bench_env")[0]
    assert "runs: 3, session `new`, 2030-01-02T10:00:00Z to 2030-01-02T10:10:00Z" in section
    assert "`python benchmarks/bench_model.py --out`" in section and "LLVM CPU `znver3`" in section
    assert "| `steps_per_s` | periods per second | 80,000 | 80,000, 90,000, 70,000 | 3 |" in section
    assert "| `ratio_to_pendulum` (steps_per_s / pendulum_steps_per_s) | periods per Pendulum step | 0.80 | " \
           "0.80, 0.90, 0.70 | 3 |" in section
    assert "No records: `python benchmarks/bench_train.py --out`." in page


@pytest.mark.parametrize(("v", "unit", "text"), [(79_712.3, "1/s", "79,700"), (9_712_000.0, "1/s", "9.71 M"),
                                                 (0.0996, "x", "0.10"), (1.974, "x", "2.0"), (0.02834, "x", "0.028"),
                                                 (0.0302, "s", "0.0302 s"), (1.5, "s", "1.50 s"),
                                                 (0.097, "share", "9.7 %"), (0.113, "share", "11 %"),
                                                 (5.2e-5, "rel", "5.2e-05")])
def test_figures_are_written_to_their_significant_digits(v, unit, text):
    assert speed_table.value(v, unit) == text


def test_a_range_carries_its_unit_once():
    entry = {**_results.summary([0.0337], "frame", "s"), "min": 0.0213, "max": 0.0441, "runs": [0.0213, 0.0337, 0.0441]}
    assert speed_table.with_range(entry) == "0.0337 s (0.0213-0.0441 s)"
    entry = {**_results.summary([0.063], "share", "share"), "min": 0.048, "max": 0.078, "runs": [0.048, 0.063, 0.078]}
    assert speed_table.with_range(entry) == "6.3 % (4.8-7.8 %)"


def test_check_says_whether_the_files_are_up_to_date(results, capsys):
    d, readme = results
    args = ["--results", str(d), "--readme", str(readme)]
    assert speed_table.main([*args, "--check"]) == 1
    assert "old table" in readme.read_text(encoding="utf-8")  # --check writes nothing
    assert speed_table.main(args) == 0
    assert speed_table.main([*args, "--check"]) == 0


def test_a_readme_without_the_markers_or_a_broken_results_file_is_refused_in_one_line(results, capsys):
    d, readme = results
    readme.write_text("# no markers\n", encoding="utf-8")
    assert speed_table.main(["--results", str(d), "--readme", str(readme)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and speed_table.START in err and readme.read_text(encoding="utf-8") == "# no markers\n"
    (d / "bench_env.json").write_text("{not json", encoding="utf-8")
    readme.write_text(f"{speed_table.START}\n{speed_table.END}\n", encoding="utf-8")
    assert speed_table.main(["--results", str(d), "--readme", str(readme)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "bench_env.json" in err


def test_a_record_holds_the_host_software_commit_and_date():
    run = _results.Run("bench_x", ["--out"])
    S = _results.summary
    rec = run.record({"f": S([2.0, 4.0, 3.0], "figure", "1/s")}, {"a": S([1.0, 1.0, 2.0], "anchor", "1/s")},
                     {"r": _results.ratio([2.0, 4.0, 3.0], [1.0, 1.0, 2.0], "f", "a", "ratio")}, {"raw": 1})
    assert rec["schema"] == _results.SCHEMA and rec["benchmark"] == "bench_x"
    assert rec["command"] == "python benchmarks/bench_x.py --out"
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", rec["date"])
    assert {"cpu", "cores", "llvm_cpu", "simd", "simd_doubles", "os"} <= set(rec["host"])
    assert rec["host"]["cores"] >= 1 and rec["host"]["simd_doubles"] in (1, 2, 4, 8) and rec["host"]["cpu"]
    assert {"python", "numpy", "numba", "llvmlite", "torch", "gymnasium"} <= set(rec["software"])
    assert rec["software"]["numpy"] and rec["software"]["numba"]
    assert re.fullmatch(r"[0-9a-f]{40}", rec["git"]["commit"]) and isinstance(rec["git"]["dirty"], bool)
    assert len(rec["load_average"]["start"]) == 3
    assert rec["figures"]["f"]["median"] == 3.0 and (rec["figures"]["f"]["min"], rec["figures"]["f"]["max"]) == (2, 4)
    assert rec["ratios"]["r"]["trials"] == [2.0, 4.0, 1.5] and rec["ratios"]["r"]["median"] == 2.0
    inside, outside = str(ROOT / "benchmarks" / "results" / "x.json"), str(Path("/elsewhere/x.json").resolve())
    assert _results.command_line("bench_x", ["--out", inside, "--module", outside]) == \
        f"python benchmarks/bench_x.py --out benchmarks/results/x.json --module {outside}"
    with pytest.raises(ValueError, match="ratio 'r' must name a figure and an anchor"):
        run.record({}, {}, {"r": rec["ratios"]["r"]}, {})


def test_a_config_variant_of_bench_train_is_its_own_benchmark_and_names_the_script_that_ran():
    import bench_train

    assert bench_train.benchmark_name(None) == "bench_train"
    # the default config of another id is a benchmark of its own, not a record among Slew-v0's
    assert bench_train.benchmark_name(None, None, "TruckCrane/SlewSafe-v0") == "bench_train_slewsafe"
    assert bench_train.benchmark_name(None, "runs/x", "TruckCrane/SlewSafe-v0") == "bench_train_slewsafe_warm"
    assert bench_train.parse_args(["--env", "TruckCrane/SlewSafe-v0", "--out"]).out.endswith(
        "bench_train_slewsafe.json")
    assert bench_train._what({"config": str(ROOT / "agents" / "hyperparams" / "ppo.yml"),
                              "env_id": "TruckCrane/SlewSafe-v0"}) == "default config of `TruckCrane/SlewSafe-v0`"
    assert bench_train.benchmark_name("agents/hyperparams/sac.yml") == "bench_train_sac"
    assert bench_train.benchmark_name("agents/hyperparams/filtered/ppo.yml") == "bench_train_ppo_filtered"
    warm = bench_train.benchmark_name("agents/hyperparams/filtered/ppo.yml", "runs/x")
    assert warm == "bench_train_ppo_filtered_warm"
    with pytest.raises(SystemExit):  # a warm start needs a run that cloned: one line on stderr, status 2
        bench_train.parse_args(["--warm-start", str(ROOT / "no_such_run")])
    config = str(ROOT / "agents" / "hyperparams" / "filtered" / "ppo.yml")
    argv = ["--env", "TruckCrane/SlewSafe-v0", "--config", config]
    run = _results.Run("bench_train_ppo_filtered", argv, script="bench_train")
    f = _results.summary([1.0, 2.0], "f", "1/s")
    rec = run.record({"f": f}, {}, {}, {})
    assert rec["benchmark"] == "bench_train_ppo_filtered"
    assert rec["command"] == ("python benchmarks/bench_train.py --env TruckCrane/SlewSafe-v0 --config "
                              "agents/hyperparams/filtered/ppo.yml")
    out = {"config": argv[-1], "env_id": "TruckCrane/SlewSafe-v0"}
    assert bench_train._what(out) == "`filtered/ppo.yml` on `TruckCrane/SlewSafe-v0`"
    assert bench_train._what({"config": str(ROOT / "agents" / "hyperparams" / "ppo.yml")}) == "default config"


@pytest.mark.parametrize(("features", "expected"), [({"avx512f", "avx2", "avx", "sse2"}, ("avx512f", 8)),
                                                    ({"avx2", "avx", "sse2"}, ("avx2", 4)),
                                                    ({"sse2", "sse4.2"}, ("sse2", 2)), ({"neon"}, ("neon", 2)),
                                                    (set(), (None, 1))])
def test_the_vector_width_is_the_widest_extension_the_cpu_has(features, expected):
    assert _results.simd_of(features) == expected


def test_append_keeps_the_newest_sessions_and_never_overwrites_a_foreign_file(tmp_path):
    path = tmp_path / "sub" / "bench_model.json"
    for k in range(_results.KEEP_SESSIONS + 2):
        _results.append(path, model_run(f"s{k}", f"2030-01-0{k + 1}T10:00:00Z", 1000.0 + k))
        _results.append(path, model_run(f"s{k}", f"2030-01-0{k + 1}T10:01:00Z", 1000.0 + k))
    records = _results.read(path)
    sessions = [r["session"] for r in records]
    assert sessions == [s for k in range(2, _results.KEEP_SESSIONS + 2) for s in (f"s{k}", f"s{k}")]
    with pytest.raises(_results.ResultsError, match="holds records of bench_model, not of bench_env"):
        _results.append(path, env_run("x", "2031-01-01T00:00:00Z"))
    assert _results.read(path) == records
    broken = tmp_path / "broken.json"
    broken.write_text('{"a": 1}', encoding="utf-8")
    with pytest.raises(_results.ResultsError, match="not a list of benchmark records"):
        _results.append(broken, env_run("x", "2031-01-01T00:00:00Z"))
    assert broken.read_text(encoding="utf-8") == '{"a": 1}'


def test_make_bench_interleaves_the_runs_of_one_session():
    steps = run_all.plan(2, ["bench_model", "bench_env"], Path("R"))
    assert [(k, name) for k, name, _ in steps] == [(0, "bench_model"), (0, "bench_env"), (1, "bench_model"),
                                                   (1, "bench_env")]
    assert "--skip-accuracy" not in steps[0][2] and "--skip-accuracy" in steps[2][2]
    assert all(cmd[-2:] == ["--out", str(Path("R") / f"{name}.json")] for _, name, cmd in steps)


def test_bench_model_out_appends_a_valid_record(tmp_path):
    """The cheapest benchmark, tiny: its ``--out`` record against its own stdout."""
    out = tmp_path / "bench_model.json"
    env = {**os.environ, "BENCH_SESSION": "test-session", "NUMBA_NUM_THREADS": "1"}
    cmd = [sys.executable, str(BENCH / "bench_model.py"), "--json", "--periods", "20", "--repeats", "2",
           "--skip-accuracy", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout)
    records = _results.read(out)
    assert len(records) == 1 and records[0]["session"] == "test-session"
    rec = records[0]
    assert rec["benchmark"] == "bench_model" and rec["command"].startswith("python benchmarks/bench_model.py --json")
    fig, anchor, ratio = rec["figures"]["steps_per_s"], rec["anchors"]["pendulum_steps_per_s"], \
        rec["ratios"]["ratio_to_pendulum"]
    assert fig["trials"] == printed["steps_per_s_trials"] and fig["n"] == 2 and fig["median"] > 0
    assert anchor["trials"] == printed["pendulum_steps_per_s_trials"]
    assert ratio["trials"] == pytest.approx([f / a for f, a in zip(fig["trials"], anchor["trials"], strict=True)])
    assert "max_rel_error" not in rec["figures"]  # --skip-accuracy
    assert rec["details"] == printed


def test_a_benchmark_refuses_an_out_it_cannot_append_to_before_it_runs(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("not json", encoding="utf-8")
    done = subprocess.run([sys.executable, str(BENCH / "bench_model.py"), "--out", str(bad)], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 2 and "bad.json" in done.stderr.strip().splitlines()[-1]
    assert bad.read_text(encoding="utf-8") == "not json"


def test_the_readme_speed_table_is_the_one_rendered_from_the_committed_results():
    assert speed_table.main(["--check"]) == 0, "run python benchmarks/speed_table.py (make bench) and commit"
