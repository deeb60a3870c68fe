"""The frame: :class:`CraneRenderer` builds the figure once and moves its artists to each state.

The figure, its axes, scales, labels and everything else that does not move are built and drawn
once per renderer (again only when an episode's scales change) and kept as the background; a frame
sets the data of the existing moving artists (``set_data``, ``set_xy``, ``set_text``...), restores
the background and draws only them over it (matplotlib's blitting: ``copy_from_bbox``,
``restore_region``, ``draw_artist``). Their texts are drawn by :mod:`.text` (fast path or
matplotlib's public one). The window of ``human`` (:mod:`.window`) draws the same way into its own
canvas.
"""

from __future__ import annotations

import math

import numpy as np

from crane_env.physics import equations as eq
from crane_env.physics.equations import N_X
from crane_env.physics.integrators import D_FORCE
from crane_env.physics.kinematics import hook_height, radius, tip_height
from crane_env.physics.stability import STABILITY_NAMES

from .. import core as C
from ..observation import OBSERVATION_LAYOUT
from .geometry import centre_of_pressure, edge_distances, hull, nice_ceil, ray_exit
from .text import ArtistDrawer, fast_text_available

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


def _pixels(ax) -> tuple[float, float]:
    """Width and height of an axes box [pixels of the frame]."""
    pos = ax.get_position()
    return pos.width * FRAME_SHAPE[1], pos.height * FRAME_SHAPE[0]


#: the registered id of each task (the title of a frame whose environment was not made by id)
def _label_axes(ax, title: str, xlabel: str, ylabel: str, size: float) -> None:
    """Title, axis labels (font ``size``), small ticks and a light grid behind the drawing."""
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel, fontsize=size)
    ax.set_ylabel(ylabel, fontsize=size)
    ax.tick_params(labelsize=8)
    ax.grid(True, color="0.92", lw=0.6)
    ax.set_axisbelow(True)


def default_title(task: str) -> str:
    """The title of a frame of ``task``: its registered step-level id (``TruckCrane/SlewSafe-v0``)."""
    from ..registry import TASKS

    return TASKS[task].env_id if task in TASKS else f"TruckCrane/{task}"


# ------------------------------------------------------------------------------------------------
# the renderer
# ------------------------------------------------------------------------------------------------
class CraneRenderer:
    """The frame of one crane at a time (the batched environment draws its cranes one after the
    other with one renderer). ``figure``: a matplotlib Figure of its own (``human`` mode: from
    pyplot); default a new Figure on an Agg canvas. ``title``: what the header shows before the
    time, the environment's id (``env.spec.id``; default the task's registered id:
    :func:`default_title`). ``fast_text``: whether the moving texts take :mod:`.text`'s fast path
    (default where :func:`~crane_env.envs.render.text.fast_text_available`; False: matplotlib's
    public path, the same picture, slower); :attr:`fast_text` says which is used."""

    def __init__(self, setup, figure=None, title: str | None = None, fast_text: bool | None = None):
        from matplotlib.figure import Figure

        available = fast_text_available()
        if fast_text and not available:
            raise ValueError("fast_text=True: this matplotlib cannot take the fast text path "
                             "(crane_env.envs.render.text.FAST_TEXT_VERSIONS); allowed: None or False")
        if title is not None and not isinstance(title, str):
            raise TypeError(f"title = {title!r}; allowed: a str or None (the task's registered id)")
        #: whether the moving texts are drawn on the fast path (see :mod:`crane_env.envs.render.text`)
        self.fast_text = available if fast_text is None else bool(fast_text)
        self.title = default_title(setup.task) if title is None else title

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
        self._drawer = ArtistDrawer(self.fast_text)
        self._own_draw = False
        self._drawn = False  # the moving artists have been placed (update) at least once
        self._build()
        self.fig.canvas.mpl_connect("draw_event", self._on_draw)

    # --- building the figure once ---------------------------------------------------------------
    def _build(self) -> None:
        from matplotlib.patches import Arc, Circle, FancyArrowPatch, Polygon, Rectangle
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
        _label_axes(ax, "top view: support base, tipping lines, centre of pressure", "x [m]  (front ←   → rear)",
                    "y [m]  (left ↓   ↑ right)", 9)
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
        _label_axes(sv, "side view in the boom plane", "distance from the slewing axis along the boom [m]",
                    "height above the supports [m]", 8.5)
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
            self._drawer.prepare(a)
        self._background = None
        self._backgrounds: dict = {}  # scales -> picture drawn with them

    # --- scales that follow the crane of the episode --------------------------------------------
    def _set_scales(self, ep, P, max_tilt) -> None:
        weight = ep[C.EP_WEIGHT]
        k = P[eq.P_K : eq.P_K + 4]
        frac = P[eq.P_FRAC : eq.P_FRAC + 4]
        xi_mean = float(np.max(frac * 0.25 * weight / k))  # [m] static deflection of the mean share
        tilt = nice_ceil(max(1.3 * max_tilt, 1e-4) * 1e3)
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
        fmax = nice_ceil(2.6 * 0.25 * weight / 1e3)
        self.ax_force.set_xlim(0, fmax)
        self.force_mean.set_xdata([0.25 * weight / 1e3] * 2)
        xm = xi_mean * 1e3
        self.ax_xi.set_xlim(-nice_ceil(1.2 * xm), nice_ceil(2.6 * xm))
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
        self.header.set_text(f"{self.title}    t = {t:5.1f} s")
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
            self.contact_poly.set_xy(hull(contact_pts))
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
        load = p1
        if x.shape[0] > N_X and (x[N_X] != 0.0 or x[N_X + 1] != 0.0):
            # the load swinging on its rope (load_sway): out along the boom by -L sin(phi_r), ahead along
            # the slew by L sin(phi_t) cos(phi_r)
            rope, phi_t, phi_r = float(u[3]), float(x[N_X]), float(x[N_X + 1])
            load = p1 - rope * math.sin(phi_r) * e + rope * math.sin(phi_t) * math.cos(phi_r) * np.array([-e[1], e[0]])
        self.top_load.set_data(([load[0]], [load[1]]) if inside else ([], []))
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
        cop = cop if np.all(np.isfinite(cop)) else None  # off the ground: nothing to draw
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
        self.ov_load.set_data([load[0]], [load[1]])
        gr = float(ep[C.EP_GOAL_R])
        gp = b0 + gr * g
        self.ov_goal.set_data([gp[0]], [gp[1]])
        ang = np.linspace(0, 2 * np.pi, 73)
        self.ov_circle.set_data(b0[0] + gr * np.cos(ang), gr * np.sin(ang))

        # side view in the boom plane
        hb = float(P[eq.P_HB])
        zt = float(tip_height(u, P))
        self.side_boom.set_data([ax_pivot, R], [hb + float(P[eq.P_AZ]), zt])
        r_load, z_load = R, hh
        if x.shape[0] > N_X and (x[N_X] != 0.0 or x[N_X + 1] != 0.0):
            # the load swinging on its rope (load_sway): its radial offset and height in the boom plane
            rope = float(u[3])
            r_load = R - rope * math.sin(float(x[N_X + 1]))
            z_load = zt - rope * math.cos(float(x[N_X])) * math.cos(float(x[N_X + 1]))
        self.side_rope.set_data([R, r_load], [zt, z_load])
        self.side_load.set_data([r_load], [z_load])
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
        self._drawer.draw(renderer, self._moving)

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
        return self._drawer.renderer(self.fig.canvas.get_renderer())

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

