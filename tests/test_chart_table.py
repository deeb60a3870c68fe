"""The rated load chart in the manufacturer's form (crane_env.chart.table; python -m crane_env.chart
writes rated_chart.csv and rated_chart.md): rated load in t per radius (rows) and boom length
(columns), per sector, capped by CraneParams.rated_capacity and rounded down to 0.1 t."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from crane_env.chart.__main__ import main
from crane_env.physics import CraneModel, CraneParams
from crane_env.physics.kinematics import radius
from crane_env.physics.rating import SECTORS, rate_poses


def test_the_default_crane_is_a_16_t_crane():
    assert CraneParams().rated_capacity == 16000.0
    with pytest.raises(ValueError, match="rated_capacity"):
        CraneParams(rated_capacity=0.0)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("chart") / "c"
    # a lighter cap than the AD-16's, so that more of the chart is capped
    assert main(["--out", str(out), "--grid", "3x3", "--no-dynamic", "--quiet",
                 "--param", "rated_capacity=12000"]) == 0
    return out


def test_the_csv_is_rated_load_per_radius_and_boom_length_capped_and_rounded_down(written):
    p = CraneParams(rated_capacity=12000.0)
    with (written / "rated_chart.csv").open() as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    assert header[:2] == ["sector", "radius_m"]
    lengths = [float(h) for h in header[2:]]
    assert lengths == pytest.approx([p.boom_base_length, (p.boom_base_length + p.boom_length_max) / 2,
                                     p.boom_length_max], abs=0.005)
    assert [r[0] for r in body] == [s for s in SECTORS for _ in range(len(body) // 4)]
    radii = sorted({float(r[1]) for r in body})
    assert np.all(np.diff(radii) > 0) and radii[0] <= 2.0 and radii[-1] >= 18.0
    # every entry: the pose that reaches the radius with the boom length, rated by the chart's rule
    P = CraneModel(p).P
    axis = radius(np.zeros(6), P)  # the radius of the boom foot (a boom of no length)
    poses, cells = [], []
    for row in body:
        sector, r = SECTORS.index(row[0]), float(row[1])
        for e1, cell in zip(lengths, row[2:], strict=True):
            th2 = math.acos(min(max((r - axis) / e1, -1.0), 1.0))
            reachable = p.boom_angle_min <= th2 <= p.boom_angle_max and abs(
                radius(np.array([0.0, th2, e1, 1.0, 0.0, 0.0]), P) - r) < 1e-9
            assert (cell == "") == (not reachable), (row, e1)
            if cell:
                assert cell == f"{float(cell):.1f}"  # tonnes to 0.1 t
                poses.append((th2, e1))
                cells.append((sector, float(cell)))
    _, tip = rate_poses(p, [a for a, _ in poses], [e for _, e in poses], first_lift=False)
    values = np.array([v for _, v in cells])
    rated_kg = np.array([min(0.85 * tip[k, i], p.rated_capacity) for i, (k, _) in enumerate(cells)])
    np.testing.assert_array_equal(values, np.floor(rated_kg / 100.0) / 10.0)
    assert values.max() == 12.0 and (values == 12.0).sum() >= 8  # the cap, at short radius
    assert np.all(values <= rated_kg / 1000.0 + 1e-12) and np.all(rated_kg / 1000.0 - values < 0.1)  # rounded down
    uncapped = 0.85 * np.array([tip[k, i] for i, (k, _) in enumerate(cells)])
    assert uncapped.max() > 2 * p.rated_capacity  # what the cap removes (the model alone: far more)


def test_the_markdown_tables_hold_the_csv_s_numbers(written):
    md = (written / "rated_chart.md").read_text()
    with (written / "rated_chart.csv").open() as f:
        rows = list(csv.reader(f))
    for title in ("## over the rear", "## over the side", "## over the front", "## 360 deg"):
        assert title in md
    side = md.split("## over the side")[1].split("## over the front")[0]
    for row in (r for r in rows[1:] if r[0] == "side"):
        cells = [c or "-" for c in row[2:]]
        assert f"| {row[1]} | " + " | ".join(cells) + " |" in side
    assert "12 t" in md and "rounded down to 0.1 t" in md
    assert "rated_chart.md" in (written / "summary.md").read_text()
