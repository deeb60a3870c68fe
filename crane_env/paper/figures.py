"""The paper's Figs. 6-11 redrawn from the model's runs (matplotlib, Agg backend), each PNG
written atomically."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._io import atomic_save
from ..physics.profiles import OPERATING_NAMES
from .cases import C_L_EQUAL, FIGURE_FILES, PAPER_FIGURES
from .runs import Run, _find

_OP_LABEL = {"theta1": ("theta1 [deg]", True), "theta2": ("theta2 [deg]", True),
             "eta1": ("eta1 boom length [m]", False), "eta2": ("eta2 rope [m]", False),
             "eta3": ("eta3 travel [m]", False), "eta4": ("eta4 travel [m]", False)}
_MOVING = {"slewing": "theta1", "boom_raising": "theta2", "telescoping": "eta1",
           "load_lifting": "eta2", "travel": "eta3"}
_TITLES = {
    "boom_raising": "Fig. 8: xi4(t), boom raising",
    "telescoping": "Fig. 9: xi4(t), telescoping",
    "load_lifting": "Fig. 10: xi4(t), load lifting",
    "travel": "Fig. 11: xi4(t), travel on tyres",
}


def _operating_axis(ax, r: Run, color="0.55"):
    name = _MOVING[r.pc.case]
    k = OPERATING_NAMES.index(name)
    label, angle = _OP_LABEL[name]
    v = np.degrees(r.res.u[:, k]) if angle else r.res.u[:, k]
    ax2 = ax.twinx()
    ax2.plot(r.res.t, v, color=color, ls=":", lw=1.2)
    ax2.set_ylabel(label, color=color)
    ax2.tick_params(axis="y", colors=color)
    return ax2


def make_figures(runs: Sequence[Run], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    slew = sorted((r for r in runs if r.pc.case == "slewing"), key=lambda r: r.pc.c_L)
    roman = ["I", "II", "III", "IV", "V"]

    # Fig. 6
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, r in enumerate(slew):
        ax.plot(r.res.t, np.degrees(r.res.xi4), lw=1.6,
                label=f"{roman[i]}  c_L = {r.pc.c_L:.2g} Nm/rad")
    ax.axhline(0.8, color="k", ls="--", lw=0.8, label="paper: xi4 < 0.8 deg for c_L >= 5e7")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("xi4 [deg]")
    ax.set_title("Fig. 6: xi4(t), slewing (3 t, theta2 = 45 deg, 0.0675 rad/s)")
    _operating_axis(ax, slew[0])
    _legend_below(ax)
    ax.grid(alpha=0.3)
    written.append(_save(fig, out / FIGURE_FILES["fig06"]))

    # Fig. 7
    fig, axs = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    pair = [r for r in slew if r.pc.c_L in (1.0e7, 5.0e7)]
    for j, ax in enumerate(axs):
        for i, r in enumerate(pair):
            ax.plot(r.res.t, 1e3 * r.res.xi[:, j], lw=1.6,
                    label=f"{roman[i]}  c_L = {r.pc.c_L:.2g} Nm/rad")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_ylabel(f"xi{j} [mm]")
        ax.grid(alpha=0.3)
    axs[0].axhline(-2.79, color="C0", ls="--", lw=0.8, label="paper xi0,min at 1e7: -2.79 mm")
    axs[0].axhline(0.12, color="C1", ls="--", lw=0.8, label="paper xi0,min at 5e7: +0.12 mm")
    axs[0].legend(loc="upper right", fontsize=8, framealpha=0.9)
    axs[0].set_title("Fig. 7: ground deflection under S0 (rear left) and S1 (front left), slewing")
    axs[1].set_xlabel("t [s]")
    _operating_axis(axs[1], pair[0])
    written.append(_save(fig, out / FIGURE_FILES["fig07"]))

    # Figs. 8-11
    paper_max = {f.case: f.value for f in PAPER_FIGURES if f.quantity == "max_abs_xi4_deg" and f.value}
    s5 = _find(runs, "slewing", C_L_EQUAL)
    for key, case in zip(("fig08", "fig09", "fig10", "fig11"), _TITLES, strict=True):
        r = _find(runs, case, C_L_EQUAL)
        fig, ax = plt.subplots(figsize=(8, 4.5))
        ax.plot(r.res.t, np.degrees(r.res.xi4), lw=1.6, label=f"model, c_L = {r.pc.c_L:.2g} Nm/rad")
        if case == "boom_raising":
            ref = 1.67 * s5.metrics["max_abs_xi4_deg"]
            ax.axhline(ref, color="k", ls="--", lw=0.8,
                       label=f"paper: 67 % above slewing ({ref:.2f} deg with the model's slewing)")
        elif case in paper_max:
            ax.axhline(paper_max[case], color="k", ls="--", lw=0.8,
                       label=f"paper: max xi4 = {paper_max[case]} deg")
        ax.axhline(s5.metrics["max_abs_xi4_deg"], color="C2", ls="-.", lw=0.8,
                   label="model, slewing at the same c_L (max)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("xi4 [deg]")
        ax.set_title(f"{_TITLES[case]} ({r.pc.load_mass / 1000:g} t, {r.pc.supports})")
        _operating_axis(ax, r)
        _legend_below(ax)
        ax.grid(alpha=0.3)
        written.append(_save(fig, out / FIGURE_FILES[key]))
    return written


def _legend_below(ax) -> None:
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=8, frameon=False)


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    atomic_save(lambda p: fig.savefig(p, dpi=110, bbox_inches="tight"), path)
    plt.close(fig)
    return path
