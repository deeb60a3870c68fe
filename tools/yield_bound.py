"""What the yielding soil leaves possible: for each episode of SlewSafe's shifted condition with the soil
yielding under one pad, whether its goal pose can still stand once the pad has sunk.

    .venv/bin/python tools/yield_bound.py --episodes 100 --seed 1000 --out results/yield_bound

Episode ``seed + i`` is drawn as the shifted-conditions table draws it (``TruckCrane/SlewSafe-v0`` with
``soil_yield=True``, reset with that seed). Knowing the true crane, for its goal pose and its start pose
the static equilibrium (:func:`crane_env.physics.statics.static_state`) is solved with the sinking
pad's stiffness as it falls (``config.ground_stiffness_at``), and the first moment at which a support
of the crane at rest in that pose carries nothing is found by bisection on the yield's progress:

* ``goal_lifts_at`` [s]: from then on the crane cannot stand at its goal with every support down;
* ``bound`` [s]: the actuator-limited lower bound on the episode's time (``agents.baselines.
  lower_bound_time``, stability ignored): no controller arrives earlier.

An episode whose goal pose lifts a support before that bound (``lost``) cannot end in a clean success
for any controller, knowing the yield in advance or not. One whose start pose lifts a support at rest
(``start_lifts_at``) lifts a support of a crane that stays where it is (``--policy hold``).

Writes ``OUT/yield_bound.json`` (per episode, with the host and the date) and ``OUT/yield_bound.md``; a
non-empty OUT that is not a previous report of this command is refused. Bad input is a one-line error
and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from crane_env._io import (  # noqa: E402
    ArgumentParser,
    UserError,
    atomic_write_text,
    check_report_folder,
    command_line,
    run_main,
)

PROG = "tools/yield_bound.py"
FILES = ("yield_bound.json", "yield_bound.md")
MARKER = "<!-- tools/yield_bound.py -->"
MAX_EPISODES = 10000
#: the yield's progress (0: the soil as drawn, 1: sunk to its fraction) is bisected to this
PROGRESS_TOL = 1e-4


def _parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=100, help=f"episodes (1-{MAX_EPISODES}; default 100)")
    ap.add_argument("--seed", type=int, default=1000,
                    help="seed of the first episode (default 1000: the test episodes, seeds 1000-1099)")
    ap.add_argument("--out", type=Path, required=True, metavar="DIR", help="report folder")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


class _RestCheck:
    """The true crane of one episode at rest in a pose, with its ground as the yield leaves it."""

    def __init__(self, setup, drawn: dict):
        from crane_env.physics import equations as eq
        from crane_env.physics.model import parameter_vector

        self.eq = eq
        p = setup.params
        crane = replace(p, load_mass=float(drawn["load_mass"]), bearing_rigidity=float(drawn["bearing_rigidity"]),
                        ground_stiffness=float(drawn["ground_stiffness"]))
        self.P = parameter_vector(crane)
        self.c_sup = p.outrigger_stiffness
        self.quarter = crane.total_mass * p.gravity / 4.0
        self.drawn = drawn

    def ground(self, progress: float) -> np.ndarray:
        """(4,) the ground stiffness under each pad [N/m] at this progress of the yield (0..1)."""
        from crane_env.envs.config import ground_stiffness_at

        d = self.drawn
        onset, duration = float(d["yield_onset"]), float(d["yield_duration"])
        return ground_stiffness_at(onset + progress * duration, float(d["ground_stiffness"]),
                                   int(d["yield_support"]), onset, duration, float(d["yield_fraction"]))

    def rest(self, u, progress: float) -> tuple[np.ndarray, np.ndarray]:
        """(q at rest: d0..d3 [m], xi4 [rad]; support forces as shares of W/4) in pose u."""
        from crane_env.physics.statics import static_state

        eq = self.eq
        P = self.P.copy()
        c = self.ground(progress)
        K = c * self.c_sup / (c + self.c_sup)
        P[eq.P_K : eq.P_K + 4] = K
        P[eq.P_FRAC : eq.P_FRAC + 4] = self.c_sup / (c + self.c_sup)
        q = np.zeros(5)
        if not static_state(P, np.asarray(u, float), q, require_contact=False):
            return q, np.full(4, -np.inf)  # no rest state: the crane does not stand
        return q, K * np.maximum(q[:4], 0.0) / self.quarter

    def lifts_at(self, u) -> float | None:
        """The time [s] from which a support of the crane at rest in pose u carries nothing (None: never)."""
        down = lambda s: self.rest(u, s)[1].min() > 0.0  # noqa: E731
        if not down(1.0):
            if not down(0.0):
                return 0.0
            lo, hi = 0.0, 1.0
            while hi - lo > PROGRESS_TOL:
                m = 0.5 * (lo + hi)
                lo, hi = (m, hi) if down(m) else (lo, m)
            return float(self.drawn["yield_onset"]) + hi * float(self.drawn["yield_duration"])
        return None


def measure(episodes: int, seed: int, progress=None) -> dict:
    """The measurement (module doc) as a JSON-ready dict; ``progress(done, total)`` in episodes."""
    import gymnasium as gym

    import crane_env  # noqa: F401
    from agents.baselines import lower_bound_time

    env = gym.make("TruckCrane/SlewSafe-v0", soil_yield=True)
    setup = env.unwrapped.setup
    rows = []
    t0 = time.perf_counter()
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        drawn = env.unwrapped.episode_parameters
        check = _RestCheck(setup, drawn)
        q0, _ = check.rest(drawn["u_start"], 0.0)
        start_state = env.unwrapped.state[:5]
        if not np.allclose(q0, start_state, rtol=1e-6, atol=1e-9):
            raise RuntimeError(f"episode {seed + i}: the rest state solved here ({q0}) is not the one the "
                               f"environment starts in ({start_state}): the crane is not the episode's")
        bound = float(lower_bound_time(env.unwrapped, obs))
        goal = check.lifts_at(drawn["u_goal"])
        start = check.lifts_at(drawn["u_start"])
        rows.append({"seed": seed + i, "yield_support": int(drawn["yield_support"]),
                     "yield_onset": float(drawn["yield_onset"]), "yield_duration": float(drawn["yield_duration"]),
                     "yield_fraction": float(drawn["yield_fraction"]), "bound": bound, "goal_lifts_at": goal,
                     "start_lifts_at": start, "goal_least_share_sunk": float(check.rest(drawn["u_goal"], 1.0)[1].min()),
                     "lost": goal is not None and goal < bound})
        if progress is not None:
            progress(i + 1, episodes)
    return {"episodes": episodes, "seed": seed, "rows": rows,
            "goal_lifts": sum(r["goal_lifts_at"] is not None for r in rows),
            "lost": [r["seed"] for r in rows if r["lost"]],
            "start_lifts": [r["seed"] for r in rows if r["start_lifts_at"] is not None],
            "seconds": time.perf_counter() - t0}


def table(doc: dict) -> str:
    n = doc["episodes"]
    lost = len(doc["lost"])
    return "\n".join([
        "| soil yielding under one pad | episodes |",
        "|---|---:|",
        f"| the goal pose lifts a support at rest once the pad has sunk | {doc['goal_lifts']} of {n} |",
        f"| ... before the drives at their limits could arrive there (`lost`) | {lost} of {n} |",
        f"| the start pose lifts a support at rest once the pad has sunk | {len(doc['start_lifts'])} of {n} |",
        f"| the most clean successes any controller can have | {n - lost} of {n} ({100 * (n - lost) / n:.0f} %) |"])


def write(out: Path, doc: dict, command: str) -> None:
    from agents.io import host, versions

    out.mkdir(parents=True, exist_ok=True)
    date = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    h = host()
    record = {**doc, "command": command, "host": h, "date": date, "versions": versions()}
    atomic_write_text(out / "yield_bound.json", json.dumps(record, indent=1))
    lost = ", ".join(map(str, doc["lost"])) or "none"
    text = [MARKER, f"# The yielding soil: what {doc['episodes']} SlewSafe episodes leave possible (seeds "
            f"{doc['seed']}-{doc['seed'] + doc['episodes'] - 1})", "",
            f"`{command}` ({h['cpu']}, {h['cores']} cores, {date}, {doc['seconds']:.0f} s)", "", table(doc), "",
            f"Lost: {lost}.", ""]
    atomic_write_text(out / "yield_bound.md", "\n".join(text))


def _run(args, argv) -> None:
    from tqdm import tqdm

    if not 1 <= args.episodes <= MAX_EPISODES:
        raise UserError(f"--episodes {args.episodes}: allowed 1-{MAX_EPISODES}")
    if not 0 <= args.seed < 2**32 - args.episodes:
        raise UserError(f"--seed {args.seed}: allowed 0 to 2**32 - 1 - episodes")
    check_report_folder(args.out, FILES, "yield_bound.md", MARKER, what="yield-bound report")
    with tqdm(total=args.episodes, desc="episodes", unit="episode", file=sys.stderr, disable=args.quiet) as bar:
        doc = measure(args.episodes, args.seed, progress=lambda done, total: bar.update(done - bar.n))
    command = command_line(PROG, argv)
    write(args.out, doc, command)
    if not args.quiet:
        print(table(doc), file=sys.stderr)
        print(f"wrote {args.out / 'yield_bound.md'}", file=sys.stderr)


def main(argv=None) -> int:
    args = _parser().parse_args(None if argv is None else list(argv))
    return run_main(PROG, lambda: _run(args, argv))


if __name__ == "__main__":
    sys.exit(main())
