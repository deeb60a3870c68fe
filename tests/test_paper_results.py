"""The paper's reproduction (``python -m crane_env.paper``) gives the report it gave before the
equations were generated from the crane's declaration: every figure of ``results.json`` within 1e-9
of a recording made with the hand-written Kane sums (``tests/data/paper_results.json``, the last
commit with them), the verdicts and the stability classes the same."""

from __future__ import annotations

import json
import math
from pathlib import Path

from crane_env.paper.runs import run_all

RECORDED = Path(__file__).parent / "data" / "paper_results.json"


def _differences(recorded, now, path=""):
    """Where ``now`` differs from ``recorded`` (numbers beyond 1e-9 relative, anything else at all)."""
    if isinstance(recorded, dict):
        if set(recorded) != set(now):
            return [(path, sorted(set(recorded) ^ set(now)))]
        return [d for k in recorded for d in _differences(recorded[k], now[k], f"{path}/{k}")]
    if isinstance(recorded, list):
        if len(recorded) != len(now):
            return [(path, len(recorded), len(now))]
        pairs = enumerate(zip(recorded, now, strict=True))
        return [d for i, (a, b) in pairs for d in _differences(a, b, f"{path}[{i}]")]
    if isinstance(recorded, float) and isinstance(now, float):
        return [] if math.isclose(recorded, now, rel_tol=1e-9, abs_tol=1e-15) else [(path, recorded, now)]
    return [] if recorded == now else [(path, recorded, now)]


def test_the_paper_reproduction_gives_the_recorded_report():
    recorded = json.loads(RECORDED.read_text())
    now = json.loads(json.dumps([r.metrics for r in run_all()]))  # as results.json writes them
    assert _differences(recorded, now) == []
