"""The README's picture of a lifted support: one ``render_mode="rgb_array"`` frame, reproducibly.

    python tools/render_lifted.py                       # -> docs/img/render_lifted.png (make render-png)
    python tools/render_lifted.py --out frame.png --policy feedback --seed 0

Runs the baseline ``--policy`` (default max-rate, the paper's profile at the actuator limits) on
``TruckCrane/Slew-v0`` from ``reset(seed=S)``, S = --seed, --seed + 1, ... until an episode lifts
a support, then replays that episode to the control period in which the lifted support is highest
(the most negative ground deflection) and writes that frame as PNG. Deterministic: the same
arguments give the same picture.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def deepest_lift(env, policy, seed: int) -> tuple[int, float]:
    """(control period, xi [m]) of the most negative ground deflection of the episode; period -1
    when no support lifts."""
    base = env.unwrapped
    obs, _ = env.reset(seed=seed)
    best, when, k = 0.0, -1, 0
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, term, trunc, _ = env.step(action)
        k += 1
        xi = base.decode_observation(obs)["xi"]
        if xi.min() < best:
            best, when = float(xi.min()), k
        if term or trunc:
            return when, best


def main(argv=None) -> int:
    from crane_env._io import ArgumentParser

    ap = ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "docs" / "img" / "render_lifted.png"))
    ap.add_argument("--policy", default="max-rate", help="baseline name (agents.baselines.BASELINES)")
    ap.add_argument("--seed", type=int, default=0, help="first seed tried (default %(default)s)")
    ap.add_argument("--tries", type=int, default=50, help="seeds tried (default %(default)s)")
    args = ap.parse_args(argv)

    import gymnasium as gym

    import crane_env  # noqa: F401
    from agents.baselines import BASELINES
    from agents.io import UserError, atomic_save, run_main
    from crane_env._io import check_writable

    def body() -> None:
        if args.policy not in BASELINES:
            raise UserError(f"unknown baseline {args.policy!r}; allowed: {', '.join(BASELINES)}")
        if args.seed < 0 or args.tries < 1:
            raise UserError(f"--seed must be >= 0 and --tries >= 1, got {args.seed} and {args.tries}")
        if Path(args.out).is_dir():
            raise UserError(f"--out {args.out} is a folder; give the PNG file's name")
        if Path(args.out).suffix.lower() != ".png":
            raise UserError(f"--out {args.out}: give a .png file name")
        check_writable(Path(args.out).parent, "--out")
        env = gym.make("TruckCrane/Slew-v0", render_mode="rgb_array")
        policy = BASELINES[BASELINES.canonical(args.policy)](env)
        for seed in range(args.seed, args.seed + args.tries):
            when, xi = deepest_lift(env, policy, seed)
            if when > 0:
                break
        else:
            raise UserError(f"{args.policy} lifts no support in seeds {args.seed}..{args.seed + args.tries - 1}")
        obs, _ = env.reset(seed=seed)
        for _ in range(when):
            action, _ = policy.predict(obs, deterministic=True)
            obs, *_ = env.step(action)
        frame = env.render()
        env.close()
        from PIL import Image

        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_save(lambda p: Image.fromarray(np.asarray(frame)).save(p, format="PNG", optimize=True), out)
        print(f"{out}: {args.policy}, seed {seed}, t = {when * env.unwrapped.config.dt:.1f} s, "
              f"lift {-xi * 1e3:.2f} mm")

    return run_main("tools/render_lifted.py", body)


if __name__ == "__main__":
    raise SystemExit(main())
