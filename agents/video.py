"""Videos of evaluated episodes (``evaluate.py --video``): the ``render_mode="rgb_array"`` frames of
:mod:`crane_env.envs.render`, one per control period at the environment's ``render_fps`` (real
time), written as MP4 (H.264 through the ``imageio-ffmpeg`` package: ``pip install
crane_env[video]``) or, where that is not installed, as an animated GIF (Pillow, which matplotlib
already needs; half size, 128 colours).

The episode is replayed from the same seed with the same deterministic policy in a fresh
environment that renders; rendering never changes the simulation (``tests/test_render.py``), so
the replay is the evaluated episode, which :func:`write_policy_videos` checks (end time and
outcome).
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .io import atomic_save

#: folder of the videos inside the report folder
VIDEO_DIR = "videos"
#: seconds the last frame is held at the end of a video
HOLD_END = 1.0
FORMATS = ("mp4", "gif")


def default_format() -> str:
    """"mp4" when imageio-ffmpeg is importable, else "gif"."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return "gif"
    return "mp4"


class VideoWriter:
    """Frames (H, W, 3) uint8 in, one video file out; the file appears whole at :meth:`close`
    (written under a temporary name, then renamed). ``fmt``: "mp4" or "gif" (default:
    :func:`default_format`); the suffix of ``path`` is replaced by the format's."""

    def __init__(self, path: Path, fps: float, fmt: str | None = None):
        fmt = default_format() if fmt is None else fmt
        if fmt not in FORMATS:
            raise ValueError(f"video format {fmt!r}; allowed: {', '.join(FORMATS)}")
        self.fmt = fmt
        self.fps = float(fps)
        self.path = Path(path).with_suffix("." + fmt)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.frames = 0
        self._tmp = self.path.with_name(f".tmp-{os.getpid()}-{self.path.name}")
        self._gen = None
        self._gif: list = []
        self._size: tuple[int, int] | None = None

    def append(self, frame) -> None:
        f = np.ascontiguousarray(frame, dtype=np.uint8)
        if f.ndim != 3 or f.shape[2] != 3:
            raise ValueError(f"a frame must be (H, W, 3) uint8, got shape {f.shape}")
        if self._size is None:
            self._size = (f.shape[1], f.shape[0])
            if self.fmt == "mp4":
                import imageio_ffmpeg

                self._gen = imageio_ffmpeg.write_frames(str(self._tmp), self._size, fps=self.fps, codec="libx264",
                                                        pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=7,
                                                        macro_block_size=16, ffmpeg_log_level="error")
                self._gen.send(None)
        elif (f.shape[1], f.shape[0]) != self._size:
            w, h = self._size
            raise ValueError(f"frame of {f.shape[1]}x{f.shape[0]} pixels after frames of {w}x{h}")
        if self.fmt == "mp4":
            self._gen.send(f)
        else:
            from PIL import Image

            w, h = self._size
            im = Image.fromarray(f).resize((w // 2, h // 2), Image.Resampling.BILINEAR)
            self._gif.append(im.convert("P", palette=Image.Palette.ADAPTIVE, colors=128))
        self.frames += 1

    def close(self) -> Path:
        if self.frames == 0:
            raise ValueError(f"no frames for {self.path}")
        if self.fmt == "mp4":
            self._gen.close()
            os.replace(self._tmp, self.path)
        else:
            first, rest = self._gif[0], self._gif[1:]
            atomic_save(lambda p: first.save(p, format="GIF", save_all=True, append_images=rest,
                                             duration=round(1000.0 / self.fps), loop=0), self.path)
            self._gif = []
        return self.path

    def abort(self) -> None:
        if self._gen is not None:
            self._gen.close()
        if self._tmp.exists():
            self._tmp.unlink()


def record_episode(env, policy, seed: int, writer: VideoWriter, hold: float = HOLD_END) -> dict[str, Any]:
    """One episode from ``env.reset(seed=seed)`` with ``policy``'s deterministic actions, every
    frame (``env.render()``, the reset's included) into ``writer``; the last frame is held
    ``hold`` seconds. Returns the end: ``time`` [s], ``is_success``, ``stability``."""
    obs, info = env.reset(seed=seed)
    writer.append(env.render())
    state, start = None, np.ones(1, dtype=bool)
    while True:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        start = np.zeros(1, dtype=bool)
        frame = env.render()
        writer.append(frame)
        if terminated or truncated:
            break
    for _ in range(int(round(hold * writer.fps))):
        writer.append(frame)
    return {"time": float(info["time"]), "is_success": bool(info["is_success"]),
            "stability": str(info["worst_stability"])}


def file_name(policy: str) -> str:
    """A file name for a policy's name (run folders may hold '/', '@')."""
    return re.sub(r"[^A-Za-z0-9._@-]+", "_", policy).strip("_") or "policy"


def write_policy_videos(out: Path, env_id: str, specs, results, index: int, env_kwargs: dict | None = None,
                        fmt: str | None = None, progress: bool = True,
                        filtered_env_kwargs: dict | None = None) -> list[dict[str, Any]]:
    """A video of episode ``index`` of every policy into ``out/videos``; returns one record per
    policy: ``policy``, ``file`` (relative to ``out``), ``frames``, ``seconds`` and ``matches`` (the
    replay ended as the evaluated episode did). The policies inside the safety filter
    (``details["safety_filter"]``) fly in an environment made with ``filtered_env_kwargs``."""
    import gymnasium as gym
    from tqdm import tqdm

    import crane_env  # noqa: F401  (registers the ids)

    fmt = default_format() if fmt is None else fmt
    env = gym.make(env_id, render_mode="rgb_array", **(env_kwargs or {}))
    filtered = None
    fps = float(env.metadata["render_fps"])
    records = []
    try:
        for spec in tqdm(specs, desc="videos", unit="policy", file=sys.stderr, disable=not progress):
            episode = results[spec.name][index]
            on = env
            if spec.details.get("safety_filter"):
                if filtered is None:
                    filtered = gym.make(env_id, render_mode="rgb_array", **(filtered_env_kwargs or {}))
                on = filtered
            policy = spec.make(on)
            writer = VideoWriter(Path(out) / VIDEO_DIR / file_name(spec.name), fps, fmt)
            try:
                end = record_episode(on, policy, episode.seed, writer)
                path = writer.close()
            except BaseException:
                writer.abort()
                raise
            matches = (abs(end["time"] - episode.end_time) < 1e-9 and end["is_success"] == episode.success)
            records.append({"policy": spec.name, "file": path.relative_to(out).as_posix(), "frames": writer.frames,
                            "seconds": writer.frames / fps, "matches": matches, "end": end})
    finally:
        env.close()
        if filtered is not None:
            filtered.close()
    return records


def video_section(videos: list[dict[str, Any]], index: int, seed: int) -> str:
    """The Markdown section of report.md that links the videos."""
    if not videos:
        return ""
    fmt = Path(videos[0]["file"]).suffix.lstrip(".").upper()
    lines = ["", "## Videos", "",
             f"Episode {index} (seed {seed}), the figures' episode, as each policy flew it: the frames of "
             "`render_mode=\"rgb_array\"` (`crane_env/envs/render/`) at the environment's `render_fps`, in real "
             f"time, the last frame held {HOLD_END:g} s ({fmt}).", "",
             "| policy | video | length [s] | end |", "|---|---|---:|---|"]
    for v in videos:
        end = v["end"]
        what = f"success at {end['time']:.1f} s" if end["is_success"] else f"{end['stability']} at {end['time']:.1f} s"
        if not v["matches"]:
            what += " (**the replay differs from the evaluated episode**)"
        lines.append(f"| {v['policy']} | [{v['file']}]({v['file']}) | {v['seconds']:.1f} | {what} |")
    return "\n".join(lines) + "\n"


def video_report(out: Path, env_id: str, specs, results, index: int, progress: bool = True,
                 env_kwargs: dict | None = None, filtered_env_kwargs: dict | None = None) -> str:
    """``evaluate.py --video``: :func:`write_policy_videos`, then the report's section linking them."""
    videos = write_policy_videos(out, env_id, specs, results, index, env_kwargs=env_kwargs, progress=progress,
                                 filtered_env_kwargs=filtered_env_kwargs)
    return video_section(videos, index, results[specs[0].name][index].seed)
