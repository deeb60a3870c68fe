"""Frames of the crane a crane engineer can read: top view of the support base with the tipping
lines and the centre of pressure, side view of the boom plane, labelled gauges.

Drawn with matplotlib (an Agg canvas for ``rgb_array``, the interactive backend's window for
``human``). Why matplotlib and not pygame (Gymnasium's classic-control choice): the project already
depends on it, Agg draws headless with no display and no extra package, and what this frame needs
most is text (support names, forces in kN, deflections in mm, the stability class in words, reward
terms) and axes with metric scales, which matplotlib lays out and antialiases and pygame leaves to
the caller.

What a frame costs (``benchmarks/bench_render.py``; issue 13 asks for at most 1 / ``render_fps`` =
0.1 s): the figure, its axes, scales, labels and everything else that does not move are built and
drawn once per renderer (again only when an episode's scales change) and kept as the background;
a frame sets the data of the existing moving artists (``set_data``, ``set_xy``, ``set_text``...),
restores the background and draws only them over it (matplotlib's blitting: ``copy_from_bbox``,
``restore_region``, ``draw_artist``). Their text, about 650 glyphs in 50 texts, was still 80 % of a
frame: matplotlib rasterises every glyph anew on each draw. The moving texts are therefore drawn
through :class:`GlyphTextRenderer`, which puts each line together from glyph images that Agg drew
once (:class:`GlyphCache`): within a pixel of Agg's own text (``tests/test_render.py``). Their
layout is matplotlib's (``Text._get_layout``'s arithmetic on the glyph cache's metrics, kept per
content: :class:`_MemoLayout`), and what ``Text.draw`` would do with it is done in fewer steps: the
lines of consecutive texts that do not overlap go to the canvas as one image
(:func:`_draw_images`). The window of ``human`` is drawn the same way into its own canvas and
handed over with ``canvas.blit``.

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
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from crane_env.physics import equations as eq
from crane_env.physics.integrators import D_FORCE
from crane_env.physics.kinematics import hook_height, radius, tip_height
from crane_env.physics.stability import STABILITY_NAMES

from . import core as C
from .observation import OBSERVATION_LAYOUT

#: (height, width, channels) of every frame; dtype uint8
FRAME_SHAPE = (720, 1280, 3)
DPI = 100
SUPPORT_NAMES = ("S0 rear left", "S1 front left", "S2 front right", "S3 rear right")
#: tipping line k runs from support k to support k + 1 (mod 4)
EDGE_NAMES = ("S0-S1 (left)", "S1-S2 (front)", "S2-S3 (right)", "S3-S0 (rear)")
#: the observation entry drawn as the load-moment indicator's utilisation (its name in
#: OBSERVATION_LAYOUT): the one place to change when the environment exposes another reading
UTILISATION_ENTRY = "utilisation"
UTILISATION_LABEL = "LMI utilisation\n(load / 360° lift-off load)"

#: an RGBA pixel seen as its first three bytes (what CraneRenderer.pixels copies out)
_RGB_OF_RGBA = np.dtype({"names": ["rgb"], "formats": ["V3"], "offsets": [0], "itemsize": 4})

#: colours as RGB bytes (the tests look for LIFTED_RGB in the frame)
CONTACT_RGB = (44, 160, 44)
LIFTED_RGB = (214, 39, 40)
BOOM_RGB = (230, 150, 20)
LOAD_RGB = (40, 90, 200)
GOAL_RGB = (150, 40, 160)
COP_RGB = (20, 20, 20)
CLASS_RGB = ((30, 130, 50), (200, 110, 0), (150, 0, 0))  # stable, conditionally stable, unstable
TIP_LINE_RGB = (150, 30, 30)
LIFT_LINE_RGB = (190, 20, 60)  # the lift-off line and the LMI's 100 % (not LIFTED_RGB: that marks lifted pads)
OVERLOAD_RGB = (160, 20, 90)


#: the text panel: (label, label of the second column) per row; the values follow in update()
PANEL_ROWS = (("time", "limit"), ("slew θ1", "goal"), ("radius R", "goal"), ("hook h", "goal"),
              ("boom η1", "rope η2"), ("load", ""), ("COP", ""), ("", ""), ("reward terms of the last step", ""),
              ("  time", "progress"), ("  stability", "success"), ("  total", ""))


def _c(rgb) -> tuple[float, float, float]:
    return tuple(v / 255.0 for v in rgb)


class NoDisplayError(RuntimeError):
    """render_mode='human' without a display or an interactive matplotlib backend."""


# ------------------------------------------------------------------------------------------------
# geometry of the stability picture (plain numpy, tested by value)
# ------------------------------------------------------------------------------------------------
def centre_of_pressure(points, forces) -> np.ndarray | None:
    """``sum F_i r_i / sum F_i`` of support forces (4,) [N] at points (4, 2) [m]; None when the
    forces add up to no load (the crane is off the ground)."""
    F = np.asarray(forces, dtype=float)
    total = float(F.sum())
    if not total > 0.0:
        return None
    return (F[:, None] * np.asarray(points, dtype=float)).sum(axis=0) / total


def edge_distances(points, p) -> np.ndarray:
    """Signed distances [m] of point p from the edges k = (S_k, S_{k+1}) of the convex support
    polygon ``points`` (4, 2) in order: positive inside, zero on a tipping line, negative beyond."""
    pts = np.asarray(points, dtype=float)
    centre = pts.mean(axis=0)
    out = np.empty(len(pts))
    for k in range(len(pts)):
        a, b = pts[k], pts[(k + 1) % len(pts)]
        n = np.array([a[1] - b[1], b[0] - a[0]])
        n /= np.hypot(*n)
        if np.dot(centre - a, n) < 0:
            n = -n
        out[k] = float(np.dot(np.asarray(p, dtype=float) - a, n))
    return out


def ray_exit(points, origin, direction) -> float:
    """Distance [m] along ``direction`` (unit, 2) from ``origin`` (inside) to the support polygon's
    boundary: where the tipping line lies under the boom."""
    pts = np.asarray(points, dtype=float)
    o, d = np.asarray(origin, float), np.asarray(direction, float)
    best = math.inf
    for k in range(len(pts)):
        a, b = pts[k], pts[(k + 1) % len(pts)]
        e = b - a
        den = d[0] * (-e[1]) + d[1] * e[0]
        if abs(den) < 1e-12:
            continue
        w = a - o
        t = (w[0] * (-e[1]) + w[1] * e[0]) / den  # distance along the ray
        s = (d[0] * w[1] - d[1] * w[0]) / den  # position along the edge (0..1)
        if t > 0 and -1e-9 <= s <= 1 + 1e-9:
            best = min(best, t)
    return best


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of up to four points (monotone chain)."""
    pts = sorted(map(tuple, points))
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq):
        h = []
        for p in seq:
            while len(h) >= 2 and ((h[-1][0] - h[-2][0]) * (p[1] - h[-2][1])
                                   - (h[-1][1] - h[-2][1]) * (p[0] - h[-2][0])) <= 0:
                h.pop()
            h.append(p)
        return h

    lo, hi = half(pts), half(reversed(pts))
    return np.array(lo[:-1] + hi[:-1])


def _pixels(ax) -> tuple[float, float]:
    """Width and height of an axes box [pixels of the frame]."""
    pos = ax.get_position()
    return pos.width * FRAME_SHAPE[1], pos.height * FRAME_SHAPE[0]


def _nice_ceil(v: float) -> float:
    """The smallest of 1, 2, 2.5, 5 x 10^k not below v (v > 0)."""
    k = math.floor(math.log10(v))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * 10**k >= v * (1 - 1e-12):
            return m * 10**k
    return 10.0 ** (k + 1)


# ------------------------------------------------------------------------------------------------
# text from cached glyph images (what makes a frame cheap; see GlyphTextRenderer)
# ------------------------------------------------------------------------------------------------
#: horizontal glyph positions per pixel the glyph images are kept for (a glyph's pen position is
#: rounded to 1/GLYPH_SUBPIXEL px; vertically, baselines are rounded to whole pixels)
GLYPH_SUBPIXEL = 4


def _font_key(prop) -> tuple:
    return (tuple(prop.get_family()), prop.get_style(), prop.get_variant(), prop.get_weight(),
            prop.get_stretch(), prop.get_size_in_points(), prop.get_file())


