"""Build time of the rated load chart (:class:`crane_env.physics.rating.RatedChart`, 17 x 7 boom poses x
4 sectors) for the default crane: the full chart (first-lift and tipping loads) and the tipping loads
only (``first_lift=False``, what :func:`~crane_env.physics.rating.rated_chart` and the environments
build). The numba kernels are compiled (or loaded from the cache) before timing.

The anchor, timed after each pair of builds in the same process: :data:`ANCHOR_STEPS` calls of
Gymnasium's ``Pendulum-v1`` ``env.unwrapped.step`` (``anchor_s``, the ``bench_model.py`` anchor);
``*_ratio_to_pendulum`` is the median of the per-round ratios build time / anchor time (the build
in units of that many Pendulum steps: it depends less on the machine and its load than the seconds).

``python benchmarks/bench_chart.py --json`` prints ``{"chart_full_s": ..., "chart_tipping_only_s": ...,
"anchor_s": ..., "repeats": ..., "runs": {...}}``: medians [s] of ``--repeats`` builds, the two kinds
alternating (``runs``: every build). ``--out [PATH]`` appends the run's record, these figures with
the host and date, to ``benchmarks/results/bench_chart.json`` or PATH (``benchmarks/_results.py``).
``--module PATH`` times another implementation of the same module (a file with a ``RatedChart``, e.g. an
older ``rating.py`` with absolute imports) for a before/after comparison in one process.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import sys
import time

import _results

from crane_env.physics import CraneParams

ANCHOR_STEPS = 10_000
LABELS = {"chart_full_s": "rated load chart, first lift and tipping (`RatedChart(params)`), build time",
          "chart_tipping_only_s": "rated load chart, tipping only (`rated_chart(params)`, what the environments "
                                  "build), build time"}


def _load(path: str | None):
    if path is None:
        from crane_env.physics import rating

        return rating
    spec = importlib.util.spec_from_file_location("rating_under_test", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _time(build) -> float:
    t0 = time.perf_counter()
    build()
    return time.perf_counter() - t0


def to_record(result: dict) -> tuple[dict, dict, dict]:
    """(figures, anchors, ratios) of a run's output, as ``_results`` records them."""
    runs = result["runs"]
    figures = {k: _results.summary(runs[k], LABELS[k], "s") for k in LABELS if k in runs}
    anchors = {"anchor_s": _results.summary(runs["anchor_s"], f"{ANCHOR_STEPS:,} `Pendulum-v1` "
                                            "`env.unwrapped.step` calls, time", "s")}
    ratios = {k.removesuffix("_s") + "_ratio_to_pendulum": _results.ratio(
        runs[k], runs["anchor_s"], k, "anchor_s", f"build time over {ANCHOR_STEPS:,} `Pendulum-v1` steps' time")
        for k in figures}
    return figures, anchors, ratios


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print only the JSON line")
    ap.add_argument("--repeats", type=int, default=5, help="builds of each kind (default 5)")
    ap.add_argument("--module", default=None, help="a rating.py to time instead of crane_env.physics.rating")
    _results.add_out_argument(ap, "bench_chart")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: must be >= 1")
    _results.check_out(ap, args.out)
    run = _results.Run("bench_chart", sys.argv[1:] if argv is None else argv)
    rating = _load(args.module)
    params = CraneParams()
    rating.RatedChart(params, n_theta2=2, n_eta1=2)  # compile / load the kernels
    try:
        rating.RatedChart(params, n_theta2=2, n_eta1=2, first_lift=False)
        kinds = {"chart_full_s": lambda: rating.RatedChart(params),
                 "chart_tipping_only_s": lambda: rating.RatedChart(params, first_lift=False)}
    except TypeError:  # an implementation without first_lift=False
        kinds = {"chart_full_s": lambda: rating.RatedChart(params)}
    anchor = _results.pendulum_anchor(ANCHOR_STEPS)
    runs = {k: [] for k in (*kinds, "anchor_s")}
    for _ in range(args.repeats):
        for k, build in kinds.items():
            runs[k].append(round(_time(build), 4))
        runs["anchor_s"].append(round(anchor(), 4))
    result = {k: statistics.median(v) for k, v in runs.items()}
    for k in kinds:
        result[k.removesuffix("_s") + "_ratio_to_pendulum"] = round(
            statistics.median(b / a for b, a in zip(runs[k], runs["anchor_s"], strict=True)), 3)
    result.update(repeats=args.repeats, anchor_steps=ANCHOR_STEPS, module=args.module, runs=runs)
    if args.out is not None:
        _results.append(args.out, run.record(*to_record(result), details=result))
    if not args.json:
        for k, v in runs.items():
            print(f"{k}: median {statistics.median(v):.3f} s (range {min(v):.3f}-{max(v):.3f}, {len(v)} builds)")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
