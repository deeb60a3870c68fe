"""tools/slew_safe_tables.py: a learner's seeds become one row (mean and range), the filtered report
its own rows, the training totals a row per run; a folder without an evaluation is refused."""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from tools import slew_safe_tables as T  # noqa: E402


def _metrics(clean, time, ratio=None, interventions=None):
    return {"clean_success_rate": clean, "success_rate": 1.0, "tip_over_rate": 0.0, "lift_rate": 1.0 - clean,
            "completion_time_mean": time, "oracle_free_ratio_mean": ratio, "mean_cost": 0.0,
            "filter_interventions_mean": interventions}


def test_the_tables_of_a_benchmark_folder(tmp_path):
    (tmp_path / "eval").mkdir()
    plain = {"sac_s0": _metrics(0.99, 19.0, 1.2), "sac_s1": _metrics(0.97, 21.0, 1.3), "lmi": _metrics(0.4, 18.0, 1.1)}
    # the free-form oracle's times of three seeds (the third infeasible): the filtered report's ratios
    free = [{"seed": 1000, "feasible": True, "time": 10.0}, {"seed": 1001, "feasible": True, "time": 20.0},
            {"seed": 1002, "feasible": False, "time": None}]
    (tmp_path / "eval" / "evaluation.json").write_text(json.dumps({"metrics": plain, "host": {"cpu": "x", "cores": 2},
                                                                   "written": "now", "command": "c",
                                                                   "oracle_free_episodes": free}))
    (tmp_path / "eval_filter").mkdir()
    episodes = [{"seed": 1000, "success": True, "completion_time": 12.0},  # 1.2
                {"seed": 1001, "success": True, "completion_time": 30.0},  # 1.5
                {"seed": 1002, "success": True, "completion_time": 40.0},  # no oracle: left out
                {"seed": 1003, "success": False, "completion_time": None}]
    (tmp_path / "eval_filter" / "evaluation.json").write_text(json.dumps({
        "metrics": {"lmi": _metrics(0.96, 25.0, None, 80.0)}, "episodes_by_policy": {"lmi": episodes}}))
    run = tmp_path / "sac_s0"
    run.mkdir()
    (run / "safety_totals.json").write_text(json.dumps({"episodes": 10, "tip_overs": 2, "lifted_periods": 7}))
    (run / "train_summary.json").write_text(json.dumps({"timesteps": 10, "train_seconds_total": 5.0}))
    assert T.main([str(tmp_path)]) == 0
    md = (tmp_path / "tables.md").read_text()
    assert ("| learned manoeuvre choice (SAC, manoeuvre level), 2 seeds | 98 % (97 %-99 %) | 100 % (100 %-100 %) | "
            "0 % (0 %-0 %) | 2 % (1 %-3 %) | 20.0 (19.0-21.0) | 1.250 (1.200-1.300) |") in md
    assert "| `lmi` + deployable filter | 96 % | 100 % | 0 % | 4 % | 25.0 | 1.350 | 0.00 | 80.00 |" in md
    assert "| learned manoeuvre choice (SAC, manoeuvre level), sac_s0 | 10 | 5 | 10 | 2 | 7 |" in md
    assert (tmp_path / "speed_safety.png").stat().st_size > 0 and (tmp_path / "tables.json").is_file()
    assert "`make slew-safe` (`tools/slew_safe_tables.py`)" in md
    # another filter's folder: its rows and the command that wrote them say so
    assert T.main([str(tmp_path), "--filter-label", "soft filter", "--made-by", "make slew-safe-soft"]) == 0
    md = (tmp_path / "tables.md").read_text()
    assert "| `lmi` + soft filter | 96 % |" in md and "`make slew-safe-soft`" in md


def test_a_folder_without_an_evaluation_is_refused(tmp_path, capsys):
    assert T.main([str(tmp_path)]) == 2
    assert "no evaluation report" in capsys.readouterr().err
    assert T.main([str(tmp_path / "missing")]) == 2