class GlyphCache:
    """Glyph images, advances and text lines of one dpi, rasterised by matplotlib's Agg renderer.

    A glyph is drawn once per (character, font, 1/GLYPH_SUBPIXEL px position) with Agg's own
    ``draw_text`` on a transparent scratch canvas (so it is the glyph that Agg would draw: same
    font files, fallback, hinting, antialiasing); its coverage is kept. A line of text is the
    glyphs' coverage at their pen positions (advances measured with Agg's text metrics), kept per
    (string, font, colour, position fraction) as an RGBA image."""

    def __init__(self, dpi: float):
        from matplotlib.backends.backend_agg import RendererAgg

        self.dpi = dpi
        self._scratch = RendererAgg(160, 120, dpi)
        self._glyphs: dict = {}
        self._adv: dict = {}
        self._kern: dict = {}
        self._boxes: dict = {}
        self._lines: dict = {}
        self._heights: dict = {}
        self._line_metrics: dict = {}

    def advance(self, ch: str, prop, fkey) -> float:
        """Pen advance [px] of one character: width('l' ch 'l') - width('ll') by Agg's metrics."""
        key = (ch, fkey)
        a = self._adv.get(key)
        if a is None:
            m = self._scratch.get_text_width_height_descent
            a = m(f"l{ch}l", prop, False)[0] - m("ll", prop, False)[0]
            self._adv[key] = a
        return a

    def glyph(self, ch: str, prop, fkey, q: int):
        """(coverage (h, w) float32 in 0..1, column, row) of a character whose pen is at
        x = q / GLYPH_SUBPIXEL on the baseline y = 0 (rows down); None for no ink."""
        key = (ch, fkey, q)
        if key in self._glyphs:
            return self._glyphs[key]
        r = self._scratch
        r.clear()
        gc = r.new_gc()
        gc.set_foreground((0.0, 0.0, 0.0, 1.0), isRGBA=True)
        gc.set_antialiased(True)
        x0, y0 = 40, 80  # pen and baseline on the scratch canvas [px from left, from top]
        r.draw_text(gc, x0 + q / GLYPH_SUBPIXEL, y0, ch, prop, 0.0)
        gc.restore()
        a = np.asarray(r.buffer_rgba())[..., 3]
        rows, cols = np.nonzero(a.any(axis=1))[0], np.nonzero(a.any(axis=0))[0]
        g = None
        if len(rows):
            r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
            g = (a[r0:r1, c0:c1].astype(np.float32) / 255.0, int(c0) - x0, int(r0) - y0)
        self._glyphs[key] = g
        return g

    def kerning(self, a: str, b: str, prop, fkey) -> float:
        """Kerning [px] between two characters (FreeType's, through matplotlib's FT2Font)."""
        key = (a, b, fkey)
        k = self._kern.get(key)
        if k is None:
            k = 0.0
            try:
                from matplotlib import ft2font
                from matplotlib.font_manager import findfont, get_font

                mode = getattr(getattr(ft2font, "Kerning", None), "DEFAULT", None)
                if mode is None:
                    mode = ft2font.KERNING_DEFAULT  # matplotlib < 3.10
                font = get_font(findfont(prop))
                font.set_size(prop.get_size_in_points(), self.dpi)
                ia, ib = font.get_char_index(ord(a)), font.get_char_index(ord(b))
                if ia and ib:
                    k = font.get_kerning(ia, ib, mode) / 64.0
            except (AttributeError, RuntimeError, ValueError):  # no kerning to be had: none applied
                k = 0.0
            self._kern[key] = k
        return k

    def _placed(self, s: str, prop, fkey, frac: float):
        """The glyphs of a line with its pen starting at ``frac`` px: [(coverage, column, row)]."""
        out, pen = [], frac
        # the kept values looked up inline (a line not seen before is put together at every frame);
        # ``missing``: a marker no kept value is (a glyph without ink is kept as None)
        glyphs, adv, kern = self._glyphs, self._adv, self._kern
        missing = glyphs
        floor = math.floor
        prev = None
        for ch in s:
            if prev is not None:
                k = kern.get((prev, ch, fkey))
                pen += self.kerning(prev, ch, prop, fkey) if k is None else k
            i = floor(pen)
            q = round((pen - i) * GLYPH_SUBPIXEL)
            if q == GLYPH_SUBPIXEL:
                i, q = i + 1, 0
            g = glyphs.get((ch, fkey, q), missing)
            if g is missing:
                g = self.glyph(ch, prop, fkey, q)
            if g is not None:
                out.append((g[0], g[1] + i, g[2]))
            a = adv.get((ch, fkey))
            pen += self.advance(ch, prop, fkey) if a is None else a
            prev = ch
        return out

    def box(self, ch: str, prop, fkey):
        """(left, right, bottom, top) [px from the pen on the baseline, y up] of a character's
        outline (FreeType's control box, which Agg's text metrics add up); None for none."""
        key = (ch, fkey)
        if key not in self._boxes:
            from matplotlib.backends.backend_agg import get_hinting_flag
            from matplotlib.font_manager import findfont, get_font

            font = get_font(findfont(prop))
            font.set_size(prop.get_size_in_points(), self.dpi)
            b = None
            if font.get_char_index(ord(ch)):
                font.set_text(ch, 0.0, flags=get_hinting_flag())
                w, h = font.get_width_height()
                x0 = font.get_bitmap_offset()[0]
                d = font.get_descent()
                if w or h:
                    b = (x0 / 64.0, (x0 + w) / 64.0, -d / 64.0, (h - d) / 64.0)
            else:  # a glyph of a fallback font: its ink
                g = self.glyph(ch, prop, fkey, 0)
                if g is not None:
                    b = (float(g[1]), float(g[1] + g[0].shape[1]), float(-g[2] - g[0].shape[0]), float(-g[2]))
            self._boxes[key] = b
        return self._boxes[key]

    def font_height_metrics(self, prop) -> tuple:
        """(ascent, descent, line gap) [px] of a font from its OS/2 or hhea table, as matplotlib's
        ``Text._get_layout`` reads them (``(None, None, None)`` when the font has neither): kept
        per font."""
        fkey = _font_key(prop)
        out = self._heights.get(fkey)
        if out is None:
            from matplotlib.font_manager import fontManager, get_font

            out = (None, None, None)
            font = get_font(fontManager._find_fonts_by_props(prop))
            for table_name, gap_key, ascent_key, descent_key in (
                    ("OS/2", "sTypoLineGap", "sTypoAscender", "sTypoDescender"),
                    ("hhea", "lineGap", "ascent", "descent")):
                table = font.get_sfnt_table(table_name)
                if table is None:
                    continue
                scale = 1 / font.get_sfnt_table("head")["unitsPerEm"] * prop.get_size_in_points() * self.dpi / 72
                out = (table[ascent_key] * scale, -table[descent_key] * scale, table[gap_key] * scale)
                break
            self._heights[fkey] = out
        return out

    def metrics(self, s: str, prop) -> tuple[float, float, float]:
        """(width, height, descent) [px] of a line as Agg measures it: the box around the glyphs'
        outlines at their pen positions."""
        fkey = _font_key(prop)
        pen, x0, x1, y0, y1 = 0.0, math.inf, -math.inf, math.inf, -math.inf
        boxes, adv, kern = self._boxes, self._adv, self._kern  # (inline look-ups, as in _placed)
        missing = boxes
        prev = None
        for ch in s:
            if prev is not None:
                k = kern.get((prev, ch, fkey))
                pen += self.kerning(prev, ch, prop, fkey) if k is None else k
            b = boxes.get((ch, fkey), missing)
            if b is missing:
                b = self.box(ch, prop, fkey)
            if b is not None:
                if pen + b[0] < x0:
                    x0 = pen + b[0]
                if pen + b[1] > x1:
                    x1 = pen + b[1]
                if b[2] < y0:
                    y0 = b[2]
                if b[3] > y1:
                    y1 = b[3]
            a = adv.get((ch, fkey))
            pen += self.advance(ch, prop, fkey) if a is None else a
            prev = ch
        if x0 > x1:
            return 0.0, 0.0, 0.0
        return x1 - x0, y1 - y0, max(0.0, -y0)

    def line_metrics(self, s: str, prop, fkey) -> tuple[float, float, float]:
        """:meth:`metrics` of a line in the font of key ``fkey``, kept per line."""
        key = (s, fkey)
        m = self._line_metrics.get(key)
        if m is None:
            if len(self._line_metrics) > 20000:
                self._line_metrics.clear()
            m = self._line_metrics[key] = self.metrics(s, prop)
        return m

    def line(self, s: str, prop, rgba: tuple, q: int, fkey=None):
        """(RGBA image (h, w, 4) uint8, rows bottom up, column, row of its top) of a line in colour
        ``rgba`` with its pen at q / GLYPH_SUBPIXEL px and its baseline at row 0 (rows down); None
        for no ink. ``fkey``: the font's key (:func:`_font_key`), if known."""
        if fkey is None:
            fkey = _font_key(prop)
        key = (s, fkey, rgba, q)
        img = self._lines.get(key, self._lines)
        if img is not self._lines:
            return img
        placed = self._placed(s, prop, fkey, q / GLYPH_SUBPIXEL)
        img = None
        if placed:
            c0 = min(c for _, c, _ in placed)
            r0 = min(r for _, _, r in placed)
            w = max(c + g.shape[1] for g, c, _ in placed) - c0
            h = max(r + g.shape[0] for g, _, r in placed) - r0
            cov = np.zeros((h, w), np.float32)
            end = c0  # the glyphs so far have ink left of this column only
            for g, c, r in placed:  # each glyph over the others, as Agg blends glyph after glyph
                sl = cov[r - r0 : r - r0 + g.shape[0], c - c0 : c - c0 + g.shape[1]]
                if c >= end:  # over nothing yet: the blend below gives g itself
                    sl[...] = g
                else:
                    sl += g * (1.0 - sl)
                end = max(end, c + g.shape[1])
            im = np.empty((h, w, 4), np.uint8)
            im[..., :3] = np.round(np.asarray(rgba[:3]) * 255.0).astype(np.uint8)
            im[..., 3] = np.round(cov * (rgba[3] * 255.0)).astype(np.uint8)
            img = (im[::-1].copy(), c0, r0)  # draw_image takes the rows bottom up
        if len(self._lines) > 20000:  # a long run's strings: start afresh rather than grow
            self._lines.clear()
        self._lines[key] = img
        return img


