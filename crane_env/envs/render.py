"""Frames of the crane: top view and side view, supports coloured by contact state (numpy only).

Left panel: top view seen from above (x, to the rear, points right; y, the truck's right, points
up): outrigger rectangle, chassis frame, slewing bearing, boom, load and the goal (cross). Right
panel: side view (x-z plane): ground, supports, boom, rope and load. Supports are green in contact
and red when lifted; the strip below shows xi0..xi3 as bars (up = contact) and the bearing tilt xi4.
"""

from __future__ import annotations

import math

import numpy as np

from crane_env.physics import equations as eq
from crane_env.physics.kinematics import radius, tip_height

from . import core as C

W_PANEL = 360
H_PANEL = 360
H_STRIP = 100
BG = (245, 245, 240)
GREY = (120, 120, 120)
DARK = (40, 40, 40)
BOOM = (230, 160, 20)
LOAD = (40, 90, 200)
GOAL = (160, 40, 160)
GREEN = (30, 160, 60)
RED = (210, 40, 40)
VIEW_HALF = 22.0  # m shown either side of the slewing axis


def _seg(img, p0, p1, color, width=2.0):
    """Draw a thick segment between pixel coordinates p0, p1 (x, y)."""
    h, w, _ = img.shape
    x0, y0 = p0
    x1, y1 = p1
    r = width / 2.0 + 0.5
    xa, xb = int(max(min(x0, x1) - r, 0)), int(min(max(x0, x1) + r + 1, w))
    ya, yb = int(max(min(y0, y1) - r, 0)), int(min(max(y0, y1) + r + 1, h))
    if xa >= xb or ya >= yb:
        return
    yy, xx = np.mgrid[ya:yb, xa:xb]
    dx, dy = x1 - x0, y1 - y0
    L2 = dx * dx + dy * dy
    t = np.zeros_like(xx, dtype=float) if L2 == 0 else np.clip(((xx - x0) * dx + (yy - y0) * dy) / L2, 0, 1)
    d2 = (xx - x0 - t * dx) ** 2 + (yy - y0 - t * dy) ** 2
    img[ya:yb, xa:xb][d2 <= (width / 2.0) ** 2 + 0.25] = color


def _disk(img, c, radius, color):
    h, w, _ = img.shape
    x, y = c
    xa, xb = int(max(x - radius - 1, 0)), int(min(x + radius + 2, w))
    ya, yb = int(max(y - radius - 1, 0)), int(min(y + radius + 2, h))
    if xa >= xb or ya >= yb:
        return
    yy, xx = np.mgrid[ya:yb, xa:xb]
    img[ya:yb, xa:xb][(xx - x) ** 2 + (yy - y) ** 2 <= radius * radius] = color


def _rect(img, xa, ya, xb, yb, color):
    h, w, _ = img.shape
    xa, xb = int(max(min(xa, xb), 0)), int(min(max(xa, xb), w))
    ya, yb = int(max(min(ya, yb), 0)), int(min(max(ya, yb), h))
    if xa < xb and ya < yb:
        img[ya:yb, xa:xb] = color


