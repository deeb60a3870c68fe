"""The speed table, rendered from the results files of the benchmarks.

    python benchmarks/speed_table.py [--results benchmarks/results] [--readme README.md] [--check]

reads ``benchmarks/results/<benchmark>.json`` (``benchmarks/_results.py`` describes them) and
writes

* the README's speed table, between the lines ``<!-- speed-table:start -->`` and
  ``<!-- speed-table:end -->`` (what is between them is replaced; nothing else is touched): the
  headline figures (:data:`README_ROWS`), each with its ratio to the anchor measured beside it, and
  one line naming the host, the date and the command;
* ``benchmarks/results/README.md``: the same table, then every figure, anchor and ratio of every
  benchmark with its runs, host, software versions, commit, date, load and command.

Which runs count: per benchmark, the records of its newest session (one ``make bench``, whose runs
``benchmarks/run_all.py`` starts under one session id; a script run by hand with ``--out`` is a
session of its own). A figure is the median over those runs of each run's median over its
repeats, and the range is that of the runs' medians (a ratio likewise: each run's median of its
per-repeat ratios). ``--check`` writes nothing and exits with status 1 if either file differs
from what it would write.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from pathlib import Path

import _results
import run_all

START = "<!-- speed-table:start -->"
END = "<!-- speed-table:end -->"
#: the README's rows: (benchmark, figure, its ratio to the anchor or None)
README_ROWS = (
    ("bench_model", "steps_per_s", "ratio_to_pendulum"),
    ("bench_model", "max_rel_error", None),
    ("bench_env", "env_steps_per_s", "env_ratio_to_pendulum"),
    ("bench_env", "vec_env_steps_per_s", "vec_ratio_to_cartpole"),
    ("bench_train", "env_steps_per_s", "ratio_to_anchor"),
    ("bench_train", "env_share", None),
    ("bench_train_slewsafe", "env_steps_per_s", "ratio_to_anchor"),
    ("bench_train_slewsafe", "env_share", None),
    ("bench_train_ppo_tested", "env_steps_per_s", "ratio_to_anchor"),
    ("bench_train_ppo_tested", "env_share", None),
    ("bench_render", "rgb_array_s_per_frame", "rgb_array_ratio_to_anchor"),
    ("bench_chart", "chart_tipping_only_s", "chart_tipping_only_ratio_to_pendulum"),
)
BENCHMARKS = ("bench_model", "bench_env", "bench_train", "bench_render", "bench_chart", "bench_train_slewsafe",
              "bench_train_ppo_tested")
KINDS = ("figures", "anchors", "ratios")


def command_of(bench: str) -> str:
    """The command that measures ``bench``: its script with ``--out``, and for a benchmark that is a
    config of another script (``run_all.SCRIPTS``) that script with the benchmark's arguments."""
    script = run_all.SCRIPTS.get(bench)
    args = run_all.PLAN[bench][1] if script else []
    return _results.command_line(script or bench, [*args, "--out"])


class RenderError(ValueError):
    """Input the table cannot be rendered from (a README without the markers, a bad results file)."""


# ------------------------------------------------------------------------------------------------
# which runs count, and their medians
# ------------------------------------------------------------------------------------------------
def newest_session(records: list[dict]) -> list[dict]:
    """The records of the session of the newest record, oldest first."""
    if not records:
        return []
    session = max(records, key=lambda r: r["date"])["session"]
    return sorted((r for r in records if r["session"] == session), key=lambda r: r["date"])


def aggregate(records: list[dict]) -> dict:
    """Per kind and key: the entry of the newest run with ``median`` the median of the runs'
    medians, ``min``/``max`` their range, ``runs`` the runs' medians."""
    out = {kind: {} for kind in KINDS}
    for kind in KINDS:
        keys = []
        for r in records:
            keys += [k for k in r[kind] if k not in keys]
        for key in keys:
            entries = [r[kind][key] for r in records if key in r[kind]]
            medians = [e["median"] for e in entries]
            out[kind][key] = {**entries[-1], "median": statistics.median(medians), "min": min(medians),
                              "max": max(medians), "runs": medians}
    return out


def load(results_dir: Path) -> dict[str, list[dict]]:
    """The newest session's records of every benchmark with a results file (``ResultsError`` for
    a file that is not one)."""
    sessions = {}
    for path in sorted(Path(results_dir).glob("*.json")):
        records = _results.read(path)
        if records:
            sessions[records[0]["benchmark"]] = newest_session(records)
    return sessions


# ------------------------------------------------------------------------------------------------
# formatting
# ------------------------------------------------------------------------------------------------
def significant(v: float, digits: int = 3) -> str:
    """``v`` to ``digits`` significant digits, thousands separated, no exponent."""
    if v == 0 or not math.isfinite(v):
        return str(v)
    v = float(f"{v:.{digits - 1}e}")  # rounded first: 0.0996 to two digits is 0.10, not 0.100
    places = digits - 1 - math.floor(math.log10(abs(v)))
    if places <= 0:
        return f"{round(v, places):,.0f}"
    return f"{v:,.{places}f}"