#: matplotlib versions (major, minor) whose ``Text._get_layout`` :meth:`_MemoLayout._plain_layout`
#: reproduces (``tests/test_render.py`` compares them); with another version texts keep
#: matplotlib's own layout (the same frame, a little slower)
PLAIN_LAYOUT_VERSIONS = frozenset({(3, 11)})


def _plain_layout_supported() -> bool:
    import matplotlib

    parts = matplotlib.__version__.split(".")
    try:
        return (int(parts[0]), int(parts[1])) in PLAIN_LAYOUT_VERSIONS
    except (IndexError, ValueError):
        return False


class _MemoLayout:
    """Mixin of a text artist that keeps its layout (matplotlib's ``Text._get_layout``: line
    metrics, alignment offsets, box) per content: a layout does not depend on the text's position,
    only on what is written and how, so a frame repeats most of them. Given to the moving texts
    (see :func:`_memo_layout`). A plain text (horizontal, no mathtext, TeX, wrapping or path
    effects) drawn through a :class:`GlyphTextRenderer` takes a shorter way: its layout is
    :meth:`_plain_layout` (``Text._get_layout``'s arithmetic with the glyph cache's metrics) and
    :meth:`draw` hands its lines straight to the glyph cache (``Text.draw``'s steps, those that
    apply to such a text, in the same order with the same numbers: the same pixels)."""

    def _get_layout(self, renderer):
        if self.get_wrap():
            return super()._get_layout(renderer)
        return self._kept_layout(self._layout_key(renderer), renderer)

    def _layout_key(self, renderer) -> tuple:
        """What a layout depends on: (text, font key, alignments, rotation, rotation mode, line
        spacing, TeX, dpi, renderer)."""
        return (self.get_text(), _font_key(self._fontproperties), self._horizontalalignment,
                self._verticalalignment, self._multialignment, self.get_rotation(), self.get_rotation_mode(),
                self._linespacing, self.get_usetex(), self.get_figure(root=True).dpi, id(renderer))

    def _kept_layout(self, key, renderer):
        memo = self.__dict__.setdefault("_layout_memo", {})
        out = memo.get(key)
        if out is None:
            if len(memo) > 256:
                memo.clear()
            if isinstance(renderer, GlyphTextRenderer) and renderer.plain_layout and self._plain(key):
                out = self._plain_layout(renderer, key[1])
            if out is None:
                out = super()._get_layout(renderer)
            memo[key] = out
        return out

    def _plain(self, key) -> bool:
        """A layout key (see _get_layout) of a text _plain_layout lays out as matplotlib would."""
        text, _, _, _, _, rotation, rotation_mode, _, usetex, _, _ = key
        return (rotation == 0.0 and rotation_mode != "anchor" and not usetex and "$" not in text
                and self._horizontalalignment in ("left", "center", "right"))

    def _plain_layout(self, renderer, fkey):
        """``Text._get_layout`` (matplotlib 3.11: :data:`PLAIN_LAYOUT_VERSIONS`) of a horizontal
        text without mathtext or TeX, its line metrics from the glyph cache (what
        ``get_text_width_height_descent`` of the GlyphTextRenderer answers) kept per line; None
        when the font gives no height metrics (then matplotlib measures "lp" instead)."""
        from matplotlib.transforms import Bbox

        min_ascent, min_descent, line_gap = renderer._get_font_height_metrics(self._fontproperties)
        if min_ascent is None or min_descent is None:
            return None
        lines = self.get_text().split("\n")
        if len(lines) == 1:
            line_gap = 0
        metrics = renderer._cache.line_metrics
        prop = self._fontproperties
        wads, ys = [], []
        thisy = 0.0
        baseline = d = 0.0
        for line in lines:
            if line:
                w, h, d = metrics(line, prop, fkey)
            else:
                w = h = d = 0
            a = h - d
            if self._linespacing == "normal":
                a = max(a, min_ascent) + line_gap / 2
                d = max(d, min_descent) + line_gap / 2
            else:
                line_height = self._linespacing * (min_ascent + min_descent)
                leading = line_height - (a + d)
                a += leading / 2
                d += leading / 2
            baseline = a - thisy
            thisy -= a
            wads.append((w, a, d))
            ys.append(thisy)
            thisy -= d
        descent = d
        ws = [w for w, a, d in wads]
        width = max(ws)
        xmin, xmax, ymax = 0, width, 0
        ymin = ys[-1] - descent
        malign = self._get_multialignment()
        if malign == "left":
            offset_layout = [(0.0, y) for y in ys]
        elif malign == "center":
            offset_layout = [(0.0 + width / 2 - w / 2, y) for y, w in zip(ys, ws, strict=True)]
        else:  # right
            offset_layout = [(0.0 + width - w, y) for y, w in zip(ys, ws, strict=True)]
        size_horiz = (xmax - xmin, ymax - ymin)
        width_rot, height_rot = xmax - xmin, ymax - ymin
        halign, valign = self._horizontalalignment, self._verticalalignment
        if self.get_rotation_mode() == "xtick":
            halign = self._ha_for_angle(0.0)
        elif self.get_rotation_mode() == "ytick":
            valign = self._va_for_angle(0.0)
        offsetx = xmin if halign == "left" else xmax if halign == "right" else (xmin + xmax) / 2
        offsety = (ymin if valign == "bottom" else
                   ymax if valign == "top" else
                   (ymin + ymax) / 2 if valign == "center" else
                   ymin + descent if valign == "baseline" else
                   ymin + height_rot - baseline / 2)
        bbox_rot = Bbox.from_bounds(xmin - offsetx, ymin - offsety, width_rot, height_rot)
        xys = [(x - offsetx, y - offsety) for x, y in offset_layout]
        xy_corner = (xmin - offsetx, ymin - offsety)
        return bbox_rot, list(zip(lines, wads, xys, strict=True)), (xy_corner, size_horiz)

    def draw(self, renderer):
        placed = self._glyph_images(renderer)
        if placed is None:
            return super().draw(renderer)
        images, drawn = placed
        if not drawn:
            return None
        if self._bbox_patch:
            self.update_bbox_position_size(renderer)
            self._bbox_patch.draw(renderer)
        gc = renderer.new_gc()
        self._set_gc_clip(gc)
        gc.set_alpha(1.0)  # the colour's alpha is in the lines' images
        for im, x, y in images:
            renderer.draw_image(gc, x, y, im)
        gc.restore()
        return None

    def _glyph_images(self, renderer):
        """What :meth:`draw` draws of a plain text through a GlyphTextRenderer, box aside:
        ([(RGBA image, left, bottom) [px] of each line as ``draw_image`` takes it], whether it
        is drawn at all, box included); None for a text that is not plain (matplotlib draws it)."""
        if (not isinstance(renderer, GlyphTextRenderer) or self.get_wrap()
                or self.get_path_effects() or self.get_rasterized() or self.get_agg_filter() is not None
                or not isinstance(self._x, (float, int)) or not isinstance(self._y, (float, int))):
            return None
        if not self.get_visible() or self.get_text() == "":
            self._renderer = renderer
            return [], False
        key = self._layout_key(renderer)
        if not self._plain(key):
            return None
        self._renderer = renderer
        _, info, _ = self._kept_layout(key, renderer)
        posx, posy = self.get_transform().transform((float(self.convert_xunits(self._x)),
                                                     float(self.convert_yunits(self._y))))
        if not (math.isfinite(posx) and math.isfinite(posy)):
            return None  # (matplotlib says why it draws nothing)
        canvash = renderer.height
        # the colour as the graphics context of Text.draw would give it (its alpha, if set, forced)
        rgba = mcolors_to_rgba(self.get_color())
        alpha = self.get_alpha()
        if alpha is not None:
            rgba = (*rgba[:3], alpha)
        rgba = tuple(float(v) for v in rgba)
        fkey, prop = key[1], self._fontproperties
        images = []
        for line, _, (x, y) in info:
            im = renderer.line_image(x + posx, canvash - (y + posy), line, prop, rgba, fkey)
            if im is not None:
                images.append(im)
        self.stale = False
        return images, True