def _shifted(folder: Path, clean: dict[str, list[float]], hold_lift: float | None = None) -> None:
    """``folder/shifted_filter/ood.json`` with a learner's seeds' clean success per condition, and
    ``folder/shifted/ood.json`` with the hold reference's lift rate on the last condition."""
    rows = [{"label": c, "policy": f"ppo_robust_s{i}", "metrics": _metrics(v, 20.0)}
            for c, vs in clean.items() for i, v in enumerate(vs)]
    rows.append({"label": "x", "policy": "lmi", "metrics": _metrics(1.0, 20.0)})  # not a learner: not drawn
    (folder / "shifted_filter").mkdir(parents=True)
    (folder / "shifted_filter" / "ood.json").write_text(json.dumps({"rows": rows}))
    if hold_lift is not None:
        (folder / "shifted").mkdir()
        hold = {**_metrics(0.0, None), "lift_rate": hold_lift}
        (folder / "shifted" / "ood.json").write_text(json.dumps({"rows": [{"label": "b", "policy": "hold",
                                                                           "metrics": hold}]}))


def test_the_shifted_rows_of_two_filters_are_drawn_side_by_side_with_the_hold_reference(tmp_path):
    mine, other = tmp_path / "robust", tmp_path / "soft"
    _shifted(mine, {"a": [0.99, 1.0], "b": [0.7, 0.6]}, hold_lift=0.2)
    _shifted(other, {"a": [0.98], "b": [0.5]})
    assert T._learned_by_condition(T._load(mine / "shifted_filter" / "ood.json")) == {"a": [0.99, 1.0],
                                                                                       "b": [0.7, 0.6]}
    out = T.shifted_figure(mine, "noise-aware filter", [(other, "soft filter")])
    assert out == mine / "shifted_compare.png" and out.stat().st_size > 0
    assert T.shifted_figure(tmp_path, "x", []) is None  # no filtered table: nothing to draw
    import pytest

    with pytest.raises(SystemExit, match="compare"):
        T.shifted_figure(mine, "x", [(tmp_path / "missing", "y")])
    with pytest.raises(SystemExit):  # DIR=LABEL, with DIR a folder
        T.main([str(mine), "--compare", str(other)])


def test_the_free_form_oracle_of_another_report_of_the_same_seeds(tmp_path, capsys):
    """--free-oracle REPORT: the ratios of a plain report evaluated without the oracle come from
    another report's free-form oracle of the same seeds, with its row; a report that lacks one of the
    seeds, or has no oracle, is refused."""
    episodes = [{"seed": 1000, "success": True, "completion_time": 15.0},  # 1.5
                {"seed": 1001, "success": True, "completion_time": 22.0}]  # 1.1
    (tmp_path / "eval").mkdir()
    (tmp_path / "eval" / "evaluation.json").write_text(json.dumps({
        "metrics": {"lmi": _metrics(1.0, 18.5)}, "episodes_by_policy": {"lmi": episodes},
        "host": {"cpu": "x", "cores": 2}, "written": "now", "command": "mine"}))
    other = tmp_path / "other.json"
    free = [{"seed": 1000, "feasible": True, "time": 10.0}, {"seed": 1001, "feasible": True, "time": 20.0}]
    other.write_text(json.dumps({"metrics": {"oracle-free": _metrics(1.0, 15.0, 1.0)}, "command": "theirs",
                                 "oracle_free_episodes": free}))
    assert T.main([str(tmp_path)]) == 0  # without it: no ratio
    assert "| `lmi` | 100 % | 100 % | 0 % | 0 % | 18.5 | - |" in (tmp_path / "tables.md").read_text()
    assert T.main([str(tmp_path), "--free-oracle", str(other)]) == 0
    md = (tmp_path / "tables.md").read_text()
    assert "| `lmi` | 100 % | 100 % | 0 % | 0 % | 18.5 | 1.300 |" in md
    assert "| `oracle-free` | 100 % | 100 % | 0 % | 0 % | 15.0 | 1.000 |" in md
    assert "`theirs`" in md and json.loads((tmp_path / "tables.json").read_text())["oracle_free_from"] == "theirs"
    other.write_text(json.dumps({"metrics": {}, "oracle_free_episodes": free[:1]}))
    assert T.main([str(tmp_path), "--free-oracle", str(other)]) == 2
    assert "no episode of seed(s) [1001]" in capsys.readouterr().err
    other.write_text(json.dumps({"metrics": {}}))
    assert T.main([str(tmp_path), "--free-oracle", str(other)]) == 2
    assert "no evaluation report with the free-form oracle" in capsys.readouterr().err
