"""The results files of the benchmarks: one JSON record per run, with the host it ran on.

``benchmarks/results/<benchmark>.json`` is a JSON list of records, oldest first; a benchmark run
with ``--out`` appends its record (``--out`` alone: the default file, ``--out PATH``: another).
A file keeps the records of its newest :data:`KEEP_SESSIONS` sessions (older ones are dropped
when a record is appended; git keeps them). A record (:data:`SCHEMA` 1)::

    {"schema": 1, "benchmark": "bench_env", "command": "python benchmarks/bench_env.py --out",
     "session": "YYYYMMDDTHHMMSSZ", "date": "YYYY-MM-DDTHH:MM:SSZ", "seconds": 41.2,
     "load_average": {"start": [1m, 5m, 15m], "end": [1m, 5m, 15m]},
     "host": {"cpu": "AMD EPYC", "cores": 2, "llvm_cpu": "znver3", "simd": "avx2", "simd_doubles": 4,
              "machine": "x86_64", "os": "Linux-..."},
     "software": {"python": "3.11.9", "numpy": ..., "numba": ..., "llvmlite": ..., "torch": ...,
                  "gymnasium": ..., "stable_baselines3": ..., "matplotlib": ..., "scipy": ...},
     "git": {"commit": "<40 hex>", "dirty": false},
     "figures": {KEY: FIGURE, ...}, "anchors": {KEY: FIGURE, ...}, "ratios": {KEY: RATIO, ...},
     "details": {the script's own JSON output}}

with ``FIGURE = {"label": str, "unit": str, "median": float, "min": float, "max": float, "n": int,
"trials": [float, ...]}`` (the median and range over the run's repeats) and ``RATIO`` the same
plus ``"figure"`` and ``"anchor"``, the keys of the figure and of the anchor it divides (the
median of the per-repeat ratios, each repeat's figure over the anchor timed beside it). Units:
``"1/s"`` (a rate), ``"s"``, ``"x"`` (a ratio), ``"share"`` (a fraction of a whole), ``"rel"`` (a
relative error).

A session is one ``make bench`` (``benchmarks/run_all.py`` sets ``BENCH_SESSION`` for the runs it
starts); a script run by hand is a session of its own. ``benchmarks/speed_table.py`` takes, per
benchmark, the records of the newest session.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

SCHEMA = 1
ROOT = Path(__file__).resolve().parents[1]
RESULTS_DIR = ROOT / "benchmarks" / "results"
KEEP_SESSIONS = 3
#: the distributions whose versions a record names (looked up in the installed metadata: nothing
#: is imported for it)
PACKAGES = ("numpy", "numba", "llvmlite", "scipy", "torch", "gymnasium", "stable_baselines3", "matplotlib")
UNITS = ("1/s", "s", "x", "share", "rel")
#: the widest vector registers the instruction set has, in float64 lanes, widest first (the
#: features as LLVM names them; numba compiles for the host's CPU unless NUMBA_CPU_NAME says otherwise)
SIMD = (("avx512f", 8), ("avx2", 4), ("avx", 4), ("sse2", 2), ("neon", 2), ("asimd", 2))


class ResultsError(ValueError):
    """A results file that cannot be read as a list of benchmark records."""


def utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def session_id() -> str:
    """The session of this run: ``BENCH_SESSION`` if set (``run_all.py``), else a new one."""
    return os.environ.get("BENCH_SESSION") or _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S.%fZ")


def summary(trials, label: str, unit: str) -> dict:
    """A figure: ``label``, ``unit`` and the median, range and count of ``trials``."""
    if unit not in UNITS:
        raise ValueError(f"unit {unit!r}: allowed {', '.join(UNITS)}")
    values = [float(v) for v in trials]
    if not values:
        raise ValueError(f"{label}: no trials")
    return {"label": label, "unit": unit, "median": statistics.median(values), "min": min(values),
            "max": max(values), "n": len(values), "trials": values}


def ratio(figure_trials, anchor_trials, figure: str, anchor: str, label: str) -> dict:
    """The per-repeat ratios of a figure to the anchor timed beside it, summarised as a figure."""
    pairs = list(zip(figure_trials, anchor_trials, strict=True))
    return {**summary([f / a for f, a in pairs], label, "x"), "figure": figure, "anchor": anchor}


def pendulum_anchor(steps: int):
    """The benchmarks' anchor: a callable that times ``steps`` calls of Gymnasium's ``Pendulum-v1``
    ``env.unwrapped.step`` (seconds; the same seeded actions each time), warmed up once."""
    import gymnasium as gym
    import numpy as np

    pend = gym.make("Pendulum-v1").unwrapped
    pend.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-2.0, 2.0, size=(steps, 1)).astype(np.float32)

    def run() -> float:
        t0 = time.perf_counter()
        for a in actions:
            pend.step(a)  # Pendulum never ends by itself
        return time.perf_counter() - t0

    run()
    return run


ANCHOR_RATE = "anchor_steps_per_s"


def interleaved_rates(kinds: dict, repeats: int, anchor_steps: int) -> dict:
    """Per key of ``kinds`` (callables returning a rate [1/s]), ``repeats`` trials, each round followed
    by the anchor's rate (:func:`pendulum_anchor` of ``anchor_steps``, key :data:`ANCHOR_RATE`); every
    callable is called once before (compiling, or loading from the cache)."""
    for fn in kinds.values():
        fn()
    anchor = pendulum_anchor(anchor_steps)
    runs = {k: [] for k in (*kinds, ANCHOR_RATE)}
    for _ in range(repeats):
        for k, fn in kinds.items():
            runs[k].append(fn())
        runs[ANCHOR_RATE].append(anchor_steps / anchor())
    return runs


def rates_record(runs: dict, labels: dict) -> tuple[dict, dict, dict]:
    """(figures, anchors, ratios) of :func:`interleaved_rates`' runs: every rate of ``labels`` (key ->
    label), the anchor, and each rate over the anchor (``<key without _per_s>_ratio_to_pendulum``)."""
    figures = {k: summary(runs[k], labels[k], "1/s") for k in labels}
    anchors = {ANCHOR_RATE: summary(runs[ANCHOR_RATE], "`Pendulum-v1` `env.unwrapped.step` calls per second", "1/s")}
    ratios = {k.removesuffix("_per_s") + "_ratio_to_pendulum": ratio(
        runs[k], runs[ANCHOR_RATE], k, ANCHOR_RATE, f"{labels[k]} over Pendulum-v1 steps per second") for k in labels}
    return figures, anchors, ratios


def report_rates(run: Run, out: str | None, as_json: bool, runs: dict, labels: dict, ratio_of: tuple[str, str, str],
                 details: dict) -> None:
    """The end of a benchmark of :func:`interleaved_rates`: the medians of its ``runs`` and, as
    ``ratio_of`` = (name, numerator, denominator), the median of the trials' ratio of two of them;
    the run's record (:func:`rates_record`, with the runs, ``details`` and that ratio in its details)
    appended to ``out`` where given; printed as one JSON line (``as_json``) or one line each."""
    name, numerator, denominator = ratio_of
    result = {k: statistics.median(v) for k, v in runs.items()}
    result[name] = statistics.median(a / b for a, b in zip(runs[numerator], runs[denominator], strict=True))
    if out is not None:
        append(out, run.record(*rates_record(runs, labels), details={"runs": runs, **details, name: result[name]}))
    if as_json:
        print(json.dumps(result))
        return
    for k, v in result.items():
        print(f"{k}: {v:,.3f}" if v < 100 else f"{k}: {v:,.0f}")


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines():
            if line.split(":")[0].strip() in ("model name", "Model", "Hardware"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def simd_of(features) -> tuple[str | None, int]:
    """(the widest vector extension among LLVM's feature names ``features``, its float64 lanes)."""
    have = set(features)
    for name, lanes in SIMD:
        if name in have:
            return name, lanes
    return None, 1


def _llvm_features() -> tuple[str | None, set[str]]:
    try:
        import llvmlite.binding as llvm
        import numba
    except ImportError:
        return None, set()
    name = numba.config.CPU_NAME or llvm.get_host_cpu_name()
    if numba.config.CPU_FEATURES:
        flags = numba.config.CPU_FEATURES.split(",")
    else:
        flags = llvm.get_host_cpu_features().flatten().split(",")
    return name, {f[1:] for f in flags if f.startswith("+")}


def host_info() -> dict:
    """What the figures depend on besides the code: CPU, cores, vector width, OS."""
    llvm_cpu, features = _llvm_features()
    simd, lanes = simd_of(features)
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {"cpu": _cpu_model(), "cores": usable, "logical_cpus": os.cpu_count(), "llvm_cpu": llvm_cpu,
            "simd": simd, "simd_doubles": lanes, "machine": platform.machine(), "os": platform.platform()}


def software_info() -> dict:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_info(root: Path = ROOT) -> dict:
    """The commit of ``root`` and whether its tree differs from it (results files not counted)."""
    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=30)

    try:
        head = git("rev-parse", "HEAD")
        status = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)benchmarks/results")
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    if head.returncode != 0:
        return {"commit": None, "dirty": None}
    return {"commit": head.stdout.strip(), "dirty": bool(status.stdout.strip()) if status.returncode == 0 else None}


