"""The rendered frames (crane_env/envs/render/) and the videos of evaluated episodes (agents/video.py)."""

from __future__ import annotations

import math
import sys
import types

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs import render as R
from crane_env.envs.render import text as RT
from crane_env.envs.render import window as RW

ENV = "TruckCrane/Slew-v0"
# slew over the weak front-left sector with the boom luffed down and telescoped out (as test_envs.py)
TIP_OPTIONS = {"utilisation": 0.7, "boom_angle": math.radians(60.0), "boom_length": 12.0,
               "start_angle": math.radians(135.0), "goal_angle": math.radians(145.0)}
TIP_ACTION = np.array([0.0, -1.0, 1.0, 0.0], dtype=np.float32)
SLEW = np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32)


def pixel(renderer, ax, xy) -> np.ndarray:
    """(row, col) of a data point of ``ax`` in the frame."""
    x, y = ax.transData.transform(xy)
    return np.array([R.FRAME_SHAPE[0] - 1 - int(round(y)), int(round(x))])


def pad_colour_share(frame, rend, i, rgb) -> float:
    """Share of the pixels of support i's pad (top view) that have exactly colour rgb."""
    (r0, c0), (r1, c1) = (pixel(rend, rend.ax_top, rend.points[i] + d) for d in (0.28, -0.28))
    box = frame[min(r0, r1):max(r0, r1), min(c0, c1):max(c0, c1)]
    return float(np.all(box == np.array(rgb, np.uint8), axis=-1).mean())


def region(renderer, ax) -> tuple[slice, slice]:
    box = ax.get_window_extent()
    h = R.FRAME_SHAPE[0]
    return slice(int(h - box.y1), int(h - box.y0)), slice(int(box.x0), int(box.x1))


def test_frame_shape_dtype_determinism_and_motion():
    env = gym.make(ENV, render_mode="rgb_array")
    env.reset(seed=0)
    f0 = env.render()
    assert f0.shape == R.FRAME_SHAPE == (720, 1280, 3) and f0.dtype == np.uint8
    assert np.array_equal(env.render(), f0)  # the same state, the same frame
    for _ in range(15):
        env.step(SLEW)
    f1 = env.render()
    assert f1.shape == R.FRAME_SHAPE and f1.dtype == np.uint8
    rend = env.unwrapped._renderer
    for ax in (rend.ax_top, rend.ax_side, rend.ax_force):  # the boom turned, the loads moved
        rows, cols = region(rend, ax)
        assert (f0[rows, cols] != f1[rows, cols]).any(axis=-1).sum() > 200
    env.close()


def test_supports_are_coloured_by_contact_and_the_lifted_one_is_named():
    env = gym.make(ENV, render_mode="rgb_array")
    env.reset(seed=0, options=TIP_OPTIONS)
    base = env.unwrapped
    frame = env.render()
    rend = base._renderer
    for i in range(4):  # (the boom may pass over a pad and hide most of it)
        assert pad_colour_share(frame, rend, i, R.CONTACT_RGB) > 0.1
    assert not np.all(frame == np.array(R.LIFTED_RGB, np.uint8), axis=-1).any()
    for _ in range(400):
        obs, _, term, _, info = env.step(TIP_ACTION)
        xi = base.decode_observation(obs)["xi"]
        if (xi <= 0).any() or term:
            break
    lifted = xi <= 0
    assert lifted.any()
    frame = env.render()
    for i in range(4):
        want, other = (R.LIFTED_RGB, R.CONTACT_RGB) if lifted[i] else (R.CONTACT_RGB, R.LIFTED_RGB)
        assert pad_colour_share(frame, rend, i, want) > 0.1 and pad_colour_share(frame, rend, i, other) == 0
    name = R.SUPPORT_NAMES[int(np.flatnonzero(lifted)[0])].split()[0]
    assert f"{name}" in rend.class_text.get_text() and "lifted" in rend.class_text.get_text()
    assert info["stability"].replace("_", " ").upper() in rend.class_text.get_text()
    env.close()