def mcolors_to_rgba(c):
    from matplotlib.colors import to_rgba

    return to_rgba(c)


_MEMO_CLASSES: dict[type, type] = {}


def _memo_layout(text) -> None:
    """Turn a Text (or Annotation) into its :class:`_MemoLayout` subclass, in place."""
    cls = type(text)
    if cls not in _MEMO_CLASSES:
        _MEMO_CLASSES[cls] = type(f"MemoLayout{cls.__name__}", (_MemoLayout, cls), {})
    text.__class__ = _MEMO_CLASSES[cls]


_GLYPH_CACHES: dict[float, GlyphCache] = {}


def glyph_cache(dpi: float) -> GlyphCache:
    """The process's :class:`GlyphCache` of a dpi (shared by the renderers: glyphs are drawn once)."""
    if dpi not in _GLYPH_CACHES:
        _GLYPH_CACHES[dpi] = GlyphCache(dpi)
    return _GLYPH_CACHES[dpi]


class GlyphTextRenderer:
    """An Agg renderer whose plain text (horizontal, no mathtext, no TeX) comes from a
    :class:`GlyphCache`: a text artist drawn through it keeps matplotlib's layout (alignment, line
    spacing, boxes: ``Text.draw`` runs unchanged) but pays for its glyphs' rasterisation and
    shaping only the first time a character is drawn, and for a line only the first time it is
    shown; everything else is the wrapped renderer's. Why: matplotlib rasterises every glyph of a
    text anew on each draw (about 0.1-0.5 ms a glyph here), and a frame shows some 650 glyphs, most
    of them changing from frame to frame.

    What differs from Agg's own text: glyph positions are rounded to 1/GLYPH_SUBPIXEL px
    horizontally and baselines to whole pixels, and the pen advances by each character's own advance
    and the pair's kerning (no shaping beyond that: no ligatures)."""

    def __init__(self, renderer):
        self._r = renderer
        self._cache = glyph_cache(renderer.dpi)
        self.plain_layout = _plain_layout_supported()  # (see _MemoLayout._plain_layout)

    def __getattr__(self, name):
        return getattr(self._r, name)

    def _get_font_height_metrics(self, prop):
        # the hook Text._get_layout asks a renderer for before it reads the font's tables itself
        # (matplotlib >= 3.10): the same figures, read once per font instead of at each layout
        return self._cache.font_height_metrics(prop)

    def get_text_width_height_descent(self, s, prop, ismath):
        if ismath:
            return self._r.get_text_width_height_descent(s, prop, ismath)
        return self._cache.metrics(s, prop)

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if ismath or angle % 360.0 != 0.0:
            return self._r.draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
        if not s:
            return None
        rgba = tuple(float(v) for v in gc.get_rgb())
        gc2 = self._r.new_gc()
        gc2.copy_properties(gc)
        gc2.set_alpha(1.0)  # the colour's alpha is in the image
        line = self.line_image(x, y, s, prop, rgba)
        if line is not None:
            self._r.draw_image(gc2, *line[1:], line[0])
        gc2.restore()
        return None

    def line_image(self, x, y, s, prop, rgba, fkey=None):
        """(RGBA image, left, bottom) [px, as ``draw_image`` takes them] of one line of text in
        colour ``rgba`` with its pen at x and its baseline at y [px from the top]; None for no ink
        (``fkey``: the font's key, if known)."""
        i = math.floor(x)
        q = round((x - i) * GLYPH_SUBPIXEL)
        if q == GLYPH_SUBPIXEL:
            i, q = i + 1, 0
        line = self._cache.line(s, prop, rgba, q, fkey)
        if line is None:
            return None
        im, col, row = line
        top = round(y) + row  # rows from the top of the canvas
        return im, i + col, self._r.height - top - im.shape[0]


#: the most pixels an image merged from several lines' images may have per pixel of theirs
#: (merging lines far apart would blend more transparent pixels than it saves calls)
_MERGE_SPREAD = 3.0


def _draw_images(renderer, images, clip_of) -> None:
    """Draw lines' images [(RGBA image, left, bottom)] one after the other, clipped as the artist
    ``clip_of``: lines that overlap none of the others in a group are merged into one image of
    the group's box and drawn with one ``draw_image`` (the same pixels: where no line has ink the
    merged image is transparent, which leaves the canvas as it is; where one has, it is that
    line's pixel); a line that overlaps one of its group starts the next group."""
    gc = renderer.new_gc()
    clip_of._set_gc_clip(gc)
    gc.set_alpha(1.0)  # the colours' alpha is in the images
    group: list = []
    box = None  # (left, bottom, right, top) of the group
    area = 0
    for im in images:
        h, w = im[0].shape[:2]
        x0, y0 = im[1], im[2]
        x1, y1 = x0 + w, y0 + h
        if group:
            overlaps = any(x0 < g[1] + g[0].shape[1] and g[1] < x1 and y0 < g[2] + g[0].shape[0] and g[2] < y1
                           for g in group)
            bx0, by0, bx1, by1 = min(box[0], x0), min(box[1], y0), max(box[2], x1), max(box[3], y1)
            if overlaps or (bx1 - bx0) * (by1 - by0) > _MERGE_SPREAD * (area + w * h):
                _draw_group(renderer, gc, group, box)
                group, area = [], 0
            else:
                box = (bx0, by0, bx1, by1)
        if not group:
            box = (x0, y0, x1, y1)
        group.append(im)
        area += w * h
    if group:
        _draw_group(renderer, gc, group, box)
    gc.restore()


def _draw_group(renderer, gc, group, box) -> None:
    if len(group) == 1:
        im, x, y = group[0]
        renderer.draw_image(gc, x, y, im)
        return
    x0, y0, x1, y1 = box
    merged = np.zeros((y1 - y0, x1 - x0, 4), np.uint8)  # rows bottom up, as the lines'
    for im, x, y in group:
        merged[y - y0 : y - y0 + im.shape[0], x - x0 : x - x0 + im.shape[1]] = im
    renderer.draw_image(gc, x0, y0, merged)


