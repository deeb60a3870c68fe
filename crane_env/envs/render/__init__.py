"""Frames of the crane a crane engineer can read: top view of the support base with the tipping
lines and the centre of pressure, side view of the boom plane, labelled gauges.

Drawn with matplotlib (an Agg canvas for ``rgb_array``, the interactive backend's window for
``human``). Why matplotlib and not pygame (Gymnasium's classic-control choice): the project already
depends on it, Agg draws headless with no display and no extra package, and what this frame needs
most is text (support names, forces in kN, deflections in mm, the stability class in words, reward
terms) and axes with metric scales, which matplotlib lays out and antialiases and pygame leaves to
the caller.

The package, by job:

* :mod:`.geometry`: support polygon, centre of pressure, distances from the tipping lines, hull
  (plain numpy);
* :mod:`.text`: the moving texts, on a fast path through matplotlib's internals (glyph images
  rasterised once, layouts kept) where the installed matplotlib was checked, else on
  matplotlib's public path (the one module that touches matplotlib's private API);
* :mod:`.figure`: :class:`CraneRenderer`, the frame (the static picture drawn once and kept, the
  moving artists blitted over it);
* :mod:`.window`: ``render_mode="human"`` (:class:`HumanViewer`, :func:`check_display`).

What a frame costs: ``benchmarks/bench_render.py`` (at most 1 / ``render_fps`` = 0.1 s is the aim;
``--fallback`` times the public text path too).

Frame (:data:`FRAME_SHAPE`): ``(720, 1280, 3)`` ``uint8`` RGB, 720p (16:9, both sides multiples of
16 as H.264 encoders want).

* **Top view** (left), seen from above: x (to the truck's rear) points right, y (the truck's right)
  points up, in metres, as in ``docs/model.md``. The outrigger rectangle with the supports named
  (S0 rear left, S1 front left, S2 front right, S3 rear right), each pad green in contact and red
  when lifted (ground deflection xi <= 0); its edges are the tipping lines (dashed), the one nearest
  the centre of pressure drawn thick with its distance. The centre of pressure of the support
  forces, ``sum F_i r_i / sum F_i`` (forces at the end of the last control period, inertia
  included), is where the resultant load meets the ground: it lies inside the polygon of the
  supports in contact (shaded) and reaches an edge when the supports beyond it lift. Chassis,
  slewing ring, counterweight, boom, the goal direction and the slewing direction (curved arrow).
  An inset shows the whole crane with the load and the goal.
* **Side view** (middle), in the boom's vertical plane: turntable, boom at its angle theta2 with
  the boom length, rope and load, radius R and hook height h dimensioned, the supports projected
  onto the boom plane and the tipping line under the boom.
* **Gauges** (right): each support's force [kN] (line: the mean share W/4) and ground deflection
  [mm] with the lift-off line at 0 (tick: the minimum since reset), the bearing tilt xi4 [mrad]
  (tick: the largest |xi4| since reset), the load-moment indicator's utilisation
  (:data:`UTILISATION_ENTRY`, read from the observation). Text: time, the stability class in words
  (:data:`crane_env.physics.stability.STABILITY_NAMES`), the operating values against the goal,
  and the reward terms of the last step.

Rendering only reads the environment's arrays (state, operating values, episode record, parameter
vector, diagnostics, observation, step output); the simulation never sees it.

Without a display ``render_mode="human"`` constructs, and refuses in one line
(:class:`NoDisplayError`) at its first frame, i.e. at the first ``reset``. Gymnasium's
``check_env`` makes the environment in every declared render mode and resets it, so on a headless
machine check with ``check_env(env.unwrapped, skip_render_check=True)`` (the option Gymnasium's
docstring gives for CI) and check the frames of ``rgb_array`` with
``gymnasium.utils.passive_env_checker.env_render_passive_checker`` (README, "Checking on a
headless machine").
"""

from .figure import (
    BOOM_RGB,
    CLASS_RGB,
    CONTACT_RGB,
    COP_RGB,
    DPI,
    EDGE_NAMES,
    FRAME_SHAPE,
    GOAL_RGB,
    LIFT_LINE_RGB,
    LIFTED_RGB,
    LOAD_RGB,
    OVERLOAD_RGB,
    PANEL_ROWS,
    SUPPORT_NAMES,
    TIP_LINE_RGB,
    UTILISATION_ENTRY,
    UTILISATION_LABEL,
    CraneRenderer,
    default_title,
)
from .geometry import centre_of_pressure, edge_distances, hull, nice_ceil, ray_exit
from .text import FAST_TEXT_VERSIONS, GLYPH_SUBPIXEL, GlyphCache, GlyphTextRenderer, fast_text_available, glyph_cache
from .window import HumanViewer, NoDisplayError, check_display

__all__ = [
    "BOOM_RGB", "CLASS_RGB", "CONTACT_RGB", "COP_RGB", "DPI", "EDGE_NAMES", "FAST_TEXT_VERSIONS", "FRAME_SHAPE",
    "GLYPH_SUBPIXEL", "GOAL_RGB", "LIFTED_RGB", "LIFT_LINE_RGB", "LOAD_RGB", "OVERLOAD_RGB", "PANEL_ROWS",
    "SUPPORT_NAMES", "TIP_LINE_RGB", "UTILISATION_ENTRY", "UTILISATION_LABEL", "CraneRenderer",
    "GlyphCache", "GlyphTextRenderer", "HumanViewer", "NoDisplayError", "centre_of_pressure", "check_display",
    "default_title", "edge_distances", "fast_text_available", "glyph_cache", "hull", "nice_ceil", "ray_exit",
]
