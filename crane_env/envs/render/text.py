"""The moving texts of a frame: matplotlib's public path, or a fast path through its internals.

This is the one module of the renderer that touches matplotlib's private API. A frame shows some
650 glyphs in 50 texts, most of them changing from frame to frame, and matplotlib rasterises every
glyph anew on each draw (about 0.1-0.5 ms a glyph here): with plain ``Text.draw`` the text is most
of a frame's cost (``benchmarks/bench_render.py --fallback`` times both paths).

* **Fast path** (:data:`FAST_TEXT_VERSIONS`, checked by :func:`fast_text_available`): the moving
  texts are drawn through :class:`GlyphTextRenderer`, which puts each line together from glyph
  images that Agg drew once (:class:`GlyphCache`; kerning and glyph boxes from
  ``matplotlib.ft2font`` through ``font_manager.get_font``): within a pixel of Agg's own text
  (``tests/test_render.py``). Their layout is matplotlib's (the private ``Text._get_layout``'s
  arithmetic on the glyph cache's metrics, kept per content: :class:`_MemoLayout`, which
  overrides ``_get_layout`` and reads the text's private alignment attributes), and what
  ``Text.draw`` would do with it is done in fewer steps: the lines of consecutive texts that do
  not overlap go to the canvas as one image (:func:`_draw_images`).
* **Public path** (any other matplotlib, a private attribute missing, or a layout that differs
  from matplotlib's own on a probe text: :func:`fast_text_available`): plain ``Text`` artists
  drawn with ``Artist.draw`` on the canvas's renderer. The same picture, the text as Agg draws it
  (the frame differs from the fast path's by the glyphs' sub-pixel rounding only:
  ``tests/test_render.py`` states the tolerance); a frame is slower.

The fast path was checked on matplotlib 3.11 (:data:`FAST_TEXT_VERSIONS`); the public path on
the whole range of ``pyproject.toml``.
"""

from __future__ import annotations

import functools
import math

import numpy as np

#: matplotlib versions (major, minor) the fast path was checked on: ``_MemoLayout._plain_layout``
#: reproduces their ``Text._get_layout`` (``tests/test_render.py`` compares them number for number)
#: and the glyph cache their Agg text; with another version the moving texts take the public path
FAST_TEXT_VERSIONS = frozenset({(3, 11)})


def _version_checked() -> bool:
    import matplotlib

    parts = matplotlib.__version__.split(".")
    try:
        return (int(parts[0]), int(parts[1])) in FAST_TEXT_VERSIONS
    except (IndexError, ValueError):
        return False


def fast_text_available() -> bool:
    """Whether the moving texts can take the fast path here: the installed matplotlib is one of
    :data:`FAST_TEXT_VERSIONS`, has the private attributes the fast path uses, and lays out probe
    texts (multi-line, every alignment the frame uses) through :class:`_MemoLayout` exactly as its
    own ``Text._get_layout`` does."""
    return _version_checked() and _probe()


@functools.cache
def _probe() -> bool:
    try:
        from matplotlib import ft2font  # noqa: F401  (kerning: GlyphCache.kerning)
        from matplotlib.backends.backend_agg import FigureCanvasAgg, get_hinting_flag  # noqa: F401
        from matplotlib.figure import Figure
        from matplotlib.font_manager import fontManager, get_font  # noqa: F401
        from matplotlib.text import Text

        for name in ("_get_layout", "_get_multialignment", "_ha_for_angle", "_va_for_angle", "_set_gc_clip"):
            if not callable(getattr(Text, name, None)):
                return False
        if not callable(getattr(fontManager, "_find_fonts_by_props", None)):
            return False
        fig = Figure(figsize=(3, 1), dpi=100)
        canvas = FigureCanvasAgg(fig)
        renderer = GlyphTextRenderer(canvas.get_renderer())
        for kw in (dict(ha="right", va="top", ma="left", linespacing="normal"),
                   dict(ha="center", va="center_baseline", ma="center", linespacing=1.2, family="monospace"),
                   dict(ha="left", va="baseline", ma="right", linespacing=1.5, weight="bold")):
            t = fig.text(0.5, 0.5, "probe 12.5 kN\nof the layout: S1-S2", fontsize=9.5, **kw)
            _memo_layout(t)
            key = t._layout_key(renderer)
            if not t._plain(key):
                return False
            ours = t._plain_layout(renderer, key[1])
            theirs = Text._get_layout(t, renderer)
            if ours is None or ours[0].bounds != theirs[0].bounds or ours[1:] != theirs[1:]:
                return False
    except Exception:  # a changed internal: the public path
        return False
    return True


class ArtistDrawer:
    """How a :class:`~crane_env.envs.render.figure.CraneRenderer` draws its moving artists over the
    cached background, its texts on the fast path (``fast=True``) or the public one."""

    def __init__(self, fast: bool):
        self.fast = bool(fast)
        self._glyph_renderer = None

    def prepare(self, artist) -> None:
        """Make a moving artist ready to be drawn (the fast path: texts keep their layouts)."""
        from matplotlib.text import Text

        if self.fast and isinstance(artist, Text):
            _memo_layout(artist)

    def renderer(self, renderer):
        """The renderer texts are measured and drawn through, for the canvas's ``renderer``."""
        if not self.fast:
            return renderer
        if self._glyph_renderer is None or self._glyph_renderer._r is not renderer:
            self._glyph_renderer = GlyphTextRenderer(renderer)
        return self._glyph_renderer

    def draw(self, renderer, artists) -> None:
        """Draw ``artists`` in order onto the canvas of ``renderer``."""
        if not self.fast:
            for a in artists:
                a.draw(renderer)
            return
        tr = self.renderer(renderer)
        run, clip, clip_of = [], None, None  # the lines of consecutive plain texts without a box, one clip
        for a in artists:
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
            if isinstance(renderer, GlyphTextRenderer) and self._plain(key):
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
        """``Text._get_layout`` (the matplotlib of :data:`FAST_TEXT_VERSIONS`) of a horizontal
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