def test_centre_of_pressure_and_tipping_lines_by_value():
    hx, b = 2.0, 3.0
    # S0 rear left, S1 front left, S2 front right, S3 rear right (x rear, y right)
    pts = np.array([[hx, -b], [-hx, -b], [-hx, b], [hx, b]])
    assert np.allclose(R.centre_of_pressure(pts, [1.0, 1.0, 1.0, 1.0]), [0.0, 0.0])
    assert np.allclose(R.edge_distances(pts, [0.0, 0.0]), [b, hx, b, hx])
    # all the load on the right supports: on the right edge S2-S3, 0 m from it
    cop = R.centre_of_pressure(pts, [0.0, 0.0, 5.0, 5.0])
    assert np.allclose(cop, [0.0, b])
    assert np.allclose(R.edge_distances(pts, cop), [2 * b, hx, 0.0, hx])
    # 3:1 between S1 and S2: a quarter of the way from S1; beyond a line the distance is negative
    assert np.allclose(R.centre_of_pressure(pts, [0.0, 3.0, 1.0, 0.0]), [-hx, -b / 2])
    assert R.edge_distances(pts, [0.0, b + 0.5])[2] == pytest.approx(-0.5)
    assert np.isnan(R.centre_of_pressure(pts, np.zeros(4))).all()
    # the tipping line under the boom: from the centre straight to the rear and to a corner
    assert R.ray_exit(pts, [0.0, 0.0], [1.0, 0.0]) == pytest.approx(hx)
    d = np.array([hx, b]) / math.hypot(hx, b)
    assert R.ray_exit(pts, [0.0, 0.0], d) == pytest.approx(math.hypot(hx, b))


def test_rendering_never_changes_the_simulation():
    actions = [SLEW] * 6 + [np.array([1.0, -0.5, 0.6, -0.3], np.float32)] * 6
    runs = []
    for mode in (None, "rgb_array"):
        env = gym.make(ENV, render_mode=mode)
        obs, info = env.reset(seed=3)
        trace = [obs]
        if mode:
            env.render()
        for a in actions:
            obs, r, term, trunc, info = env.step(a)
            trace += [obs, np.array([r, term, trunc]), info["support_forces"], info["min_xi"]]
            if mode:
                env.render()
        trace += [env.unwrapped.state, *env.unwrapped.operating_values]
        runs.append(trace)
        env.close()
    assert all(np.array_equal(a, b) for a, b in zip(*runs, strict=True))


def test_without_a_render_mode_nothing_is_drawn(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a renderer was built without a render_mode")

    monkeypatch.setattr(R.CraneRenderer, "__init__", refuse)
    env = gym.make(ENV)
    env.reset(seed=0)
    for _ in range(3):
        env.step(SLEW)
    assert env.unwrapped._renderer is None and env.unwrapped._viewer is None
    env.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="DISPLAY is how Linux finds a display")
def test_human_mode_without_a_display_is_a_one_line_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make(ENV, render_mode="human")
    with pytest.raises(R.NoDisplayError) as e:
        env.reset(seed=0)
    msg = str(e.value)
    assert "\n" not in msg and "display" in msg and "rgb_array" in msg
    env.close()


def test_the_batched_env_renders_its_first_cranes():
    vec = gym.make_vec(ENV, num_envs=3, render_mode="rgb_array", render_envs=2)
    vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 2
    assert all(f.shape == R.FRAME_SHAPE and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[1])  # two cranes with their own loads and goals
    again = vec.render()  # each crane's scales again: its kept background, the same pixels
    assert all(np.array_equal(a, b) for a, b in zip(frames, again, strict=True))
    vec.close()


def frames_of(n: int) -> list[np.ndarray]:
    env = gym.make(ENV, render_mode="rgb_array")
    env.reset(seed=1)
    out = [env.render()]
    for _ in range(n - 1):
        for _ in range(5):
            env.step(SLEW)
        out.append(env.render())
    env.close()
    return out