def load_average() -> list[float] | None:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def command_line(script: str, argv: list[str]) -> str:
    """The command of ``benchmarks/<script>.py`` as run from the repository's root (paths under it
    written relative to it)."""
    def rel(arg: str) -> str:
        try:
            return Path(arg).relative_to(ROOT).as_posix() if Path(arg).is_absolute() else arg
        except ValueError:
            return arg

    return " ".join(["python", f"benchmarks/{script}.py", *map(rel, argv)])


class Run:
    """One benchmark run: note the start (date, load) at creation, :meth:`record` at the end.
    ``script``: the script that measures ``benchmark``, where the names differ (one script, several
    configs)."""

    def __init__(self, benchmark: str, argv: list[str] | None = None, script: str | None = None):
        self.benchmark = benchmark
        self.script = benchmark if script is None else script
        self.argv = list(sys.argv[1:] if argv is None else argv)
        self.date = utc_now()
        self.session = session_id()
        self.load_start = load_average()
        self._t0 = _dt.datetime.now(_dt.timezone.utc)

    def record(self, figures: dict, anchors: dict, ratios: dict, details: dict) -> dict:
        for kind, entries in (("figures", figures), ("anchors", anchors), ("ratios", ratios)):
            for key, entry in entries.items():
                missing = {"label", "unit", "median", "min", "max", "n", "trials"} - set(entry)
                if missing:
                    raise ValueError(f"{self.benchmark}: {kind}[{key!r}] lacks {', '.join(sorted(missing))}")
        for key, entry in ratios.items():
            if entry.get("figure") not in figures or entry.get("anchor") not in anchors:
                raise ValueError(f"{self.benchmark}: ratio {key!r} must name a figure and an anchor of the record")
        seconds = (_dt.datetime.now(_dt.timezone.utc) - self._t0).total_seconds()
        return {
            "schema": SCHEMA, "benchmark": self.benchmark,
            "command": command_line(self.script, self.argv),
            "session": self.session, "date": self.date, "seconds": round(seconds, 1),
            "load_average": {"start": self.load_start, "end": load_average()},
            "host": host_info(), "software": software_info(), "git": git_info(),
            "figures": figures, "anchors": anchors, "ratios": ratios, "details": details,
        }


