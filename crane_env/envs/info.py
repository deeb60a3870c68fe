"""What a control period returns besides the observation, declared once.

The compiled step (:func:`crane_env.envs.core.step_returns`) hands back three records per batch of
cranes, one column per crane: ``F`` (float64, rows ``R_*``), ``B`` (bool, rows ``B_*``) and ``K``
(int64, rows ``K_*``). :data:`INFO` declares every ``info`` entry of the environments as a row range of
one of them; the single environment's info (Python scalars, :func:`single_info`), the batched one's
(arrays, :func:`vector_info`), Gymnasium's ``_key`` masks and the Stable-Baselines3 adapter's per-crane
dicts are all built from it.

The cost (Safety-Gymnasium's convention): ``info["cost"]`` is 1.0 for a control period in which a
support lifted (the period's stability class is conditionally stable or worse), else 0.0;
``info["constraint_values"]`` is each support's lift-off height in the period, ``max(0, -min xi_i)``
[m] (0 in contact). Both are computed once, in the compiled step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crane_env.physics.equations import N_SUPPORTS
from crane_env.physics.layout import Layout
from crane_env.physics.stability import STABILITY_NAMES

# ------------------------------------------------------------------------------------------------
# the step's return records
# ------------------------------------------------------------------------------------------------
F_LAYOUT = Layout("step returns (float)")
R_REWARD = F_LAYOUT.field()  # reward of the period
R_COST = F_LAYOUT.field()  # 1.0 when a support lifted in the period (module doc)
R_LIFTED = F_LAYOUT.field(N_SUPPORTS)  # lift-off heights max(0, -min xi_i) over the period [m]
R_FORCE = F_LAYOUT.field(N_SUPPORTS)  # support forces at the period's end [N]
R_MINXI = F_LAYOUT.field(N_SUPPORTS)  # min xi_i since reset [m]
R_MAXTILT = F_LAYOUT.field()  # max |xi4| since reset [rad]
R_TIME = F_LAYOUT.field()  # time since reset [s]
R_R_TIME = F_LAYOUT.field()  # the four reward terms
R_R_PROG = F_LAYOUT.field()
R_R_STAB = F_LAYOUT.field()
R_R_SUCC = F_LAYOUT.field()
R_SIZE = F_LAYOUT.seal(globals(), "R_")

B_LAYOUT = Layout("step returns (flags)")
B_TERM = B_LAYOUT.field()  # terminated
B_TRUNC = B_LAYOUT.field()  # truncated
B_SUCCESS = B_LAYOUT.field()  # goal reached and stopped
B_DIVERGED = B_LAYOUT.field()  # the integration failed (counted as tipped over)
B_DONE = B_LAYOUT.field()  # terminated or truncated
B_SIZE = B_LAYOUT.seal(globals(), "B_")

K_LAYOUT = Layout("step returns (classes)")
K_CLASS = K_LAYOUT.field()  # stability class of the period (0, 1, 2)
K_WORST = K_LAYOUT.field()  # worst stability class since reset
K_SIZE = K_LAYOUT.seal(globals(), "K_")


@dataclass(frozen=True)
class InfoEntry:
    """One ``info`` entry: ``record[row : row + length]`` of the step's returns."""

    name: str
    record: str  # "F", "B" or "K"
    row: int
    length: int  # 1: a scalar per crane
    description: str
    names: bool = False  # a class read as its name (STABILITY_NAMES)
    sb3: bool = False  # copied into the Stable-Baselines3 adapter's per-crane info dicts


