"""Build time of the rated load chart (:class:`crane_env.physics.rating.RatedChart`, 17 x 7 boom poses x
4 sectors) for the default crane: the full chart (first-lift and tipping loads) and the tipping loads
only (``first_lift=False``, what :func:`~crane_env.physics.rating.rated_chart` and the environments
build). The numba kernels are compiled (or loaded from the cache) before timing.

``python benchmarks/bench_chart.py --json`` prints ``{"chart_full_s": ..., "chart_tipping_only_s": ...,
"repeats": ..., "runs": {...}}``: medians [s] of ``--repeats`` builds, the two kinds alternating.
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

from crane_env.physics import CraneParams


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


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print only the JSON line")
    ap.add_argument("--repeats", type=int, default=5, help="builds of each kind (default 5)")
    ap.add_argument("--module", default=None, help="a rating.py to time instead of crane_env.physics.rating")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: must be >= 1")
    rating = _load(args.module)
    params = CraneParams()
    rating.RatedChart(params, n_theta2=2, n_eta1=2)  # compile / load the kernels
    try:
        rating.RatedChart(params, n_theta2=2, n_eta1=2, first_lift=False)
        kinds = {"chart_full_s": lambda: rating.RatedChart(params),
                 "chart_tipping_only_s": lambda: rating.RatedChart(params, first_lift=False)}
    except TypeError:  # an implementation without first_lift=False
        kinds = {"chart_full_s": lambda: rating.RatedChart(params)}
    runs = {k: [] for k in kinds}
    for _ in range(args.repeats):
        for k, build in kinds.items():
            runs[k].append(round(_time(build), 4))
    result = {k: statistics.median(v) for k, v in runs.items()}
    result.update(repeats=args.repeats, runs=runs)
    if not args.json:
        for k, v in runs.items():
            print(f"{k}: median {statistics.median(v):.3f} s (range {min(v):.3f}-{max(v):.3f}, {len(v)} builds)")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
