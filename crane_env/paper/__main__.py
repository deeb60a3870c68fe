"""``python -m crane_env.paper``: reproduce the paper's numerical example (Mijailovic & Selmic,
AD-16, section 4, Figs. 6-11).

    python -m crane_env.paper --out DIR     # PNG figures fig06..fig11, DIR/report.md, DIR/results.json
    python -m crane_env.paper --json        # one JSON object per case run on stdout
    python -m crane_env.paper --param-table # the parameter table of docs/model.md (markdown)
    python -m crane_env.paper --update-doc docs/model.md   # regenerate the generated blocks of the doc

The runs are :func:`crane_env.physics.cases.paper_cases` with the default crane data
(:class:`~crane_env.physics.params.CraneParams`). Each run's figures of merit (``run_metrics``) are the
quantities the paper reports: the largest bearing tilt |xi4|, each support's smallest ground deflection
xi_i, the peak-to-peak swing of xi0 and the worst stability class of the paper's criterion.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Iterable
from pathlib import Path

from .._io import ArgumentParser, UserError, atomic_write_text, check_report_folder, check_writable, run_main
from ..physics.cases import paper_cases
from ..physics.model import SimulationDiverged
from .cases import PAPER_FIGURES, REPORT_FILES, REPORT_MARKER
from .figures import make_figures
from .report import bilateral_aside, comparison_table, frequency_table, parameter_table, update_doc, write_report
from .runs import run_all

PROG = "python -m crane_env.paper"

#: the generated blocks of a doc that --update-doc rewrites
DOC_BLOCKS = ("params", "frequencies", "paper")


def check_report_dir(out: Path) -> None:
    """Refuse a DIR that is a file or holds anything but a previous report of this command."""
    check_report_folder(out, REPORT_FILES, "report.md", REPORT_MARKER)


def check_doc(path: Path) -> None:
    """Refuse an --update-doc FILE that is missing, unreadable, not UTF-8, without the generated
    blocks, or in a folder where its new version cannot be written (before any case runs)."""
    flag = f"--update-doc {path}"
    if not path.is_file():
        raise UserError(f"{flag}: no such file")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as e:
        raise UserError(f"{flag}: cannot read it ({e.strerror or e})") from None
    except UnicodeDecodeError as e:
        raise UserError(f"{flag}: not UTF-8 text (byte {e.start}: {e.reason}); save it as UTF-8") from None
    for name in DOC_BLOCKS:
        begin, end = f"<!-- BEGIN GENERATED: {name} -->", f"<!-- END GENERATED: {name} -->"
        i, j = text.find(begin), text.find(end)
        if i < 0 or j < i:
            raise UserError(f"{flag}: no block {begin} ... {end}")
    check_writable(path.parent, flag)


def _parser() -> ArgumentParser:
    ap = ArgumentParser(
        prog=PROG,
        description="Reproduce the paper's numerical example (Mijailovic & Selmic, Figs. 6-11) with the "
        "default crane: PNG figures and report.md in DIR, and/or the figures of merit as JSON on stdout "
        "(a list of objects, one per case run: case, c_L, max_abs_xi4_deg, min_xi [m], xi0_amplitude [m], "
        "worst_stability, paper = list of the paper's figures for that run with the model's value and a "
        "verdict, or null).")
    ap.add_argument("--out", type=Path, metavar="DIR",
                    help="write fig06..fig11 PNGs, report.md and results.json here (new, empty, or a "
                    "previous report)")
    ap.add_argument("--json", action="store_true", help="print the runs' figures of merit as JSON on stdout")
    ap.add_argument("--no-match", action="store_true",
                    help="skip the search of the c_L at which each xi4 figure would be reached (faster)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--param-table", action="store_true",
                    help="print the markdown table of the crane parameters (for docs/model.md) and exit")
    ap.add_argument("--update-doc", type=Path, metavar="FILE",
                    help="regenerate the generated blocks (params, frequencies, paper) of FILE, e.g. "
                    "docs/model.md")
    return ap


def main(argv: Iterable[str] | None = None) -> int:
    ap = _parser()
    args = ap.parse_args(None if argv is None else list(argv))
    if args.param_table:
        print(parameter_table())
        return 0
    if not (args.out or args.json or args.update_doc):
        ap.error("nothing to do: give --out DIR, --json, --update-doc FILE or --param-table")
    try:
        return run_main(PROG, lambda: _run(args))
    except (ValueError, SimulationDiverged, OSError) as e:  # the model refused or failed: not the user's input
        print(f"{PROG}: error: {type(e).__name__}: {e}", file=sys.stderr)
        return 1


def _run(args) -> int:
    from tqdm import tqdm

    if args.out is not None:
        check_report_dir(args.out)
    if args.update_doc is not None:
        check_doc(args.update_doc)
    t0 = time.time()
    n_runs = len(paper_cases())
    n_match = 0 if args.no_match else sum(
        1 for f in PAPER_FIGURES if f.quantity == "max_abs_xi4_deg" and f.relation == "=")
    total = n_runs + n_match + (3 if args.out or args.update_doc else 0)
    with tqdm(total=total, desc="paper cases", unit="step", file=sys.stderr, disable=args.quiet,
              leave=False) as bar:
        def tick(msg):
            if tick.started:
                bar.update(1)
            tick.started = True
            bar.set_postfix_str(msg)
        tick.started = False
        runs = run_all(progress=tick, match=not args.no_match)
        aside = None
        if args.out or args.update_doc:
            tick("bilateral reading")
            aside = bilateral_aside()
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            tick("figures")
            make_figures(runs, args.out)
            tick("report")
            write_report(runs, args.out, None, time.time() - t0, aside)
            atomic_write_text(args.out / "results.json", json.dumps([r.metrics for r in runs], indent=2) + "\n")
        if args.update_doc is not None:
            tick("docs")
            bodies = (parameter_table(), frequency_table(), comparison_table(runs))
            update_doc(args.update_doc, dict(zip(DOC_BLOCKS, bodies, strict=True)))
        bar.update(1)
    if args.json:
        json.dump([r.metrics for r in runs], sys.stdout, indent=2)
        sys.stdout.write("\n")
    if not args.quiet:
        done = [f"{len(runs)} runs in {time.time() - t0:.1f} s"]
        if args.out is not None:
            done.append(f"report: {args.out / 'report.md'}")
        if args.update_doc is not None:
            done.append(f"updated {args.update_doc}")
        print("; ".join(done), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
