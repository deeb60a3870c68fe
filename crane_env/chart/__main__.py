"""``python -m crane_env.chart --out DIR``: the crane's rated load chart from the model (static:
first-lift, tipping and 85 % rated loads per slew sector over boom angle x boom length) and the dynamic
rating of a full-rate slew through each sector against the bearing rigidity c_L, as CSV, PNG charts
and DIR/summary.md. Definitions: docs/rating.md.

    python -m crane_env.chart --out results/chart
    python -m crane_env.chart --out DIR --bearing-rigidity 0.5e7,5e7 --boom-angle 40 --boom-length 12
    python -m crane_env.chart --out DIR --param counterweight_mass=3000 --no-dynamic
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Iterable
from pathlib import Path

from .._io import ArgumentParser, UserError, check_report_folder, command_line, run_main
from ..physics.params import CraneParams
from ..physics.rating import SECTORS

PROG = "python -m crane_env.chart"
#: limits of the grids (the command is meant to stay a few minutes)
MAX_C_L = 8
MAX_POSES = 6
GRID_RANGE = (2, 41)


def _floats(flag: str, text: str, unit: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{flag} {text!r}: give comma-separated numbers [{unit}], e.g. 0.5e7,1e7") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise UserError(f"{flag} {text!r}: give comma-separated finite numbers [{unit}]")
    twice = sorted({v for v in values if values.count(v) > 1})
    if twice:
        raise UserError(f"{flag} {text!r}: {', '.join(f'{v:g}' for v in twice)} given twice; give each value once")
    return values


def _params(items: list[str]) -> CraneParams:
    changes = {}
    names = {f for f in CraneParams.__dataclass_fields__}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in names:
            raise UserError(f"--param {item!r}: give NAME=VALUE with NAME a CraneParams field, e.g. "
                            f"counterweight_mass=3000 (fields: docs/model.md)")
        if name in changes:
            raise UserError(f"--param {name} is given twice ({name}={changes[name]:g} and {item!r}); give each "
                            "field once")
        try:
            changes[name] = int(value) if name.startswith("tyres_") else float(value)
        except ValueError:
            raise UserError(f"--param {item!r}: {value!r} is not a number") from None
    try:
        return CraneParams(**changes)
    except ValueError as e:
        raise UserError(f"--param: {e}") from None


def check_report_dir(out: Path) -> None:
    """Refuse a DIR that is a file or holds anything but a previous report of this command."""
    from .report import REPORT_FILES, REPORT_MARKER, SUMMARY

    check_report_folder(out, REPORT_FILES, SUMMARY, REPORT_MARKER, what="chart report")


def _parser() -> ArgumentParser:
    ap = ArgumentParser(
        prog=PROG, formatter_class=argparse.RawDescriptionHelpFormatter,
        description="The crane's rated load chart from the model: static first-lift, tipping and rated "
        "(85 %% of tipping, ASME B30.5 / SAE J765) loads per slew sector (rear, side, front, 360) over boom "
        "angle x boom length, and the dynamic rating (the largest load a rest-to-rest slew at the actuator "
        "limits through the sector carries with no support lifted) against the bearing rigidity c_L. Writes "
        "static_chart.csv, dynamic_rating.csv, rated_chart.png, dynamic_rating.png and summary.md into DIR, and "
        "the chart in the manufacturer's form: rated_chart.md and rated_chart.csv (rated load in t per radius and "
        "boom length, per sector, capped by the rated capacity). "
        "Definitions: docs/rating.md.",
        epilog="Lists are comma-separated. The dynamic poses are every boom angle with every boom length.")
    ap.add_argument("--out", type=Path, metavar="DIR", required=True,
                    help="output folder (new, empty, or a previous report of this command)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="crane data: a CraneParams field (repeatable), e.g. counterweight_mass=3000")
    ap.add_argument("--grid", default="17x7", metavar="N_ANGLExN_LENGTH",
                    help=f"static chart grid: boom angles x boom lengths over the crane's ranges (default "
                    f"17x7; each {GRID_RANGE[0]}-{GRID_RANGE[1]})")
    ap.add_argument("--bearing-rigidity", default="0.5e7,1e7,2e7,5e7", metavar="LIST",
                    help=f"c_L values of the dynamic rating [N m/rad] (default the paper's range "
                    f"0.5e7,1e7,2e7,5e7; at most {MAX_C_L})")
    ap.add_argument("--ground-stiffness", type=float, default=None, metavar="N_PER_M",
                    help="c_T of the dynamic rating [N/m] (default the crane's)")
    ap.add_argument("--boom-angle", default="40", metavar="LIST", help="boom angles of the dynamic rating [deg] "
                    "(default 40)")
    ap.add_argument("--boom-length", default="12", metavar="LIST", help="boom lengths of the dynamic rating [m] "
                    f"(default 12; at most {MAX_POSES} poses in all)")
    ap.add_argument("--sectors", default=",".join(SECTORS), metavar="LIST",
                    help=f"sectors of the dynamic rating (default {','.join(SECTORS)})")
    ap.add_argument("--rope-length", type=float, default=3.0, metavar="M", help="rope length [m] (default 3)")
    ap.add_argument("--tolerance", type=float, default=25.0, metavar="KG",
                    help="width of the dynamic rating's final bracket [kg] (default 25)")
    ap.add_argument("--no-dynamic", action="store_true", help="the static chart only (seconds)")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    return ap


def _grid(text: str) -> tuple[int, int]:
    a, sep, b = text.lower().partition("x")
    try:
        n = (int(a), int(b)) if sep else None
    except ValueError:
        n = None
    if n is None or not all(GRID_RANGE[0] <= v <= GRID_RANGE[1] for v in n):
        raise UserError(f"--grid {text!r}: give N_ANGLExN_LENGTH with each between {GRID_RANGE[0]} and "
                        f"{GRID_RANGE[1]}, e.g. 17x7")
    return n


def main(argv: Iterable[str] | None = None) -> int:
    args = _parser().parse_args(None if argv is None else list(argv))
    return run_main(PROG, lambda: _run(args, argv))


def _run(args, argv) -> None:
    from tqdm import tqdm

    from ..physics.rating import RatedChart, RatingError
    from .dynamic import check_inputs, dynamic_rating
    from .report import DYNAMIC_CSV, DYNAMIC_PNG, write_report

    params = _params(args.param)
    n_angle, n_length = _grid(args.grid)
    check_report_dir(args.out)
    inputs = None
    if not args.no_dynamic:
        c_L = _floats("--bearing-rigidity", args.bearing_rigidity, "N m/rad")
        angles = _floats("--boom-angle", args.boom_angle, "deg")
        lengths = _floats("--boom-length", args.boom_length, "m")
        sectors = [s.strip() for s in args.sectors.split(",") if s.strip()]
        if len(c_L) > MAX_C_L:
            raise UserError(f"--bearing-rigidity: {len(c_L)} values; at most {MAX_C_L}")
        if len(angles) * len(lengths) > MAX_POSES:
            raise UserError(f"--boom-angle x --boom-length: {len(angles) * len(lengths)} poses; at most {MAX_POSES}")
        for a in angles:
            lo, hi = math.degrees(params.boom_angle_min), math.degrees(params.boom_angle_max)
            if not lo <= a <= hi:
                raise UserError(f"--boom-angle {a:g}: outside the crane's range [{lo:g}, {hi:g}] deg")
        for e in lengths:
            if not params.boom_base_length <= e <= params.boom_length_max:
                raise UserError(f"--boom-length {e:g}: outside the crane's range [{params.boom_base_length:g}, "
                                f"{params.boom_length_max:g}] m")
        th2 = [math.radians(a) for a in angles for _ in lengths]
        e1 = [e for _ in angles for e in lengths]
        try:
            inputs = check_inputs(params, c_L, sectors, th2, e1, args.ground_stiffness, args.rope_length,
                                  args.tolerance)
        except ValueError as e:
            raise UserError(f"dynamic rating: {e}") from None
    t0 = time.time()
    with tqdm(total=1, desc="static chart (load searches)", unit="search", file=sys.stderr,
              disable=args.quiet, leave=False) as bar:
        def tick(done, total):
            bar.total = total
            bar.update(done - bar.n)
        try:
            chart = RatedChart(params, n_angle, n_length, progress=tick)
        except RatingError as e:
            raise UserError(f"--param: {e}") from None
    d = None
    if inputs is not None:
        with tqdm(total=1, desc="dynamic rating (batch steps)", unit="step", file=sys.stderr,
                  disable=args.quiet, leave=False) as bar:
            def tick2(done, total):
                bar.total = total
                bar.update(done - bar.n)
            d = dynamic_rating(inputs.params, inputs.bearing_rigidity, inputs.sectors, inputs.theta2, inputs.eta1,
                               inputs.ground_stiffness, inputs.rope_length, inputs.tolerance, progress=tick2)
    command = command_line(PROG, argv)
    files = write_report(args.out, chart, d, command, time.time() - t0)
    if d is None:
        for name in (DYNAMIC_CSV, DYNAMIC_PNG):  # a previous report's dynamic part would be stale
            (args.out / name).unlink(missing_ok=True)
    if not args.quiet:
        print(f"wrote {len(files)} files in {time.time() - t0:.0f} s: {args.out / 'summary.md'}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