def value(v: float, unit: str) -> str:
    if unit == "rel":
        return f"{v:.1e}"
    if unit == "share":
        return f"{100 * v:.{0 if v >= 0.1 else 1}f} %"
    if unit == "1/s" and abs(v) >= 1e6:
        return f"{significant(v / 1e6)} M"
    if unit == "x":  # a ratio of two noisy figures: two digits
        return significant(v, 2)
    return significant(v) + (" s" if unit == "s" else "")


def with_range(entry: dict) -> str:
    """The median and, in brackets, the range of the runs' medians (a unit written once per number
    and range: ``0.034 s (0.021-0.044 s)``)."""
    text = value(entry["median"], entry["unit"])
    if len(entry["runs"]) > 1 and entry["min"] != entry["max"]:
        lo, hi = value(entry["min"], entry["unit"]), value(entry["max"], entry["unit"])
        suffix = {"s": " s", "share": " %"}.get(entry["unit"], "")
        if suffix and lo.endswith(suffix):
            lo = lo.removesuffix(suffix)
        text = f"{text} ({lo}-{hi})"
    return text


def host_line(r: dict) -> str:
    h = r["host"]
    simd = f"{h['simd'].upper()}, {h['simd_doubles']} doubles per vector" if h.get("simd") else "no SIMD found"
    return f"{h['cpu']}, {h['cores']} cores, {simd}"


def _dates(records: list[dict]) -> str:
    days = sorted({r["date"][:10] for r in records})
    return days[0] if len(days) == 1 else f"{days[0]} to {days[-1]}"


def _loads(records: list[dict]) -> list[float]:
    return [v[0] for r in records for v in (r["load_average"]["start"], r["load_average"]["end"]) if v]


def _load1(r: dict, when: str) -> str:
    v = r["load_average"][when]
    return f"{v[0]:.2f}" if v else "-"


def _commits(records: list[dict]) -> str:
    seen = []
    for r in records:
        g = r["git"]
        c = "unknown commit" if not g.get("commit") else g["commit"][:10] + (" with local changes" if g.get("dirty")
                                                                           else "")
        if c not in seen:
            seen.append(c)
    return ", ".join(seen)


# ------------------------------------------------------------------------------------------------
# the table and the page
# ------------------------------------------------------------------------------------------------
def _row(cells) -> str:
    return "|" + "|".join(f" {c} " if c else " " for c in cells) + "|"


def table(sessions: dict[str, list[dict]]) -> str:
    agg = {name: aggregate(records) for name, records in sessions.items()}
    lines = ["| quantity | median (range of the runs) | ratio to the anchor (range) | anchor, same process: median |",
             "|---|---|---|---|"]
    for bench, key, ratio_key in README_ROWS:
        a = agg.get(bench)
        fig = a["figures"].get(key) if a else None
        if fig is None:
            missing = f"not measured (`{command_of(bench)}`)"
            name = bench if bench in run_all.SCRIPTS else f"{bench}.py"
            lines.append(_row([f"`{name}` `{key}`", missing, "", ""]))
            continue
        ratio = a["ratios"].get(ratio_key) if ratio_key else None
        if ratio is not None:
            anchor = a["anchors"][ratio["anchor"]]
            cells = [with_range(ratio), f"{anchor['label']}: {value(anchor['median'], anchor['unit'])}"]
        else:
            cells = ["", ""]
        lines.append(_row([fig["label"], with_range(fig), *cells]))
    return "\n".join(lines)


def summary_line(sessions: dict[str, list[dict]], page_link: str | None = "benchmarks/results/README.md",
                 dates: bool = True) -> str:
    """The line below the table: runs, host, dates (``dates``: the README leaves them to the results
    page, docs being reference), load, commit, command."""
    if not sessions:
        return "No results yet: `make bench` measures them."
    records = [r for rs in sessions.values() for r in rs]
    hosts = []
    for name in BENCHMARKS:
        if name in sessions:
            h = host_line(sessions[name][-1])
            if h not in hosts:
                hosts.append(h)
    runs = sorted({len(rs) for rs in sessions.values()})
    runs_text = f"{runs[0]}" if len(runs) == 1 else f"{runs[0]}-{runs[-1]}"
    loads = _loads(records)
    load_text = f", load average {min(loads):.1f}-{max(loads):.1f}" if loads else ""
    where = f", every figure with its host and command in [`{page_link}`]({page_link})" if page_link else ""
    what = "One run" if runs_text == "1" else f"Medians of {runs_text} runs"
    when = f", {_dates(records)} (UTC)" if dates else ""
    return (f"{what} of each benchmark on {'; '.join(hosts)}{when}{load_text}, "
            f"commit {_commits(records)}; written by `make bench`{where}.")


def readme_block(sessions: dict[str, list[dict]]) -> str:
    """The README's table and the line below it, of the benchmarks its rows quote (others, measured by
    hand such as ``bench_train.py --warm-start``, are on the results page only)."""
    quoted = {bench for bench, _, _ in README_ROWS}
    return f"{table(sessions)}\n\n{summary_line({k: v for k, v in sessions.items() if k in quoted}, dates=False)}"


