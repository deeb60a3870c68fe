"""Nothing of a saved figure is cut off: every title, label and legend lies inside the figure
(evaluate.py's report figures, agents.report; python -m crane_env.chart's figures,
crane_env.chart.report), and the dynamic chart's legend names all its line styles."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401
from agents import report
from agents.baselines import BrakingFeedback
from agents.evaluate import run_episode

ENV = "TruckCrane/Slew-v0"
#: a long policy name, as a run folder's path is (the titles that name it must still fit)
LONG = "results/slew_safe/sac_s0@pretrained-with-a-long-name"


def assert_inside(fig) -> None:
    """Every artist of ``fig`` (titles, axis labels, legends) lies inside the figure: the tight
    bounding box of what is drawn, and each title's extent, within the figure's box."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)  # a saved figure is closed: drawn again on a canvas of its own
    canvas.draw()
    renderer = canvas.get_renderer()
    box = fig.bbox
    tol = 1.0  # px
    tight = fig.get_tightbbox(renderer).transformed(fig.dpi_scale_trans)
    assert tight.x0 >= box.x0 - tol and tight.y0 >= box.y0 - tol, (tight, box)
    assert tight.x1 <= box.x1 + tol and tight.y1 <= box.y1 + tol, (tight, box)
    titles = [ax.title for ax in fig.axes if ax.get_title()]
    if fig._suptitle is not None:
        titles.append(fig._suptitle)
    assert titles
    for t in titles:
        e = t.get_window_extent(renderer)
        assert e.x0 >= box.x0 - tol and e.x1 <= box.x1 + tol and e.y1 <= box.y1 + tol, (t.get_text(), e, box)


@pytest.fixture(scope="module")
def episodes():
    env = gym.make(ENV, time_limit=8.0)
    pol = BrakingFeedback(env)
    return [run_episode(env, pol, seed, index=seed, record=True) for seed in (0, 1)]


@pytest.mark.parametrize("cols", [1, 2])
def test_the_xi_figure_keeps_its_titles_inside(tmp_path, episodes, cols):
    pair = [(LONG, episodes[0]), ("max-rate", episodes[1])][:cols]
    fig = report.plot_xi(tmp_path / "xi.png", pair, "the first episode in which max-rate lifts a support")
    assert (tmp_path / "xi.png").stat().st_size > 0
    assert_inside(fig)


def test_the_other_report_figures_keep_everything_inside(tmp_path, episodes):
    results = {LONG: episodes, "feedback": episodes}
    assert_inside(report.plot_motion(tmp_path / "m.png", [(n, eps[0]) for n, eps in results.items()]))
    assert_inside(report.plot_times(tmp_path / "t.png", {LONG: episodes}))
    assert_inside(report.plot_speed_safety(tmp_path / "s.png", results))
    t = np.array([0, 100, 200])
    log = {"timesteps": t, "returns": np.ones((3, 2)), "successes": np.ones((3, 2))}
    assert_inside(report.plot_learning_curves(tmp_path / "l.png", {LONG: log, "b": log}))


def test_the_chart_figures_keep_everything_inside_and_name_every_line_style():
    from crane_env.chart import dynamic_rating
    from crane_env.chart.report import dynamic_plot, static_plot
    from crane_env.chart.table import rated_table
    from crane_env.physics import CraneParams

    p = CraneParams()
    assert_inside(static_plot(rated_table(p, n_eta1=3)))
    d = dynamic_rating(p, bearing_rigidity=[2e7], sectors=["side"], theta2=[np.radians(40.0)], eta1=[12.0],
                       tolerance=400.0)
    fig = dynamic_plot(d)
    assert_inside(fig)
    (legend,) = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels[:3] == ["dynamic rating", "static first lift", "rated (static)"]
    styles = {h.get_linestyle() for h in legend.legend_handles[:3]}
    assert styles == {"-", "--", ":"}
    assert any("40 deg, 12.0 m" in label for label in labels)  # the pose's colour
