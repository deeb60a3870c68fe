"""``render_mode="human"``: the frame in a matplotlib window (:class:`HumanViewer`) and the check
that one can be opened (:func:`check_display`)."""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from .figure import DPI, FRAME_SHAPE, CraneRenderer


class NoDisplayError(RuntimeError):
    """render_mode='human' without a display or an interactive matplotlib backend."""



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

    def __init__(self, setup, fps: float, title: str | None = None):
        check_display()
        import matplotlib.pyplot as plt

        self._plt = plt
        h, w, _ = FRAME_SHAPE
        self.fig = plt.figure(figsize=(w / DPI, h / DPI), dpi=DPI)
        self.renderer = CraneRenderer(setup, figure=self.fig, title=title)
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