def _entry_rows(entries: dict) -> list[str]:
    rows = []
    for key, e in entries.items():
        runs = ", ".join(value(v, e["unit"]) for v in e["runs"])
        extra = f" ({e['figure']} / {e['anchor']})" if "anchor" in e and "figure" in e else ""
        rows.append(f"| `{key}`{extra} | {e['label']} | {value(e['median'], e['unit'])} | {runs} | {e['n']} |")
    return rows


def page(sessions: dict[str, list[dict]]) -> str:
    out = ["# Benchmark results", "",
           "Generated by `benchmarks/speed_table.py` (`make bench`) from the JSON files in this folder, one "
           "per benchmark (format: `benchmarks/_results.py`); do not edit by hand. Each benchmark's figures are "
           "of its newest session: the median over the runs of each run's median over its repeats; a ratio is "
           "each run's median of the per-repeat ratios of a figure to the anchor timed beside it in the same "
           "process. How to read them: [`benchmarks/README.md`](../README.md).", "",
           table(sessions), "", summary_line(sessions, page_link=None)]
    for name in (*BENCHMARKS, *sorted(set(sessions) - set(BENCHMARKS))):  # then those measured by hand
        records = sessions.get(name)
        out += ["", f"## {name}", ""]
        if not records:
            out.append(f"No records: `{command_of(name)}`.")
            continue
        last = records[-1]
        h, s = last["host"], last["software"]
        commands = []
        for r in records:
            if r["command"] not in commands:
                commands.append(r["command"])
        loads = ", ".join(f"{_load1(r, 'start')} / {_load1(r, 'end')}" for r in records)
        versions = ", ".join(f"{k} {v}" for k, v in s.items() if v)
        seconds = statistics.median(r["seconds"] for r in records)
        out += [f"- runs: {len(records)}, session `{last['session']}`, "
                f"{records[0]['date']} to {last['date']}, {seconds:.0f} s each (median)",
                "- commands: " + "; ".join(f"`{c}`" for c in commands),
                f"- host: {host_line(last)}; LLVM CPU `{h.get('llvm_cpu')}`, {h.get('logical_cpus')} logical CPUs, "
                f"{h.get('machine')}, {h.get('os')}",
                f"- software: {versions}",
                f"- commit: {_commits(records)}",
                f"- load average (1 min) at each run's start / end: {loads}", ""]
        agg = aggregate(records)
        for kind, title in (("figures", "figure"), ("anchors", "anchor"), ("ratios", "ratio")):
            if not agg[kind]:
                continue
            out += [f"| {title} | quantity | median | each run's median | repeats per run |", "|---|---|---|---|---|",
                    *_entry_rows(agg[kind]), ""]
        if out[-1] == "":
            out.pop()
    return "\n".join(out) + "\n"


def replace_block(text: str, block: str, where: str) -> str:
    """``text`` with what lies between the marker lines replaced by ``block``."""
    lines = text.splitlines(keepends=True)
    starts = [i for i, line in enumerate(lines) if line.strip() == START]
    ends = [i for i, line in enumerate(lines) if line.strip() == END]
    if len(starts) != 1 or len(ends) != 1 or ends[0] < starts[0]:
        raise RenderError(f"{where}: needs one line {START} and, after it, one line {END} around the speed table "
                          f"(found {len(starts)} and {len(ends)})")
    return "".join(lines[: starts[0] + 1]) + block + "\n" + "".join(lines[ends[0]:])


def render(results_dir: Path, readme: Path, page_path: Path, check: bool = False) -> list[Path]:
    """Write (or with ``check`` compare) the README block and the results page; the files that
    differ(ed)."""
    try:
        sessions = load(results_dir)
    except _results.ResultsError as e:
        raise RenderError(str(e)) from None
    try:
        old_readme = readme.read_text(encoding="utf-8")
    except OSError as e:
        raise RenderError(f"{readme}: cannot read it ({e.strerror})") from None
    wanted = {readme: replace_block(old_readme, readme_block(sessions), str(readme)), page_path: page(sessions)}
    changed = []
    for path, text in wanted.items():
        old = path.read_text(encoding="utf-8") if path.exists() else None
        if old != text:
            changed.append(path)
            if not check:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(text, encoding="utf-8")
    return changed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=_results.RESULTS_DIR, help="the results folder")
    ap.add_argument("--readme", type=Path, default=_results.ROOT / "README.md", help="the README to write into")
    ap.add_argument("--page", type=Path, default=None, help="the full page (default RESULTS/README.md)")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file is not up to date")
    args = ap.parse_args(argv)
    page_path = args.page or args.results / "README.md"
    try:
        changed = render(args.results, args.readme, page_path, check=args.check)
    except RenderError as e:
        print(f"speed_table.py: {e}", file=sys.stderr)
        return 2
    if args.check and changed:
        print(f"speed_table.py: not up to date: {', '.join(map(str, changed))} (run python benchmarks/speed_table.py)",
              file=sys.stderr)
        return 1
    for path in changed:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