def render_frame(setup, x, u, ep, P, diag) -> np.ndarray:
    """(H_PANEL + H_STRIP, 2 W_PANEL, 3) uint8 frame of one crane's current state."""
    p = setup.params
    img = np.empty((H_PANEL + H_STRIP, 2 * W_PANEL, 3), dtype=np.uint8)
    img[:] = BG
    s = W_PANEL / (2 * VIEW_HALF)  # px per m
    xb = p.bearing_x
    xi = np.zeros(4)
    eq.ground_deflection(np.ascontiguousarray(x[:5]), P, xi)
    colors = [GREEN if v > 0 else RED for v in xi]
    pts = setup.model.geometry.points
    th1, e2 = u[0], u[3]
    R = radius(u, P)
    ax = P[eq.P_AX]
    tip_z = tip_height(u, P)
    load_r = 3.0 + 5.0 * min(ep[C.EP_LOAD] / 10000.0, 1.0) ** 0.5

    # --- top view ---------------------------------------------------------------------------
    def top(px, py):
        return (W_PANEL / 2 + (px - xb) * s, H_PANEL / 2 - py * s)

    order = (0, 1, 2, 3, 0)
    for a, b in zip(order[:-1], order[1:], strict=True):
        _seg(img, top(*pts[a]), top(*pts[b]), GREY, 1.5)
    _seg(img, top(p.beam_long_front_x, 0.0), top(p.beam_long_rear_x, 0.0), DARK, 5.0)
    _rect(img, *top(p.driver_cab_x - 0.8, 1.1), *top(p.driver_cab_x + 0.8, -1.1), GREY)
    _disk(img, top(xb, 0.0), 1.2 * s, DARK)
    c1, s1 = math.cos(th1), math.sin(th1)
    _seg(img, top(xb + p.counterweight_x * c1, p.counterweight_x * s1), top(xb, 0.0), DARK, 6.0)
    _seg(img, top(xb + ax * c1, ax * s1), top(xb + R * c1, R * s1), BOOM, 4.0)
    gth = ep[C.EP_GOAL_TH]
    gx, gy = top(xb + ep[C.EP_GOAL_R] * math.cos(gth), ep[C.EP_GOAL_R] * math.sin(gth))
    _seg(img, (gx - 6, gy - 6), (gx + 6, gy + 6), GOAL, 2.0)
    _seg(img, (gx - 6, gy + 6), (gx + 6, gy - 6), GOAL, 2.0)
    _disk(img, top(xb + R * c1, R * s1), load_r, LOAD)
    for i in range(4):
        _disk(img, top(*pts[i]), 6, colors[i])

    # --- side view (x-z) ----------------------------------------------------------------------
    z0 = H_PANEL - 40

    def side(px, pz):
        return (W_PANEL + W_PANEL / 2 + (px - xb) * s, z0 - pz * s)

    _seg(img, (W_PANEL, z0 + 4), (2 * W_PANEL, z0 + 4), GREY, 2.0)
    _seg(img, side(p.beam_long_front_x, 0.6), side(p.beam_long_rear_x, 0.6), DARK, 6.0)
    hb = P[eq.P_HB]
    _rect(img, *side(xb - 1.5, hb), *side(xb + 1.5, hb + 1.2), GREY)
    bx0 = xb + ax * c1
    _seg(img, side(bx0, hb + P[eq.P_AZ]), side(xb + R * c1, tip_z), BOOM, 4.0)
    _seg(img, side(xb + R * c1, tip_z), side(xb + R * c1, tip_z - e2), DARK, 1.0)
    _disk(img, side(xb + R * c1, tip_z - e2), load_r, LOAD)
    for i, off in enumerate((3, -3, 3, -3)):
        px, _ = side(pts[i][0], 0.0)
        _rect(img, px - 5 + off, z0 - 6, px + 5 + off, z0 + 4, colors[i])

    # --- strip: xi0..xi3 and xi4 ------------------------------------------------------------------
    mid = H_PANEL + H_STRIP // 2
    _seg(img, (0, mid), (2 * W_PANEL, mid), GREY, 1.0)
    for i in range(4):
        hgt = float(np.clip(xi[i] / C.XI_SCALE, -1.0, 1.0)) * (H_STRIP / 2 - 6)
        cx = 60 + 110 * i
        _rect(img, cx - 15, mid, cx + 15, mid - hgt, colors[i])
    tilt = float(np.clip(x[4] / C.TILT_SCALE, -2.0, 2.0)) * (H_STRIP / 4 - 3)
    _rect(img, 560, mid, 600, mid - tilt, BOOM)
    return img


class HumanViewer:
    """A matplotlib window showing the frames (render_mode="human")."""

    def __init__(self, fps: int):
        import matplotlib.pyplot as plt

        self._plt = plt
        plt.ion()
        self.fig, self.ax = plt.subplots(figsize=(9, 5.5))
        self.ax.set_axis_off()
        self.im = None
        self.pause = 1.0 / fps

    def show(self, frame: np.ndarray) -> None:
        if self.im is None:
            self.im = self.ax.imshow(frame)
        else:
            self.im.set_data(frame)
        self._plt.pause(self.pause)

    def close(self) -> None:
        self._plt.close(self.fig)