def default_path(benchmark: str) -> Path:
    return RESULTS_DIR / f"{benchmark}.json"


def read(path: Path) -> list[dict]:
    """The records of a results file ([] if there is none); a file that is not one is refused."""
    path = Path(path)
    if not path.exists():
        return []
    try:
        records = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ResultsError(f"{path}: not a readable JSON results file ({e})") from None
    if not isinstance(records, list) or not all(isinstance(r, dict) and r.get("schema") == SCHEMA
                                                and "benchmark" in r and "session" in r for r in records):
        raise ResultsError(f"{path}: not a list of benchmark records of schema {SCHEMA}")
    return records


def append(path: Path, record: dict, keep_sessions: int = KEEP_SESSIONS) -> Path:
    """Append ``record`` to the results file ``path`` (created with its folder if need be),
    keeping the records of the newest ``keep_sessions`` sessions; written whole to a temporary
    file and moved over the old one, so that an interrupted write leaves the old file."""
    path = Path(path)
    records = read(path)  # refuses (before anything is written) a file that is not a results file
    others = {r["benchmark"] for r in records} - {record["benchmark"]}
    if others:
        raise ResultsError(f"{path}: holds records of {', '.join(sorted(others))}, not of {record['benchmark']}")
    records.append(record)
    newest = []  # sessions, newest first, by their newest record
    for r in sorted(records, key=lambda r: r["date"], reverse=True):
        if r["session"] not in newest:
            newest.append(r["session"])
    keep = set(newest[:keep_sessions])
    records = [r for r in records if r["session"] in keep]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(records, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def add_out_argument(parser, benchmark: str) -> None:
    """The scripts' ``--out [PATH]``: append the run's record to PATH (default
    ``benchmarks/results/<benchmark>.json``)."""
    parser.add_argument("--out", nargs="?", const=str(default_path(benchmark)), default=None, metavar="PATH",
                        help=f"append this run's record (figures, anchors, host, date) to PATH "
                             f"(default with no PATH: benchmarks/results/{benchmark}.json)")


def check_out(parser, out: str | None) -> None:
    """Refuse an ``--out`` that cannot be appended to before the benchmark runs."""
    if out is None:
        return
    if Path(out).is_dir():
        parser.error(f"--out {out}: a folder; give a file such as {out.rstrip('/')}/name.json")
    try:
        read(Path(out))
    except ResultsError as e:
        parser.error(f"--out {e}")
