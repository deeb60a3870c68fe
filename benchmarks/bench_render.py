"""Render speed of ``TruckCrane/Slew-v0``: seconds per frame of ``render_mode="rgb_array"``
(``env.render()``, the frame copied out included) and the pace of ``render_mode="human"`` (a
matplotlib window) against the environment's ``render_fps``.

Each round runs one seeded episode of the ``max-rate`` baseline (every drive at its limit, so the
boom, the load, the forces, the centre of pressure and the texts change from frame to frame) for
``--frames`` control periods and times every frame after the first (the first builds the figure
and draws the background: ``first_frame_s``). Rounds of the kinds alternate (rgb_array, human,
compare), ``--repeats`` of each, on a shared machine: the figures are medians with their range.

* ``rgb_array_s_per_frame``: median over the rounds of each round's median wall time of
  ``env.render()``; ``rgb_array_cpu_s_per_frame`` the same in this process's CPU time (less
  sensitive to the other processes on the machine); ``rgb_array_runs``: every round's median.
* ``human_period_s``: median time between consecutive frames of ``env.step`` with
  ``render_mode="human"`` (the frame is drawn in the step); at ``render_fps`` = 10 a window that
  keeps up shows one every 0.1 s. ``human_busy_s``: the same period less what the viewer waited
  (``HumanViewer.idle``): the step, the draw and handing the frame to the window; it must stay
  below ``1 / render_fps``. Needs a display: ``$DISPLAY``, else ``--xvfb`` starts an ``Xvfb``
  (Debian package ``xvfb``) of its own for the run; without one the human figures are ``null``
  (``human_skipped`` says why). The backend is TkAgg when tkinter is there (``human_backend``).
* ``--fallback``: the same renderer with its moving texts on matplotlib's public path
  (``CraneRenderer(fast_text=False)``, what a matplotlib outside
  ``crane_env.envs.render.text.FAST_TEXT_VERSIONS`` gets) timed in the same rounds
  (``fallback_rgb_array_s_per_frame``, ``fallback_rgb_array_cpu_s_per_frame``, ``fallback_runs``);
  ``fast_text`` says which path the default renderer takes here.
* The anchor, timed in the same rounds: a plain matplotlib figure of the frame's size (Agg, two
  axes with ticks, :data:`ANCHOR_LINES` lines and :data:`ANCHOR_TEXTS` texts changed every frame)
  drawn whole and its RGB copied out, as a first matplotlib renderer would, :data:`ANCHOR_FRAMES`
  frames per round (``anchor_s_per_frame``, median); ``rgb_array_ratio_to_anchor``: the median of
  the per-round ratios of the two (below 1: the environment's frame costs less than that plain
  redraw).
* ``--compare PATH``: another ``render.py`` (e.g. ``git show REV:crane_env/envs/render.py >
  old.py``) timed the same way in the same rounds (``compare_rgb_array_s_per_frame``,
  ``compare_rgb_array_cpu_s_per_frame``, ``compare_runs``) for a before/after in one process.

``python benchmarks/bench_render.py --json [--xvfb] [--fallback] [--compare old.py]`` prints one JSON line;
``--out [PATH]`` appends the run's record, these figures with the host and date, to
``benchmarks/results/bench_render.json`` or PATH (``benchmarks/_results.py`` describes the format).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import _results  # noqa: E402  (benchmarks/, the script's folder)

ENV_ID = "TruckCrane/Slew-v0"
POLICY = "max-rate"
FRAME_SHAPE = (720, 1280, 3)
ANCHOR_LINES = 12
ANCHOR_TEXTS = 25
ANCHOR_FRAMES = 10


def _load_renderer_module(path: str):
    """A render.py from elsewhere as a module of the crane_env.envs package (its relative imports
    resolve against this tree)."""
    spec = importlib.util.spec_from_file_location("crane_env.envs._render_compare", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _start_xvfb() -> tuple[subprocess.Popen | None, str]:
    exe = shutil.which("Xvfb")
    if exe is None:
        return None, "no Xvfb on PATH (apt-get install xvfb)"
    for n in range(90, 100):
        if not Path(f"/tmp/.X{n}-lock").exists():
            proc = subprocess.Popen([exe, f":{n}", "-screen", "0", "1600x1000x24", "-nolisten", "tcp"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            time.sleep(1.5)
            if proc.poll() is None:
                os.environ["DISPLAY"] = f":{n}"
                return proc, f"Xvfb :{n}"
    return None, "no free display number for Xvfb"


def _episode(env, frames: int, seed: int):
    """Yield after each of ``frames`` steps of the seeded max-rate episode (reset when it ends)."""
    from agents.baselines import BASELINES

    policy = BASELINES[BASELINES.canonical(POLICY)](env)
    obs, _ = env.reset(seed=seed)
    yield
    for _ in range(frames):
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, term, trunc, _ = env.step(action)
        yield
        if term or trunc:
            obs, _ = env.reset(seed=seed + 1000)


def rgb_round(frames: int, seed: int, renderer_module=None, fast_text=None) -> tuple[float, float, float]:
    """(median wall s, median CPU s per frame, first frame s) of one rgb_array episode (with another
    renderer module, or with ``fast_text`` passed to the renderer)."""
    import gymnasium as gym

    env = gym.make(ENV_ID, render_mode="rgb_array")
    wall, cpu, first = [], [], None
    for k, _ in enumerate(_episode(env, frames, seed)):
        base = env.unwrapped
        if renderer_module is not None and base._renderer is None:
            base._renderer = renderer_module.CraneRenderer(base.setup)
        elif fast_text is not None and base._renderer is None:
            from crane_env.envs.render import CraneRenderer

            base._renderer = CraneRenderer(base.setup, fast_text=fast_text)
        t0, c0 = time.perf_counter(), time.process_time()
        frame = env.render()
        t1, c1 = time.perf_counter(), time.process_time()
        assert frame.shape == FRAME_SHAPE and frame.dtype == np.uint8
        if k == 0:
            first = t1 - t0
        else:
            wall.append(t1 - t0)
            cpu.append(c1 - c0)
    env.close()
    return statistics.median(wall), statistics.median(cpu), first


def anchor_round(frames: int, seed: int) -> float:
    """Median wall s per frame of the anchor: a plain matplotlib figure of the frame's size, its
    lines and texts changed, drawn whole and copied out, ``frames`` times (after one warm-up)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    h, w, _ = FRAME_SHAPE
    fig = Figure(figsize=(w / 100, h / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2)
    x = np.linspace(0.0, 1.0, 60)
    lines = [left.plot(x, x * k)[0] for k in range(ANCHOR_LINES)]
    left.set_ylim(-1.0, ANCHOR_LINES)
    texts = [right.text(0.02, (k + 0.5) / ANCHOR_TEXTS, "", transform=right.transAxes, fontsize=9)
             for k in range(ANCHOR_TEXTS)]
    rng = np.random.default_rng(seed)
    times = []
    for k in range(frames + 1):
        for i, line in enumerate(lines):
            line.set_ydata(x * i + 0.3 * np.sin(6.0 * x + 0.1 * k))
        for i, text in enumerate(texts):
            text.set_text(f"support {i}: {rng.uniform(-200.0, 200.0):8.1f} kN, {rng.uniform(0, 30):5.2f} mm")
        t0 = time.perf_counter()
        canvas.draw()
        frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        t1 = time.perf_counter()
        assert frame.shape == FRAME_SHAPE
        if k:
            times.append(t1 - t0)
    return statistics.median(times)


def to_record(result: dict) -> tuple[dict, dict, dict]:
    """(figures, anchors, ratios) of a run's output, as ``_results`` records them."""
    S = _results.summary
    figures = {"rgb_array_s_per_frame": S(result["rgb_array_runs"], "`render_mode=\"rgb_array\"`, "
                                          "`env.render()` wall time per frame", "s"),
               "rgb_array_cpu_s_per_frame": S(result["rgb_array_cpu_runs"], "`render_mode=\"rgb_array\"`, "
                                              "`env.render()` CPU time per frame", "s")}
    if result["human_period_runs"]:
        figures["human_period_s"] = S(result["human_period_runs"], "`render_mode=\"human\"`, period between "
                                      f"frames (target {1 / result['render_fps']:.2f})", "s")
        figures["human_busy_s"] = S(result["human_busy_runs"], "`render_mode=\"human\"`, busy time per frame",
                                    "s")
    anchors = {"anchor_s_per_frame": S(result["anchor_runs"], "plain matplotlib figure of the frame's size "
                                       "drawn whole (Agg), wall time per frame", "s")}
    ratios = {"rgb_array_ratio_to_anchor": _results.ratio(result["rgb_array_runs"], result["anchor_runs"],
                                                          "rgb_array_s_per_frame", "anchor_s_per_frame",
                                                          "frame time over the plain matplotlib redraw's")}
    return figures, anchors, ratios


def human_round(frames: int, seed: int) -> tuple[float, float]:
    """(median period s between frames, median busy s of a frame) of one human episode."""
    import gymnasium as gym

    env = gym.make(ENV_ID, render_mode="human")
    periods, busy, last = [], [], None
    for k, _ in enumerate(_episode(env, frames, seed)):
        now = time.perf_counter()
        if k >= 2:  # (the first frame builds the window; the second is the first paced one)
            periods.append(now - last)
            busy.append(now - last - env.unwrapped._viewer.idle)
        last = now
    env.close()
    return statistics.median(periods), statistics.median(busy)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print only the JSON line")
    ap.add_argument("--repeats", type=int, default=5, help="rounds of each kind (default %(default)s)")
    ap.add_argument("--frames", type=int, default=40, help="frames timed per round (default %(default)s)")
    ap.add_argument("--xvfb", action="store_true", help="start an Xvfb for the human rounds if $DISPLAY is unset")
    ap.add_argument("--no-human", action="store_true", help="rgb_array only")
    ap.add_argument("--compare", default=None, help="another render.py timed in the same rounds")
    ap.add_argument("--fallback", action="store_true", help="time the public text path in the same rounds too")
    _results.add_out_argument(ap, "bench_render")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.frames < 2:
        ap.error(f"--repeats {args.repeats} --frames {args.frames}: need >= 1 rounds and >= 2 frames")
    if args.compare is not None and not Path(args.compare).is_file():
        ap.error(f"--compare {args.compare}: no such file")
    _results.check_out(ap, args.out)
    run = _results.Run("bench_render", sys.argv[1:] if argv is None else argv)

    xvfb, human_skipped, backend = None, None, None
    if args.no_human:
        human_skipped = "--no-human"
    elif not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        if args.xvfb:
            xvfb, note = _start_xvfb()
            human_skipped = None if xvfb else note
        else:
            human_skipped = "no display (DISPLAY unset; --xvfb starts one)"
    import matplotlib

    if human_skipped is None:
        try:
            import tkinter  # noqa: F401

            matplotlib.use("TkAgg")
        except ImportError:
            pass  # matplotlib's own choice of an interactive backend
        backend = matplotlib.get_backend()

    import crane_env  # noqa: F401  (registers the ids; compiles or loads the kernels)

    compare = _load_renderer_module(args.compare) if args.compare else None
    runs = {"rgb": [], "cpu": [], "first": [], "period": [], "busy": [], "compare": [], "compare_cpu": [],
            "fallback": [], "fallback_cpu": [], "anchor": []}
    try:
        from tqdm import tqdm

        rounds = tqdm(range(args.repeats), desc="rounds", file=sys.stderr, disable=args.json)
        for r in rounds:
            wall, cpu, first = rgb_round(args.frames, seed=r)
            runs["rgb"].append(round(wall, 5))
            runs["cpu"].append(round(cpu, 5))
            runs["first"].append(round(first, 3))
            runs["anchor"].append(round(anchor_round(min(args.frames, ANCHOR_FRAMES), seed=r), 5))
            if human_skipped is None:
                period, busy = human_round(args.frames, seed=r)
                runs["period"].append(round(period, 5))
                runs["busy"].append(round(busy, 5))
            if args.fallback:
                wall, cpu, _ = rgb_round(args.frames, seed=r, fast_text=False)
                runs["fallback"].append(round(wall, 5))
                runs["fallback_cpu"].append(round(cpu, 5))
            if compare is not None:
                wall, cpu, _ = rgb_round(args.frames, seed=r, renderer_module=compare)
                runs["compare"].append(round(wall, 5))
                runs["compare_cpu"].append(round(cpu, 5))
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait(timeout=10)

    from crane_env.envs.crane import RENDER_FPS as fps
    from crane_env.envs.render import fast_text_available

    med = statistics.median
    result = {
        "env": ENV_ID, "policy": POLICY, "repeats": args.repeats, "frames": args.frames, "render_fps": fps,
        "matplotlib": matplotlib.__version__, "fast_text": fast_text_available(),
        "rgb_array_s_per_frame": med(runs["rgb"]), "rgb_array_cpu_s_per_frame": med(runs["cpu"]),
        "rgb_array_runs": runs["rgb"], "rgb_array_cpu_runs": runs["cpu"], "first_frame_s": med(runs["first"]),
        "anchor_s_per_frame": med(runs["anchor"]), "anchor_runs": runs["anchor"],
        "rgb_array_ratio_to_anchor": round(med(a / b for a, b in zip(runs["rgb"], runs["anchor"], strict=True)), 4),
        "human_backend": backend, "human_skipped": human_skipped,
        "human_period_s": med(runs["period"]) if runs["period"] else None,
        "human_busy_s": med(runs["busy"]) if runs["busy"] else None,
        "human_period_runs": runs["period"], "human_busy_runs": runs["busy"],
        "load_average": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }
    if args.fallback:
        result.update(fallback_rgb_array_s_per_frame=med(runs["fallback"]),
                      fallback_rgb_array_cpu_s_per_frame=med(runs["fallback_cpu"]), fallback_runs=runs["fallback"])
    if compare is not None:
        result.update(compare=args.compare, compare_rgb_array_s_per_frame=med(runs["compare"]),
                      compare_rgb_array_cpu_s_per_frame=med(runs["compare_cpu"]), compare_runs=runs["compare"])
    if args.out is not None:
        _results.append(args.out, run.record(*to_record(result), details=result))
    if not args.json:
        lo, hi = min(runs["rgb"]), max(runs["rgb"])
        print(f"rgb_array: median {result['rgb_array_s_per_frame']:.3f} s/frame (rounds {lo:.3f}-{hi:.3f}), "
              f"CPU {result['rgb_array_cpu_s_per_frame']:.3f} s; first frame {result['first_frame_s']:.2f} s; "
              f"{result['rgb_array_ratio_to_anchor']:.2f} x a plain matplotlib redraw "
              f"({result['anchor_s_per_frame']:.3f} s/frame)")
        if runs["period"]:
            print(f"human ({backend}): period {result['human_period_s']:.3f} s (target {1 / fps:.3f}), "
                  f"busy {result['human_busy_s']:.3f} s")
        else:
            print(f"human: skipped ({human_skipped})")
        if args.fallback:
            print(f"public text path: median {result['fallback_rgb_array_s_per_frame']:.3f} s/frame "
                  f"(rounds {min(runs['fallback']):.3f}-{max(runs['fallback']):.3f}), "
                  f"CPU {result['fallback_rgb_array_cpu_s_per_frame']:.3f} s")
        if compare is not None:
            print(f"compare {args.compare}: median {result['compare_rgb_array_s_per_frame']:.3f} s/frame "
                  f"(rounds {min(runs['compare']):.3f}-{max(runs['compare']):.3f}), "
                  f"CPU {result['compare_rgb_array_cpu_s_per_frame']:.3f} s")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
