"""Rated capacity charts of the crane: the static chart (first-lift, tipping and rated loads per slew
sector, :mod:`crane_env.physics.rating`) and the dynamic rating of a full-rate slew as a function of
the bearing rigidity (:mod:`crane_env.chart.dynamic`). ``python -m crane_env.chart --out DIR`` writes
both as CSV, PNG charts and a Markdown summary (:mod:`crane_env.chart.report`); see ``docs/rating.md``.
"""

from .dynamic import DynamicRating, dynamic_rating, sector_slew

__all__ = ["DynamicRating", "dynamic_rating", "sector_slew"]