def test_videos_are_written_whole_and_read_back(tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    from PIL import Image

    from agents.video import VideoWriter

    frames = frames_of(4)
    w = VideoWriter(tmp_path / "clip", fps=10)
    for f in frames:
        w.append(f)
    path = w.close()
    assert path.name == "clip.mp4" and [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    assert tuple(meta["size"]) == (1280, 720) and meta["fps"] == 10
    back = [np.frombuffer(b, np.uint8).reshape(720, 1280, 3) for b in reader]
    assert len(back) == 4
    for a, b in zip(frames, back, strict=True):  # lossy, but the same pictures in the same order
        assert np.abs(a.astype(int) - b.astype(int)).mean() < 6
    assert np.abs(back[0].astype(int) - frames[-1].astype(int)).mean() > np.abs(
        back[0].astype(int) - frames[0].astype(int)).mean()

    g = VideoWriter(tmp_path / "clip", fps=10, fmt="gif")
    for f in frames:
        g.append(f)
    gif = g.close()
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.size == (640, 360) and im.n_frames == 4
        assert im.info["duration"] == 100
    with pytest.raises(ValueError, match="video format"):
        VideoWriter(tmp_path / "x", fps=10, fmt="avi")


def test_policy_videos_replay_the_evaluated_episode_and_the_report_links_them(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    from agents.evaluate import run_episodes
    from agents.policies import baseline_spec
    from agents.video import HOLD_END, VIDEO_DIR, video_section, write_policy_videos

    kwargs = {"time_limit": 0.5}  # five control periods
    spec = baseline_spec("max-rate")
    env = gym.make(ENV, **kwargs)
    results = {spec.name: run_episodes(env, spec.make(env), 2, seed=7, settle_s=None)}
    env.close()
    videos = write_policy_videos(tmp_path, ENV, [spec], results, 1, env_kwargs=kwargs, progress=False)
    (v,) = videos
    assert v["matches"] and v["file"] == f"{VIDEO_DIR}/max-rate.mp4"
    assert v["frames"] == 1 + 5 + int(HOLD_END * 10)  # reset, five periods, the held end
    assert (tmp_path / v["file"]).stat().st_size > 1000
    text = video_section(videos, 1, 8)
    assert f"[{v['file']}]({v['file']})" in text and "seed 8" in text


def test_gymnasium_record_video_takes_the_frames(tmp_path, monkeypatch):
    """RecordVideo (gymnasium.wrappers) with MoviePy, whose writer is stood in for when it is not
    installed (it is optional: ``gymnasium[other]``) by one that writes through agents.video."""
    pytest.importorskip("imageio_ffmpeg")
    from agents.video import VideoWriter

    got = {}
    if "moviepy" not in sys.modules:
        try:
            import moviepy  # noqa: F401
        except ImportError:
            class ImageSequenceClip:
                def __init__(self, frames, fps):
                    got["frames"], got["fps"] = list(frames), fps

                def write_videofile(self, path, logger=None):
                    w = VideoWriter(path, got["fps"])
                    for f in got["frames"]:
                        w.append(f)
                    w.close()

            mods = {name: types.ModuleType(name) for name in
                    ("moviepy", "moviepy.video", "moviepy.video.io", "moviepy.video.io.ImageSequenceClip")}
            mods["moviepy.video.io.ImageSequenceClip"].ImageSequenceClip = ImageSequenceClip
            for name, mod in mods.items():
                monkeypatch.setitem(sys.modules, name, mod)
    env = gym.wrappers.RecordVideo(gym.make(ENV, render_mode="rgb_array", time_limit=0.3), str(tmp_path / "rv"),
                                   episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(SLEW)
        done = term or trunc
    env.close()
    (video,) = (tmp_path / "rv").glob("*.mp4")
    assert video.stat().st_size > 1000
    if got:
        assert got["fps"] == 10 and len(got["frames"]) == 4  # reset + three periods
        assert all(f.shape == R.FRAME_SHAPE and f.dtype == np.uint8 for f in got["frames"])


def test_human_mode_shows_the_rgb_array_picture(monkeypatch):
    """The window's canvas holds the rgb_array frame of the same state (a display stood in for by
    matplotlib's Agg backend, which has no window: the pacing is not checked here, see
    benchmarks/bench_render.py)."""
    import matplotlib

    matplotlib.use("Agg")
    monkeypatch.setattr(RW, "check_display", lambda: None)
    frames = []
    for mode in ("human", "rgb_array"):
        env = gym.make(ENV, render_mode=mode)
        env.reset(seed=2)
        for _ in range(3):
            env.step(SLEW)
        if mode == "human":
            viewer = env.unwrapped._viewer
            assert viewer.period == pytest.approx(1.0 / env.metadata["render_fps"])
            frames.append(viewer.pixels())
        else:
            frames.append(env.render())
        env.close()
    assert frames[0].shape == R.FRAME_SHAPE and np.array_equal(frames[0], frames[1])


def render_state(base) -> tuple:
    """The arrays a renderer draws one crane from (as TruckCraneEnv.render passes them)."""
    return base.engine.row(0)


def test_updated_frames_equal_frames_drawn_from_scratch(monkeypatch):
    """The renderer moves its artists and blits them over a cached background with cached glyphs;
    a renderer built anew for the same state (new figure, background and glyph cache) must give
    the same pixels, through a reset to another load (new scales) and all four drives moving."""
    env = gym.make(ENV, render_mode="rgb_array")
    base = env.unwrapped
    env.reset(seed=4)
    env.render()
    moves = [SLEW] * 8 + [np.array([-1.0, 0.8, -0.6, 0.5], np.float32)] * 8 + [TIP_ACTION] * 6
    checks = {5, 15, 21}
    compared = 0
    for episode in range(2):
        for k, a in enumerate(moves):
            env.step(a)
            frame = env.render()
            if k in checks and episode == 0 or k == 7 and episode == 1:
                with monkeypatch.context() as m:
                    m.setattr(RT, "_GLYPH_CACHES", {})  # glyphs rasterised anew, too
                    fresh = R.CraneRenderer(base.setup)
                    expect = fresh.frame(*render_state(base))
                    fresh.close()
                assert frame.shape == expect.shape and frame.dtype == expect.dtype
                diff = np.abs(frame.astype(int) - expect.astype(int)).max(axis=-1)
                n = np.count_nonzero(diff)
                assert n == 0, f"episode {episode}, step {k}: {n} pixels differ"
                compared += 1
        env.reset(seed=11, options={"utilisation": 0.3})
        env.render()
    assert compared == 4
    env.close()


def test_cached_glyph_text_matches_matplotlibs_own_text():
    """Text drawn from the glyph cache (GlyphTextRenderer) against Agg's own text drawing of the
    same artists: the same ink in the same places, to within the rounding of glyph positions
    (1/GLYPH_SUBPIXEL px across, whole pixels down) and the missing kerning."""
    if not R.fast_text_available():
        pytest.skip("the texts take matplotlib's public path here: the glyph cache is not used")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    def draw(glyphs: bool) -> np.ndarray:
        fig = Figure(figsize=(4, 2), dpi=R.DPI)
        canvas = FigureCanvasAgg(fig)
        texts = [fig.text(0.03, 0.8, "slew θ1  162.8°   R = 11.66 m", fontsize=9.5, family="monospace"),
                 fig.text(0.97, 0.55, "centre of pressure: 0.81 m\nfrom tipping line S1-S2", fontsize=9.5,
                          ha="right", va="center", bbox=dict(boxstyle="round,pad=0.3", fc="lightyellow")),
                 fig.text(0.03, 0.1, "TruckCrane/slew  t = 14.2 s", fontsize=13, weight="bold", color="C3")]
        for t in texts:
            t.set_animated(True)
        canvas.draw()
        renderer = canvas.get_renderer()
        target = R.GlyphTextRenderer(renderer) if glyphs else renderer
        for t in texts:
            t.draw(target)
        return np.asarray(renderer.buffer_rgba())[..., :3].astype(int)

    own, cached = draw(False), draw(True)
    ink_own, ink_cached = own.min(axis=-1) < 128, cached.min(axis=-1) < 128
    assert ink_own.sum() > 1500  # the texts are there
    assert abs(int(ink_cached.sum()) - int(ink_own.sum())) < 0.05 * ink_own.sum()
    rows_own, rows_cached = np.flatnonzero(ink_own.any(axis=1)), np.flatnonzero(ink_cached.any(axis=1))
    cols_own, cols_cached = np.flatnonzero(ink_own.any(axis=0)), np.flatnonzero(ink_cached.any(axis=0))
    for a, b in ((rows_own, rows_cached), (cols_own, cols_cached)):  # the same extent, to a pixel or two
        assert abs(a[0] - b[0]) <= 2 and abs(a[-1] - b[-1]) <= 2
    near = ink_cached.copy()  # every inked pixel of Agg's text has ink of ours within a pixel
    for axis in (0, 1):
        for shift in (-1, 1):
            near |= np.roll(ink_cached, shift, axis=axis)
    assert near[ink_own].mean() > 0.97


def test_plain_text_layout_is_matplotlibs_layout():
    """The moving texts are laid out by _MemoLayout._plain_layout (matplotlib's Text._get_layout
    arithmetic with the glyph cache's metrics): the same box, lines, offsets and corner as
    matplotlib's own, number for number, for every moving text of a frame and for alignments and
    line spacings the frame does not use."""
    import matplotlib
    from matplotlib.text import Text

    if not R.fast_text_available():
        pytest.skip(f"matplotlib {matplotlib.__version__}: the texts take matplotlib's public path "
                    f"(render.text.FAST_TEXT_VERSIONS {sorted(R.FAST_TEXT_VERSIONS)})")
    env = gym.make(ENV, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(3):
        env.step(SLEW)
    env.render()
    rend = env.unwrapped._renderer
    renderer = rend._layout_renderer()
    assert isinstance(renderer, R.GlyphTextRenderer)
    texts = [a for a in rend._moving if isinstance(a, Text) and a.get_text()]
    fig = rend.fig
    for ha, va, ma, spacing in (("left", "baseline", "right", 1.2), ("center", "center_baseline", "center", 1.0),
                                ("right", "bottom", "left", "normal"), ("center", "top", "left", 1.5)):
        t = fig.text(0.5, 0.5, "two lines,\nthe second longer: 12.5 kN", ha=ha, va=va, ma=ma, linespacing=spacing,
                     fontsize=9.5, weight="bold" if spacing == 1.0 else "normal")
        RT._memo_layout(t)
        texts.append(t)
    assert len(texts) > 30
    for t in texts:
        key = t._layout_key(renderer)
        assert t._plain(key), t.get_text()
        bbox, info, (corner, size) = t._plain_layout(renderer, key[1])
        bbox_m, info_m, (corner_m, size_m) = Text._get_layout(t, renderer)
        assert bbox.bounds == bbox_m.bounds and info == info_m, t.get_text()
        assert corner == corner_m and size == size_m, t.get_text()
    env.close()


def test_merged_text_lines_give_the_pixels_of_lines_drawn_one_by_one(monkeypatch):
    """Consecutive plain texts' lines are drawn as one merged image where they do not overlap
    (_draw_images); with no merging (each line its own draw_image) the frame is the same, pixel
    for pixel, and merging did save draws."""
    if not R.fast_text_available():
        pytest.skip("the texts take matplotlib's public path here: no lines are merged")
    env = gym.make(ENV, render_mode="rgb_array")
    base = env.unwrapped
    env.reset(seed=2)
    for _ in range(6):
        env.step(np.array([1.0, 0.8, -0.6, 0.5], np.float32))
    env.render()
    rend = base._renderer
    renderer = rend.fig.canvas.get_renderer()
    calls = []
    draw_image = renderer.draw_image  # (RendererAgg's own: an attribute of the instance)
    monkeypatch.setattr(renderer, "draw_image", lambda *a: (calls.append(1), draw_image(*a))[1])
    frames, draws = [], []
    for spread in (RT._MERGE_SPREAD, 0.0):
        monkeypatch.setattr(RT, "_MERGE_SPREAD", spread)
        calls.clear()
        frames.append(rend.frame(*render_state(base)))
        draws.append(len(calls))
    assert np.array_equal(frames[0], frames[1])
    assert draws[0] < draws[1] - 10, draws
    env.close()


def test_a_redraw_of_the_whole_figure_keeps_the_moving_artists():
    """A window resized or uncovered draws the whole figure, which leaves out the blitted artists;
    the renderer draws them again over it (draw_event), so the canvas still shows the frame."""
    env = gym.make(ENV, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(3):
        env.step(SLEW)
    frame = env.render()
    rend = env.unwrapped._renderer
    rend.fig.canvas.draw()  # as a window's expose event would
    assert np.array_equal(rend.pixels(), frame)
    for _ in range(3):
        env.step(SLEW)
    assert not np.array_equal(env.render(), frame)  # and the next frame moves on from there
    env.close()


def frame_and_state(env_id: str, seed: int, steps: int) -> tuple[np.ndarray, object, tuple]:
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=seed)
    for _ in range(steps):
        env.step(SLEW)
    frame = env.render()
    base = env.unwrapped
    state = tuple(np.array(a, copy=True) for a in render_state(base))
    return frame, base, state


def test_the_fast_text_path_is_used_on_the_checked_matplotlib():
    """On a matplotlib of FAST_TEXT_VERSIONS the moving texts take the glyph cache's path (the
    figures of benchmarks/bench_render.py are of it); on any other, matplotlib's public path."""
    import matplotlib

    checked = tuple(int(v) for v in matplotlib.__version__.split(".")[:2]) in R.FAST_TEXT_VERSIONS
    env = gym.make(ENV, render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    assert R.fast_text_available() is checked and env.unwrapped._renderer.fast_text is checked
    env.close()


def test_an_unchecked_matplotlib_takes_the_public_text_path_and_draws_the_same_picture(monkeypatch):
    """With the installed matplotlib taken for one not checked (FAST_TEXT_VERSIONS emptied) the
    renderer draws its texts as plain matplotlib Text artists through Agg. The frame: the same
    shape, and the same picture as the fast path's but for the glyphs' sub-pixel placement.
    Tolerance: at most 5 % of the pixels differ, by at most 2 grey levels on average over the
    frame, and 99 % of the public path's ink lies within a pixel of the fast path's (measured:
    2.4 %, 1.05 and 99.9 %); outside the texts' boxes (2 px around them) and the arrow placed from
    one (the centre of pressure's), the two frames are identical."""
    from matplotlib.text import Text

    if not R.fast_text_available():
        pytest.skip("the fast text path is not available on this matplotlib: nothing to fall back from")
    fast, base, state = frame_and_state(ENV, seed=3, steps=12)
    monkeypatch.setattr(RT, "FAST_TEXT_VERSIONS", frozenset())
    assert not R.fast_text_available()
    env = gym.make(ENV, render_mode="rgb_array")
    env.reset(seed=3)
    for _ in range(12):
        env.step(SLEW)
    public = env.render()
    rend = env.unwrapped._renderer
    assert not rend.fast_text
    assert np.array_equal(public, rend.frame(*state))  # the state of the fast frame, drawn again
    texts = [a for a in rend._moving if isinstance(a, Text)]
    assert len(texts) > 30 and all(type(a).__module__.startswith("matplotlib.") for a in texts)
    assert public.shape == fast.shape == R.FRAME_SHAPE and public.dtype == np.uint8
    diff = np.abs(public.astype(int) - fast.astype(int))
    differ = diff.max(axis=-1) > 0
    assert differ.mean() < 0.05 and diff.mean() < 2.0
    ink_fast, ink_public = fast.min(axis=-1) < 128, public.min(axis=-1) < 128
    near = ink_fast.copy()
    for axis in (0, 1):
        for shift in (-1, 1):
            near |= np.roll(ink_fast, shift, axis=axis)
    assert ink_public.sum() > 40000 and near[ink_public].mean() > 0.99
    renderer = rend.fig.canvas.get_renderer()
    boxes = [rend.cop_arrow.get_window_extent(renderer)]
    for t in rend.fig.findobj(Text):
        if t.get_visible() and t.get_text():
            boxes.append(t.get_window_extent(renderer))
            if t.get_bbox_patch() is not None:
                boxes.append(t.get_bbox_patch().get_window_extent(renderer))
    text_area = np.zeros(differ.shape, bool)
    h = differ.shape[0]
    for b in boxes:
        text_area[max(int(h - b.y1) - 2, 0) : int(h - b.y0) + 3, max(int(b.x0) - 2, 0) : int(b.x1) + 3] = True
    assert text_area.mean() < 0.3 and not differ[~text_area].any()
    with pytest.raises(ValueError, match="fast_text=True"):
        R.CraneRenderer(base.setup, fast_text=True)
    env.close()


def test_a_matplotlib_whose_private_layout_changed_takes_the_public_path(monkeypatch):
    """The fast path reproduces matplotlib's private Text._get_layout; a matplotlib whose layout
    differs from the reproduction (here: shifted by a pixel), or that lacks one of the private
    attributes used (here taken away while the probe looks: matplotlib's own drawing needs it
    too), is found out by the probe, and the frames are drawn through the public path."""
    from matplotlib.text import Text

    if not R.fast_text_available():
        pytest.skip("the fast text path is not available on this matplotlib: nothing to fall back from")
    real = Text._get_layout

    def shifted(self, renderer):
        bbox, info, (corner, size) = real(self, renderer)
        return bbox.translated(1.0, 0.0), info, (corner, size)

    try:
        for change, kept in ((lambda m: m.setattr(Text, "_get_layout", shifted), True),
                             (lambda m: m.delattr(Text, "_get_multialignment"), False)):
            with monkeypatch.context() as m:
                change(m)
                RT._probe.cache_clear()
                assert not R.fast_text_available()
                if not kept:
                    m.undo()  # (the probe's answer is kept for the process)
                    assert callable(Text._get_multialignment) and not R.fast_text_available()
                env = gym.make(ENV, render_mode="rgb_array")
                env.reset(seed=0)
                assert env.render().shape == R.FRAME_SHAPE and not env.unwrapped._renderer.fast_text
                env.close()
    finally:
        RT._probe.cache_clear()
    assert R.fast_text_available()


@pytest.mark.parametrize("make", ["make", "direct", "vector"])
def test_the_title_is_the_environment_id(make):
    """The header names the environment as it was made: its id (env.spec.id), or for an
    environment constructed directly the task's registered id."""
    env_id = "TruckCrane/SlewSafe-v0"
    if make == "vector":
        env = gym.make_vec(env_id, num_envs=2, render_mode="rgb_array", render_envs=1)
    elif make == "make":
        env = gym.make(env_id, render_mode="rgb_array")
    else:
        from crane_env.envs import TruckCraneEnv

        env = TruckCraneEnv(task="slew_safe", render_mode="rgb_array")
        assert env.spec is None
    env.reset(seed=0)
    env.render()
    header = env.unwrapped._renderer.header.get_text()
    assert header.startswith(f"{env_id}    t = ") and "slew_safe" not in header
    env.close()
    assert R.default_title("slew") == "TruckCrane/Slew-v0" and R.default_title("custom") == "TruckCrane/custom"
    with pytest.raises(TypeError, match="title"):
        R.CraneRenderer(gym.make(ENV).unwrapped.setup, title=3)


HEADLESS_CI = r'''
import sys
import warnings

import gymnasium as gym
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker

import crane_env  # noqa: F401
from crane_env.envs.render import NoDisplayError

full = sys.argv[1] == "full"
if full:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
caught = warnings.catch_warnings(record=True)
seen = caught.__enter__()
warnings.simplefilter("always")
ids = sorted(i for i in gym.registry if i.startswith("TruckCrane/"))
for env_id in ids:
    if full:
        env = gym.make(env_id)
        check_env(env.unwrapped, skip_render_check=True)  # the README's calls for a headless machine
        sb3_check_env(env.unwrapped)
        env.close()
        if "rgb_array" in env.metadata["render_modes"]:  # the render check skip_render_check leaves out
            env = gym.make(env_id, render_mode="rgb_array")
            env.reset(seed=0)
            env_render_passive_checker(env.unwrapped)
            env.close()
    if "human" in gym.make(env_id).metadata["render_modes"]:  # constructs; refuses at its first frame
        env = gym.make(env_id, render_mode="human")
        try:
            env.reset(seed=0)
            raise SystemExit(f"{env_id}: render_mode='human' reset without a display")
        except NoDisplayError as e:
            assert "\n" not in str(e) and "rgb_array" in str(e), e
        env.close()
try:  # the checker's default would make render_mode="human" and reset it: our one line, nothing else
    check_env(gym.make(ids[0]).unwrapped)
    raise SystemExit("check_env opened render_mode='human' without a display")
except NoDisplayError as e:
    assert "\n" not in str(e), e
caught.__exit__(None, None, None)
# any warning fails (the package's, or a checker's about it) but a dependency's own deprecation
ours = [w for w in seen if not (issubclass(w.category, (DeprecationWarning, PendingDeprecationWarning))
                                and "crane_env" not in w.filename)]
assert not ours, [f"{w.filename}:{w.lineno}: {w.message}" for w in ours]
print("checked", len(ids))
'''


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="DISPLAY is how Linux finds a display")
@pytest.mark.parametrize("backend", [None, "Agg"])
def test_the_checkers_pass_on_a_headless_machine(backend):
    """A user's headless CI (no DISPLAY, MPLBACKEND unset or Agg, a fresh interpreter) runs
    Gymnasium's and SB3's checkers as the README says on every registered id, with no error and
    no warning (but a dependency's deprecation of its own dependencies); render_mode="human"
    constructs there and refuses in one line at its first frame (with MPLBACKEND=Agg only the
    latter is run again: the checkers draw nothing in a window)."""
    import os
    import subprocess

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MPLBACKEND")}
    if backend is not None:
        env["MPLBACKEND"] = backend
    proc = subprocess.run([sys.executable, "-c", HEADLESS_CI, "full" if backend is None else "human"], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == f"checked {len(_crane_ids())}"


def _crane_ids() -> list[str]:
    return [i for i in gym.registry if i.startswith("TruckCrane/")]