_I = InfoEntry
#: every step's info entries (TruckCraneEnv's docstring lists them)
INFO = (
    _I("cost", "F", R_COST, 1, "1.0 when a support lifted in the period, else 0.0 (module doc)", sb3=True),
    _I("constraint_values", "F", R_LIFTED, N_SUPPORTS, "each support's lift-off height in the period [m]"),
    _I("stability", "K", K_CLASS, 1, "'stable', 'conditionally_stable' or 'unstable' in the period", names=True,
       sb3=True),
    _I("stability_class", "K", K_CLASS, 1, "0, 1 or 2 supports lifted at once in the period", sb3=True),
    _I("worst_stability", "K", K_WORST, 1, "the worst stability since reset", names=True, sb3=True),
    _I("support_forces", "F", R_FORCE, N_SUPPORTS, "support forces F0..F3 at the period's end [N]", sb3=True),
    _I("min_xi", "F", R_MINXI, N_SUPPORTS, "each support's smallest ground deflection since reset [m]", sb3=True),
    _I("max_tilt", "F", R_MAXTILT, 1, "the largest |xi4| since reset [rad]"),
    _I("time", "F", R_TIME, 1, "time since reset [s]", sb3=True),
    _I("is_success", "B", B_SUCCESS, 1, "goal reached and stopped", sb3=True),
    _I("diverged", "B", B_DIVERGED, 1, "the integration failed (the crane tipped far beyond the model's range)"),
    _I("reward_time", "F", R_R_TIME, 1, "the reward's time term"),
    _I("reward_progress", "F", R_R_PROG, 1, "the reward's progress term"),
    _I("reward_stability", "F", R_R_STAB, 1, "the reward's stability term"),
    _I("reward_success", "F", R_R_SUCC, 1, "the reward's success term"),
)
del _I
INFO_KEYS = tuple(e.name for e in INFO)
#: Gymnasium's ``_key`` masks of the batched info (every crane has every entry)
INFO_MASKS = tuple("_" + k for k in INFO_KEYS)
#: the entries the Stable-Baselines3 adapter copies per crane
SB3_INFO_KEYS = tuple(e.name for e in INFO if e.sb3)

_NAMES = np.array(STABILITY_NAMES, dtype=object)


def vector_info(F: np.ndarray, B: np.ndarray, K: np.ndarray) -> dict[str, np.ndarray]:
    """The batched environment's info: one array per entry, one row per crane (fresh arrays or views
    of the fresh return records)."""
    rec = {"F": F, "B": B, "K": K}
    out = {}
    for e in INFO:
        r = rec[e.record]
        v = r[e.row] if e.length == 1 else r[e.row : e.row + e.length].T
        out[e.name] = _NAMES[v] if e.names else v
    return out


def single_records() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return records (F, B, K) of one crane, to be filled by the compiled step."""
    return np.zeros((R_SIZE, 1)), np.zeros((B_SIZE, 1), np.bool_), np.zeros((K_SIZE, 1), np.int64)


def _single_builder(step: bool):
    """The single environment's info builder, generated from :data:`INFO` (a dict display of the
    entries read from the records' Python values: a few hundred nanoseconds where a loop over the
    declaration costs microseconds); ``step``: the reward and the done flags first."""
    lines = ["def build(F, B, K):", "    f = F[:, 0].tolist()", "    b = B[:, 0].tolist()", "    k = K[:, 0].tolist()",
             "    return {"]
    if step:
        lines += [f"        'reward': f[{R_REWARD}],", f"        'terminated': b[{B_TERM}],",
                  f"        'truncated': b[{B_TRUNC}],"]
    for e in INFO:
        var = e.record.lower()
        if e.length != 1:
            expr = f"{e.record}[{e.row}:{e.row + e.length}, 0].copy()"
        elif e.names:
            expr = f"NAMES[{var}[{e.row}]]"
        else:
            expr = f"{var}[{e.row}]"
        lines.append(f"        {e.name!r}: {expr},")
    lines.append("    }")
    namespace = {"NAMES": STABILITY_NAMES}
    exec("\n".join(lines), namespace)  # noqa: S102  (generated from the declaration above)
    return namespace["build"]


#: the single environment's info of a crane's return records (one column each): Python floats, bools
#: and ints, (4,) arrays for the per-support entries, class names for the classes
single_info = _single_builder(step=False)
#: the same with ``reward``, ``terminated`` and ``truncated`` first (popped by the environment's step)
single_step_info = _single_builder(step=True)