# ------------------------------------------------------------------------------------------------
# the renderer
# ------------------------------------------------------------------------------------------------
class CraneRenderer:
    """The frame of one crane at a time (the batched environment draws its cranes one after the
    other with one renderer). ``figure``: a matplotlib Figure of its own (``human`` mode: from
    pyplot); default a new Figure on an Agg canvas."""

    def __init__(self, setup, figure=None):
        from matplotlib.figure import Figure

        self.setup = setup
        p = setup.params
        self.params = p
        self.points = np.array(setup.model.geometry.points, dtype=float)  # (4, 2)
        self.bearing = np.array([p.bearing_x, 0.0])
        self.dt = setup.config.dt
        self.time_limit = setup.config.time_limit
        self.util_index = {e.name: e.start for e in OBSERVATION_LAYOUT}[UTILISATION_ENTRY]
        h, w, _ = FRAME_SHAPE
        if figure is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            figure = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
            FigureCanvasAgg(figure)
        self.fig = figure
        self._scales = None
        self._text_renderer = None
        self._own_draw = False
        self._drawn = False  # the moving artists have been placed (update) at least once
        self._build()
        self.fig.canvas.mpl_connect("draw_event", self._on_draw)

    # --- building the figure once ---------------------------------------------------------------
    def _build(self) -> None:
        from matplotlib.patches import Arc, Circle, FancyArrowPatch, Polygon, Rectangle
        from matplotlib.text import Text
        from matplotlib.transforms import IdentityTransform

        fig, p, pts = self.fig, self.params, self.points
        fig.patch.set_facecolor("white")
        self.header = fig.text(0.012, 0.962, "", fontsize=13, weight="bold", va="center")
        self.class_text = fig.text(0.40, 0.962, "", fontsize=13, weight="bold", va="center",
                                   bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.5"))
        self.worst_text = fig.text(0.985, 0.962, "", fontsize=10, va="center", ha="right", color="0.25")

        # top view of the support base ---------------------------------------------------------
        ax = self.ax_top = fig.add_axes((0.035, 0.06, 0.355, 0.845))
        xc, yc = pts[:, 0].mean(), 0.0
        half_y = max(np.abs(pts[:, 1]).max() + 3.9, 5.0)
        box_w, box_h = 0.355 * FRAME_SHAPE[1], 0.845 * FRAME_SHAPE[0]
        half_x = half_y * box_w / box_h
        ax.set_xlim(xc - half_x, xc + half_x)
        ax.set_ylim(yc - half_y, yc + half_y)
        self.view_box = np.array([[xc - half_x, -half_y], [xc + half_x, -half_y], [xc + half_x, half_y],
                                  [xc - half_x, half_y]])
        ax.set_title("top view: support base, tipping lines, centre of pressure", fontsize=10)
        ax.set_xlabel("x [m]  (front ←   → rear)", fontsize=9)
        ax.set_ylabel("y [m]  (left ↓   ↑ right)", fontsize=9)
        ax.tick_params(labelsize=8)
        ax.grid(True, color="0.92", lw=0.6)
        ax.set_axisbelow(True)
        self.contact_poly = Polygon(pts, closed=True, fc=_c(CONTACT_RGB) + (0.10,), ec="none", zorder=1)
        ax.add_patch(self.contact_poly)
        # chassis: longitudinal frame, outrigger beams, driver's cab, slewing ring
        ax.plot([p.beam_long_front_x, p.beam_long_rear_x], [0, 0], color="0.35", lw=7, solid_capstyle="butt",
                zorder=2)
        for x in np.unique(pts[:, 0]):
            ax.plot([x, x], [pts[:, 1].min(), pts[:, 1].max()], color="0.55", lw=4, zorder=2)
        ax.add_patch(Rectangle((p.driver_cab_x - 0.8, -1.2), 1.6, 2.4, fc="0.8", ec="0.4", zorder=2))
        ax.text(p.driver_cab_x, 0, "cab", ha="center", va="center", fontsize=8, zorder=3)
        ax.add_patch(Circle(self.bearing, 1.05, fc="0.9", ec="0.3", lw=1.2, zorder=3))
        # tipping lines (edges of the support polygon)
        self.edges = []
        for k in range(4):
            a, b = pts[k], pts[(k + 1) % 4]
            (ln,) = ax.plot([a[0], b[0]], [a[1], b[1]], ls="--", color=_c(TIP_LINE_RGB), lw=1.3, zorder=4)
            self.edges.append(ln)
        # supports
        self.pads, self.pad_text = [], []
        for i in range(4):
            pad = Rectangle(pts[i] - 0.32, 0.64, 0.64, fc=_c(CONTACT_RGB), ec="black", lw=1.0, zorder=6)
            ax.add_patch(pad)
            self.pads.append(pad)
            sx = 1.0 if pts[i, 0] > xc else -1.0
            sy = 1.0 if pts[i, 1] > 0 else -1.0
            at = dict(fontsize=9, ha="left" if sx > 0 else "right", va="bottom" if sy > 0 else "top", zorder=7)
            xy = (pts[i, 0] + 0.45 * sx, pts[i, 1] + 0.55 * sy)
            ax.text(*xy, f"{SUPPORT_NAMES[i]}\n", **at)
            self.pad_text.append(ax.text(*xy, "", **at))
        # upper assembly: counterweight, boom, load, goal direction, slewing arrow
        (self.cw_line,) = ax.plot([], [], color="0.15", lw=10, solid_capstyle="butt", zorder=8)
        (self.boom_line,) = ax.plot([], [], color=_c(BOOM_RGB), lw=6, solid_capstyle="butt", zorder=8)
        (self.goal_ray,) = ax.plot([], [], color=_c(GOAL_RGB), ls=":", lw=2.0, zorder=5)
        self.goal_label = ax.text(0, 0, "goal", color=_c(GOAL_RGB), fontsize=9, ha="center", va="center",
                                  zorder=9, clip_on=True)
        (self.top_load,) = ax.plot([], [], "s", color=_c(LOAD_RGB), ms=12, mec="black", zorder=9)
        self.boom_label = ax.text(0, 0, "", color="0.1", fontsize=9, ha="center", va="center", zorder=9,
                                  clip_on=True, bbox=dict(boxstyle="round,pad=0.2", fc=_c(BOOM_RGB) + (0.35,),
                                                          ec="none"))
        self.slew_arrow = FancyArrowPatch((0, 0), (1, 1), arrowstyle="-|>,head_length=8,head_width=5",
                                          connectionstyle="arc3,rad=0.4", color="0.1", lw=1.8, zorder=9,
                                          shrinkA=0, shrinkB=0)  # (shrinking bisects the path at each draw)
        ax.add_patch(self.slew_arrow)
        self.slew_text = ax.text(0.985, 0.015, "", transform=ax.transAxes, fontsize=9, ha="right", va="bottom",
                                 zorder=12, bbox=dict(boxstyle="round,pad=0.25", fc="white", ec="0.8", alpha=0.9))
        # centre of pressure and its distance from the nearest tipping line
        (self.cop_link,) = ax.plot([], [], color=_c(COP_RGB), lw=1.0, zorder=10)
        (self.cop_mark,) = ax.plot([], [], marker="X", ms=13, mfc="yellow", mec="black", mew=1.2, ls="none",
                                   zorder=11)
        self.cop_text = ax.text(0.985, 0.985, "", transform=ax.transAxes, fontsize=9.5, ha="right", va="top",
                                zorder=12, bbox=dict(boxstyle="round,pad=0.3", fc="lightyellow", ec="0.3", alpha=0.95))
        # its arrow to the centre of pressure, from the box's edge (placed in pixels by update(): an
        # annotation's arrow would be clipped to the box and shortened by bisection, at each draw)
        self.cop_arrow = FancyArrowPatch((0, 0), (1, 1), arrowstyle="->", mutation_scale=9.5, color="0.2", lw=1.0,
                                         shrinkA=0, shrinkB=0, transform=IdentityTransform(), zorder=11.9)
        ax.add_patch(self.cop_arrow)
        legend = "X  centre of pressure\n- -  tipping lines\nshaded: supports in contact"
        self.legend_text = ax.text(0.015, 0.985, legend,
                                   transform=ax.transAxes, fontsize=8, va="top", color="0.25", zorder=12,
                                   bbox=dict(boxstyle="round,pad=0.25", fc="white", ec="0.8", alpha=0.9))

        # overview inset: the whole crane, load and goal ----------------------------------------
        ov = self.ax_over = fig.add_axes((0.633, 0.695, 0.09, 0.18))
        ov.set_zorder(5)  # above the side view, into whose empty upper-right corner it goes
        ov.set_xticks([])
        ov.set_yticks([])
        ov.set_title("whole crane", fontsize=7.5, pad=2)
        ov.add_patch(Polygon(pts, closed=True, fc="0.85", ec=_c(TIP_LINE_RGB), lw=0.8))
        (self.ov_boom,) = ov.plot([], [], color=_c(BOOM_RGB), lw=2)
        (self.ov_load,) = ov.plot([], [], "s", color=_c(LOAD_RGB), ms=5)
        (self.ov_goal,) = ov.plot([], [], "x", color=_c(GOAL_RGB), ms=7, mew=2)
        (self.ov_circle,) = ov.plot([], [], color=_c(GOAL_RGB), lw=0.6, ls=":")

        # side view in the boom plane ----------------------------------------------------------
        sv = self.ax_side = fig.add_axes((0.445, 0.50, 0.28, 0.40))
        sv.set_title("side view in the boom plane", fontsize=10)
        sv.set_xlabel("distance from the slewing axis along the boom [m]", fontsize=8.5)
        sv.set_ylabel("height above the supports [m]", fontsize=8.5)
        sv.tick_params(labelsize=8)
        sv.grid(True, color="0.92", lw=0.6)
        sv.set_axisbelow(True)
        sv.axhline(0.0, color="0.4", lw=1.5)
        hb = p.bearing_height
        sv.add_patch(Rectangle((-1.4, 0.25), 2.8, hb - 0.25, fc="0.75", ec="0.4"))
        sv.add_patch(Rectangle((-1.6, hb), 3.2, 1.0, fc="0.6", ec="0.3"))
        cw = p.counterweight_x
        sv.add_patch(Rectangle((cw - 0.5, hb + p.counterweight_z - 0.5), 1.0, 1.0, fc="0.2", ec="black"))
        self.side_pads = [sv.add_patch(Rectangle((0, -0.25), 0.5, 0.25, fc=_c(CONTACT_RGB), ec="black", lw=0.6))
                          for _ in range(4)]
        (self.side_tip,) = sv.plot([], [], ls="--", color=_c(TIP_LINE_RGB), lw=1.2)
        self.side_tip_text = sv.text(0, 0, "", fontsize=8, color=_c(TIP_LINE_RGB), ha="left", va="top")
        (self.side_boom,) = sv.plot([], [], color=_c(BOOM_RGB), lw=6, solid_capstyle="round")
        (self.side_rope,) = sv.plot([], [], color="0.1", lw=1)
        (self.side_load,) = sv.plot([], [], "s", color=_c(LOAD_RGB), ms=11)
        (self.side_goal,) = sv.plot([], [], "x", color=_c(GOAL_RGB), ms=10, mew=2.5)
        dim = dict(arrowstyle="<->", mutation_scale=10, color="0.2", lw=1, shrinkA=0, shrinkB=0)  # end to end
        self.side_r = FancyArrowPatch((0, 0), (1, 0), **dim)
        self.side_h = FancyArrowPatch((0, 0), (0, 1), **dim)
        sv.add_patch(self.side_r)
        sv.add_patch(self.side_h)
        self.side_r_text = sv.text(0, 0, "", fontsize=9, ha="center", va="top")
        self.side_h_text = sv.text(0, 0, "", fontsize=9, ha="left", va="center")
        self.side_angle_text = sv.text(0.02, 0.97, "", transform=sv.transAxes, fontsize=9.5, ha="left", va="top")
        self.side_arc = Arc((0, 0), 3.0, 3.0, theta1=0.0, theta2=45.0, color="0.2", lw=1.0)
        sv.add_patch(self.side_arc)

        # text panel: operating values, episode, reward terms -----------------------------------
        # (static labels in the cached picture, values in texts of their own: fewer glyphs to draw)
        kw = dict(fontsize=9.5, family="monospace", va="baseline", ha="left")
        self.panel, self.panel2 = [], []
        for k, (a, b) in enumerate(PANEL_ROWS):
            y = 0.37 - 0.026 * k
            fig.text(0.445, y, a, **kw)
            fig.text(0.625, y, b, **kw)
            self.panel.append(fig.text(0.515, y, "", **kw))
            self.panel2.append(fig.text(0.67, y, "", **kw))

        # gauges ------------------------------------------------------------------------------
        labels = [f"{SUPPORT_NAMES[i]}" for i in range(4)]
        self.ax_force = fig.add_axes((0.845, 0.645, 0.14, 0.215))
        self.ax_xi = fig.add_axes((0.845, 0.32, 0.14, 0.215))
        for gax in (self.ax_force, self.ax_xi):
            gax.set_yticks(range(4), labels, fontsize=9)
            gax.set_ylim(3.6, -0.6)
            gax.tick_params(axis="x", labelsize=8)
            gax.grid(True, axis="x", color="0.9", lw=0.6)
            gax.set_axisbelow(True)
        self.ax_force.set_title("support force F [kN]\n(dotted: W/4, the mean share)", fontsize=9.5)
        self.ax_xi.set_title("ground deflection xi [mm]\n(red: lift-off line; tick: min so far)", fontsize=9.5)
        self.force_bars = self.ax_force.barh(range(4), np.zeros(4), height=0.6, color=_c(CONTACT_RGB))
        self.xi_bars = self.ax_xi.barh(range(4), np.zeros(4), height=0.6, color=_c(CONTACT_RGB))
        self.force_mean = self.ax_force.axvline(0, color="0.3", ls=":", lw=1.2)
        self.ax_xi.axvline(0.0, color=_c(LIFT_LINE_RGB), lw=1.8)
        (self.xi_min,) = self.ax_xi.plot([], [], "|", color="black", ms=14, mew=2)
        self.force_vals = [self.ax_force.text(0, i, "", fontsize=8.5, va="center", ha="left") for i in range(4)]
        self.xi_vals = [self.ax_xi.text(0, i, "", fontsize=8.5, va="center", ha="left") for i in range(4)]

        self.ax_tilt = fig.add_axes((0.845, 0.195, 0.14, 0.045))
        self.ax_lmi = fig.add_axes((0.845, 0.075, 0.14, 0.045))
        lmi_label = ("LMI utilisation\n(load / rated load, sector)" if self.setup.chart is not None
                     else UTILISATION_LABEL)
        for gax, label in ((self.ax_tilt, "bearing tilt\nxi4 [mrad]"), (self.ax_lmi, lmi_label)):
            gax.set_yticks([0], [label], fontsize=8.5)
            gax.set_ylim(-0.6, 0.6)
            gax.tick_params(axis="x", labelsize=8)
        self.tilt_bar = self.ax_tilt.barh([0], [0], height=0.8, color=_c(BOOM_RGB))[0]
        self.ax_tilt.axvline(0, color="0.3", lw=0.8)
        (self.tilt_max,) = self.ax_tilt.plot([], [], "|", color="black", ms=12, mew=2)
        self.tilt_val = self.ax_tilt.text(0.5, 1.15, "", transform=self.ax_tilt.transAxes, fontsize=8.5,
                                          ha="center", va="bottom")
        self.lmi_bar = self.ax_lmi.barh([0], [0], height=0.8, color=_c(LOAD_RGB))[0]
        self.ax_lmi.set_xlim(0, 150)
        self.ax_lmi.axvline(100, color=_c(LIFT_LINE_RGB), lw=1.5)
        self.ax_lmi.set_xlabel("%", fontsize=8, labelpad=0)
        self.lmi_val = self.ax_lmi.text(0.5, 1.15, "", transform=self.ax_lmi.transAxes, fontsize=8.5,
                                        ha="center", va="bottom")

        # what moves: drawn over a cached picture of the rest (blitting), axes by axes in z-order
        moving = [self.header, self.class_text, self.worst_text, self.contact_poly, *self.edges, *self.pads,
                  *self.pad_text, self.cw_line, self.boom_line, self.goal_ray, self.goal_label, self.top_load,
                  self.boom_label, self.slew_arrow, self.slew_text, self.cop_link, self.cop_mark, self.cop_arrow,
                  self.cop_text,
                  self.legend_text, *self.side_pads, self.side_tip, self.side_tip_text, self.side_boom,
                  self.side_rope, self.side_load, self.side_goal, self.side_r, self.side_h, self.side_r_text,
                  self.side_h_text, self.side_angle_text, self.side_arc, self.ov_boom, self.ov_load, self.ov_goal,
                  self.ov_circle, *self.panel, *self.panel2, *self.force_bars, *self.xi_bars, self.force_mean,
                  self.xi_min,
                  *self.force_vals, *self.xi_vals, self.tilt_bar, self.tilt_max, self.tilt_val, self.lmi_bar,
                  self.lmi_val]
        rank = {a: k for k, a in enumerate((self.ax_top, self.ax_side, self.ax_over, self.ax_force, self.ax_xi,
                                            self.ax_tilt, self.ax_lmi))}
        self._moving = sorted(moving, key=lambda a: (rank.get(a.axes, len(rank)), a.get_zorder()))
        for a in self._moving:
            a.set_animated(True)
            if isinstance(a, Text):
                _memo_layout(a)
        self._background = None
        self._backgrounds: dict = {}  # scales -> picture drawn with them

    # --- scales that follow the crane of the episode --------------------------------------------
    def _set_scales(self, ep, P, max_tilt) -> None:
        weight = ep[C.EP_WEIGHT]
        k = P[eq.P_K : eq.P_K + 4]
        frac = P[eq.P_FRAC : eq.P_FRAC + 4]
        xi_mean = float(np.max(frac * 0.25 * weight / k))  # [m] static deflection of the mean share
        tilt = _nice_ceil(max(1.3 * max_tilt, 1e-4) * 1e3)
        p = self.params
        r_max = P[eq.P_AX] + p.boom_length_max + 1.0
        z_max = P[eq.P_HB] + P[eq.P_AZ] + p.boom_length_max + 1.0
        key = (weight, xi_mean, tilt, r_max, z_max)
        if key == self._scales:
            return
        self._scales = key
        # the axes' scales changed: the picture drawn with these scales, if kept (the batched
        # environment draws cranes of several loads in turn), else none yet
        self._background = self._backgrounds.get(key)
        fmax = _nice_ceil(2.6 * 0.25 * weight / 1e3)
        self.ax_force.set_xlim(0, fmax)
        self.force_mean.set_xdata([0.25 * weight / 1e3] * 2)
        xm = xi_mean * 1e3
        self.ax_xi.set_xlim(-_nice_ceil(1.2 * xm), _nice_ceil(2.6 * xm))
        self.ax_tilt.set_xlim(-tilt, tilt)
        # equal scales in both directions: the limits follow the axes' shape in pixels
        sw, sh = _pixels(self.ax_side)
        span = max(r_max + 5.0, (z_max + 4.6) * sw / sh)
        self.ax_side.set_xlim(-5.0, span - 5.0)
        self.ax_side.set_ylim(-4.6, span * sh / sw - 4.6)
        ow, oh = _pixels(self.ax_over)
        half = max(r_max, r_max * ow / oh)
        self.ax_over.set_xlim(self.bearing[0] - half, self.bearing[0] + half)
        self.ax_over.set_ylim(-half * oh / ow, half * oh / ow)

    # --- one frame ----------------------------------------------------------------------------
    def update(self, x, u, ud, ep, P, diag, obs, out) -> None:
        """Move the artists to one crane's current state (arrays as the environments hold them)."""
        pts, b0 = self.points, self.bearing
        xi = np.empty(4)
        eq.ground_deflection.py_func(np.asarray(x[:5], dtype=float), P, xi)  # the kernels' formula, in Python
        forces = np.asarray(diag[D_FORCE : D_FORCE + 4], dtype=float)
        lifted = xi <= 0.0
        cls = int(out[C.O_CLASS])
        t = float(ep[C.EP_STEP]) * self.dt
        self._set_scales(ep, P, max(float(ep[C.EP_MAXTILT]), abs(float(x[4]))))

        # header
        self.header.set_text(f"TruckCrane/{self.setup.task}    t = {t:5.1f} s")
        name = STABILITY_NAMES[cls].replace("_", " ")
        which = ", ".join(SUPPORT_NAMES[i].split()[0] for i in range(4) if lifted[i])
        self.class_text.set_text(f"stability: {name.upper()}" + (f"  ({which} lifted)" if which else ""))
        self.class_text.set_color(_c(CLASS_RGB[cls]))
        self.class_text.get_bbox_patch().set_edgecolor(_c(CLASS_RGB[cls]))
        worst = STABILITY_NAMES[int(ep[C.EP_WORST])].replace("_", " ")
        self.worst_text.set_text(f"worst since reset: {worst}")

        # supports and the contact polygon
        contact_pts = pts[~lifted]
        self.contact_poly.set_visible(len(contact_pts) >= 3)
        if len(contact_pts) >= 3:
            self.contact_poly.set_xy(_hull(contact_pts))
        for i in range(4):
            col = _c(LIFTED_RGB if lifted[i] else CONTACT_RGB)
            self.pads[i].set_facecolor(col)
            self.side_pads[i].set_facecolor(col)
            state = f"LIFTED {-xi[i] * 1e3:.1f} mm" if lifted[i] else f"{forces[i] / 1e3:.1f} kN"
            self.pad_text[i].set_text(f"\n{state}")
            self.pad_text[i].set_color(_c(LIFTED_RGB) if lifted[i] else "black")

        # boom, counterweight, goal, slewing direction
        th1 = float(u[0])
        e = np.array([math.cos(th1), math.sin(th1)])
        R = float(radius(u, P))
        hh = float(hook_height(u, P))
        ax_pivot = float(P[eq.P_AX])
        p0, p1 = b0 + ax_pivot * e, b0 + R * e
        self.boom_line.set_data([p0[0], p1[0]], [p0[1], p1[1]])
        cw = b0 + self.params.counterweight_x * e
        self.cw_line.set_data([b0[0], cw[0]], [b0[1], cw[1]])
        inside = R < ray_exit(self.view_box, b0, e) - 0.4
        self.top_load.set_data(([p1[0]], [p1[1]]) if inside else ([], []))
        lab = b0 + min(R - 1.3, ray_exit(self.view_box, b0, e) - 1.6) * e + 0.8 * np.array([-e[1], e[0]])
        self.boom_label.set_position(lab)
        self.boom_label.set_text(f"load {float(ep[C.EP_LOAD]) / 1e3:.1f} t\nR {R:.1f} m" + ("" if inside else " →"))
        gth = float(ep[C.EP_GOAL_TH])
        g = np.array([math.cos(gth), math.sin(gth)])
        far = b0 + 30.0 * g
        self.goal_ray.set_data([b0[0] + 1.1 * g[0], far[0]], [b0[1] + 1.1 * g[1], far[1]])
        self.goal_label.set_position(b0 + 4.4 * g)
        rate = float(ud[0])
        moving = abs(rate) > 1e-3
        self.slew_arrow.set_visible(moving)
        self.slew_text.set_visible(moving)
        if moving:
            s = 1.0 if rate > 0 else -1.0
            a0, a1 = th1 + s * 0.25, th1 + s * 0.95
            r_arc = 1.7
            self.slew_arrow.set_positions(tuple(b0 + r_arc * np.array([math.cos(a0), math.sin(a0)])),
                                          tuple(b0 + r_arc * np.array([math.cos(a1), math.sin(a1)])))
            self.slew_arrow.set_connectionstyle(f"arc3,rad={0.35 * s}")
            turn = "anticlockwise" if s > 0 else "clockwise"
            self.slew_text.set_text(f"slewing {rate:+.3f} rad/s ({turn} seen from above)")

        # centre of pressure and the nearest tipping line
        cop = centre_of_pressure(pts, forces)
        if cop is None:
            self.cop_mark.set_data([], [])
            self.cop_link.set_data([], [])
            self.cop_text.set_visible(False)
            self.cop_arrow.set_visible(False)
            margin_text = "no load on the supports"
            nearest = -1
        else:
            d = edge_distances(pts, cop)
            nearest = int(np.argmin(d))
            a, bb = pts[nearest], pts[(nearest + 1) % 4]
            ab = bb - a
            foot = a + np.clip(np.dot(cop - a, ab) / np.dot(ab, ab), 0, 1) * ab
            self.cop_mark.set_data([cop[0]], [cop[1]])
            self.cop_link.set_data([cop[0], foot[0]], [cop[1], foot[1]])
            self.cop_text.set_visible(True)
            self.cop_text.set_text(f"centre of pressure: {d[nearest]:.2f} m\nfrom tipping line {EDGE_NAMES[nearest]}")
            self._point_cop_arrow(cop)
            margin_text = f"{d[nearest]:5.2f} m inside {EDGE_NAMES[nearest]}"
        for k, ln in enumerate(self.edges):
            ln.set_linewidth(3.0 if k == nearest else 1.3)
            ln.set_linestyle("-" if k == nearest else "--")

        # overview
        self.ov_boom.set_data([b0[0], p1[0]], [b0[1], p1[1]])
        self.ov_load.set_data([p1[0]], [p1[1]])
        gr = float(ep[C.EP_GOAL_R])
        gp = b0 + gr * g
        self.ov_goal.set_data([gp[0]], [gp[1]])
        ang = np.linspace(0, 2 * np.pi, 73)
        self.ov_circle.set_data(b0[0] + gr * np.cos(ang), gr * np.sin(ang))

        # side view in the boom plane
        hb = float(P[eq.P_HB])
        zt = float(tip_height(u, P))
        self.side_boom.set_data([ax_pivot, R], [hb + float(P[eq.P_AZ]), zt])
        self.side_rope.set_data([R, R], [zt, hh])
        self.side_load.set_data([R], [hh])
        self.side_goal.set_data([gr], [float(ep[C.EP_GOAL_H])])
        for i in range(4):
            ri = float(np.dot(pts[i] - b0, e))
            self.side_pads[i].set_x(ri - 0.25)
        r_tip = ray_exit(pts, b0, e)
        self.side_tip.set_data([r_tip, r_tip], [-3.0, 1.0])
        self.side_tip_text.set_position((r_tip, -3.1))
        self.side_tip_text.set_text(f"tipping line under the boom, r = {r_tip:.2f} m")
        self.side_r.set_positions((0.0, -1.2), (R, -1.2))
        self.side_r_text.set_position((R / 2, -1.4))
        self.side_r_text.set_text(f"radius R = {R:.2f} m")
        self.side_h.set_positions((R + 0.8, 0.0), (R + 0.8, hh))
        self.side_h_text.set_position((R + 1.0, hh / 2))
        self.side_h_text.set_text(f"hook\nh = {hh:.2f} m")
        self.side_arc.set_center((ax_pivot, hb + float(P[eq.P_AZ])))
        self.side_arc.theta2 = math.degrees(float(u[1]))
        self.side_angle_text.set_text(f"boom angle θ2 = {math.degrees(float(u[1])):.1f}°")

        # gauges
        for i in range(4):
            f_kn, xi_mm = forces[i] / 1e3, xi[i] * 1e3
            col = _c(LIFTED_RGB if lifted[i] else CONTACT_RGB)
            self.force_bars[i].set_width(f_kn)
            self.force_bars[i].set_color(col)
            self.xi_bars[i].set_width(xi_mm)
            self.xi_bars[i].set_color(col)
            self.force_vals[i].set_text(f" {f_kn:.1f}")
            lo, hi = self.ax_xi.get_xlim()
            self.xi_vals[i].set_position((min(max(xi_mm, 0.0), hi), i))
            self.xi_vals[i].set_text(f" {xi_mm:+.2f}" + (" LIFTED" if lifted[i] else ""))
            self.xi_vals[i].set_color(_c(LIFTED_RGB) if lifted[i] else "black")
        f_hi = self.ax_force.get_xlim()[1]
        for i in range(4):
            self.force_vals[i].set_position((min(forces[i] / 1e3, 0.72 * f_hi), i))
        lo, hi = self.ax_xi.get_xlim()
        mins = np.clip(ep[C.EP_MINXI : C.EP_MINXI + 4] * 1e3, lo, hi)
        self.xi_min.set_data(mins, np.arange(4))
        x4 = float(x[4]) * 1e3
        self.tilt_bar.set_width(x4)
        self.tilt_max.set_data([float(ep[C.EP_MAXTILT]) * 1e3 * (1 if x4 >= 0 else -1)], [0])
        self.tilt_val.set_text(f"xi4 {x4:+.2f} mrad  (tick: max {float(ep[C.EP_MAXTILT]) * 1e3:.2f})")
        if self.setup.chart is not None:  # SlewSafe: the rated chart of the current sector
            util = float(ep[C.EP_LOAD]) / max(float(self.setup.chart(u[0], u[1], u[2])), 1e-9)
        else:
            util = float(obs[self.util_index])
        self.lmi_bar.set_width(min(util, 1.5) * 100)
        self.lmi_bar.set_color(_c(OVERLOAD_RGB) if util >= 1.0 else _c(LOAD_RGB))
        self.lmi_val.set_text(f"utilisation {100 * util:.0f} %")

        # text panel
        load = float(ep[C.EP_LOAD])
        r_rewards = [float(out[j]) for j in (C.O_R_TIME, C.O_R_PROG, C.O_R_STAB, C.O_R_SUCC, C.O_REWARD)]
        left = [f"{t:7.1f} s", f"{math.degrees(th1):7.1f}°", f"{R:7.2f} m", f"{hh:7.2f} m", f"{float(u[2]):7.2f} m",
                f"{load / 1e3:7.2f} t", margin_text, "", "", f"{r_rewards[0]:+8.3f}", f"{r_rewards[2]:+8.3f}",
                f"{r_rewards[4]:+8.3f}"]
        right = [f"{self.time_limit:g} s", f"{math.degrees(gth):7.1f}°", f"{gr:7.2f} m",
                 f"{float(ep[C.EP_GOAL_H]):7.2f} m", f"{float(u[3]):7.2f} m", "", "", "", "",
                 f"{r_rewards[1]:+8.3f}", f"{r_rewards[3]:+8.3f}", ""]
        for k in range(len(PANEL_ROWS)):
            self.panel[k].set_text(left[k])
            self.panel2[k].set_text(right[k])

    def draw(self, x, u, ud, ep, P, diag, obs, out) -> None:
        """Draw one crane's state into the figure's canvas: the moving artists over the cached
        picture of the rest (drawn again only when the scales or the canvas changed)."""
        self.update(x, u, ud, ep, P, diag, obs, out)
        canvas = self.fig.canvas
        if self._background is None:
            self._own_draw = True
            try:
                canvas.draw()  # everything but the moving artists
            finally:
                self._own_draw = False
            self._background = canvas.copy_from_bbox(self.fig.bbox)
            if len(self._backgrounds) >= 8:
                self._backgrounds.clear()
            self._backgrounds[self._scales] = self._background
        else:
            canvas.restore_region(self._background)
        self._draw_moving(canvas.get_renderer())
        self._drawn = True

    def _draw_moving(self, renderer) -> None:
        if self._text_renderer is None or self._text_renderer._r is not renderer:
            self._text_renderer = GlyphTextRenderer(renderer)
        tr = self._text_renderer
        run, clip, clip_of = [], None, None  # the lines of consecutive plain texts without a box, one clip
        for a in self._moving:
            if isinstance(a, _MemoLayout) and a._bbox_patch is None:
                placed = a._glyph_images(tr)
                if placed is not None:
                    c = (id(a.clipbox), id(a._clippath)) if a.get_clip_on() else None
                    if run and c != clip:
                        _draw_images(renderer, run, clip_of)
                        run = []
                    run.extend(placed[0])
                    clip, clip_of = c, a
                    continue
            if run:
                _draw_images(renderer, run, clip_of)
                run = []
            a.draw(tr)
        if run:
            _draw_images(renderer, run, clip_of)

    def _on_draw(self, event) -> None:
        """A draw of the whole figure not asked for by :meth:`draw` (a window resized or
        uncovered): it left out the moving artists, so keep it as the new background and draw
        them over it again."""
        if self._own_draw or not self._drawn:
            return
        self._backgrounds.clear()  # (a resized window: the kept pictures are of another size)
        self._background = self._backgrounds[self._scales] = event.canvas.copy_from_bbox(self.fig.bbox)
        self._draw_moving(event.renderer)

    def _point_cop_arrow(self, cop) -> None:
        """The arrow from the centre of pressure's text box to the point, in pixels: from where the
        line from the box's centre leaves the box (2 pt out) to 8 pt short of the point."""
        ppt = self.fig.dpi / 72.0  # pixels per point
        box = self.cop_text.get_window_extent(self._layout_renderer())
        pad = 0.3 * self.cop_text.get_fontsize() * ppt  # the box style's pad
        centre = np.array([(box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2])
        half = np.array([box.width / 2 + pad, box.height / 2 + pad])
        tip = self.ax_top.transData.transform(cop)
        d = tip - centre
        length = float(np.hypot(*d))
        with np.errstate(divide="ignore"):
            out = float(np.min(half / np.abs(d))) * length + 2.0 * ppt  # [px] from the centre
        end = length - 8.0 * ppt
        self.cop_arrow.set_visible(end > out)
        if end > out:
            u = d / length
            self.cop_arrow.set_positions(tuple(centre + out * u), tuple(centre + end * u))

    def _layout_renderer(self):
        """The renderer texts are measured with (the one they are drawn through)."""
        renderer = self.fig.canvas.get_renderer()
        if self._text_renderer is None or self._text_renderer._r is not renderer:
            self._text_renderer = GlyphTextRenderer(renderer)
        return self._text_renderer

    def frame(self, x, u, ud, ep, P, diag, obs, out) -> np.ndarray:
        """The (720, 1280, 3) uint8 RGB frame of one crane (see :data:`FRAME_SHAPE`)."""
        self.draw(x, u, ud, ep, P, diag, obs, out)
        return self.pixels()

    def pixels(self) -> np.ndarray:
        """The canvas as it is: (height, width, 3) uint8 RGB (:data:`FRAME_SHAPE` unless a window
        was resized)."""
        rgba = np.asarray(self.fig.canvas.buffer_rgba())
        h, w, _ = rgba.shape
        # the first three bytes of each pixel as one 3-byte item: one copy loop over the pixels
        # (half the time of numpy's copy of rgba[..., :3], which loops over the channels too)
        rgb = np.ascontiguousarray(rgba.reshape(-1).view(_RGB_OF_RGBA)["rgb"])
        return rgb.view(np.uint8).reshape(h, w, 3)

    def close(self) -> None:
        self.fig.clear()


# ------------------------------------------------------------------------------------------------
# render_mode="human"
# ------------------------------------------------------------------------------------------------
def check_display() -> None:
    """Raise :class:`NoDisplayError` (one line) unless a window can be opened."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise NoDisplayError("render_mode='human' needs a display, but neither DISPLAY nor WAYLAND_DISPLAY is "
                             "set; use render_mode='rgb_array' (frames, e.g. for gymnasium.wrappers.RecordVideo)")
    import matplotlib
    import matplotlib.pyplot as plt

    backend = plt.get_backend().lower()
    try:
        from matplotlib.backends import BackendFilter, backend_registry

        non_interactive = set(backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE))
    except ImportError:  # matplotlib < 3.9
        non_interactive = set(matplotlib.rcsetup.non_interactive_bk)
    if backend in {b.lower() for b in non_interactive}:
        raise NoDisplayError(f"render_mode='human' needs an interactive matplotlib backend, but the backend is "
                             f"{backend!r} (set MPLBACKEND, e.g. to TkAgg or QtAgg); or use render_mode='rgb_array'")


class HumanViewer:
    """The crane in a matplotlib window, at most ``fps`` frames a second (render_mode="human").

    The :class:`CraneRenderer` draws into the window's own (Agg) canvas, the same pixels as
    ``rgb_array``, and the window is updated with ``canvas.blit`` (matplotlib's blitting: only
    the buffer is handed to the window, no figure is drawn again); between frames the window's
    events are handled and the rest of ``1 / fps`` is waited out, as Gymnasium's classic-control
    environments do with ``clock.tick(fps)`` (when a frame takes longer, it runs as fast as it
    can draw). Any interactive Agg backend works (TkAgg when tkinter is there, QtAgg, GTK...)."""

    def __init__(self, setup, fps: float):
        check_display()
        import matplotlib.pyplot as plt

        self._plt = plt
        h, w, _ = FRAME_SHAPE
        self.fig = plt.figure(figsize=(w / DPI, h / DPI), dpi=DPI)
        self.renderer = CraneRenderer(setup, figure=self.fig)
        self.period = 1.0 / fps
        self.idle = 0.0  # [s] waited after the last frame (the pace's slack; 0 when behind)
        self._due = None  # perf_counter time the next frame is due
        plt.show(block=False)

    def show(self, x, u, ud, ep, P, diag, obs, out) -> None:
        self.renderer.draw(x, u, ud, ep, P, diag, obs, out)
        canvas = self.fig.canvas
        canvas.blit(self.fig.bbox)
        self.idle = 0.0 if self._due is None else max(self._due - time.perf_counter(), 0.0)
        canvas.start_event_loop(max(self.idle, 1e-3))  # handles the window's events, keeps the pace
        now = time.perf_counter()
        # the next frame is due a period after this one was: a late wake-up of the event loop is
        # taken off the next wait (the pace holds on average); when behind by a period, start anew
        behind = self._due is None or now > self._due + self.period
        self._due = now + self.period if behind else self._due + self.period

    def pixels(self) -> np.ndarray:
        """What the window shows: (height, width, 3) uint8 RGB."""
        return self.renderer.pixels()

    def close(self) -> None:
        self._plt.close(self.fig)  # (the figure is the window's: not cleared, closed)
