"""The figures, drawn on matplotlib's Agg canvas (no display, no pyplot state shared
between calls). Every PNG has a stated size in pixels (``SIZES``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..assistant.causes import Cause
from ..robot.screen import ACTION_LEVEL_COLOURS, NO_DATA_COLOUR
from .data import CAUSE_LABELS, MODES, ExperimentData, RecordingData, action_level_of_score

DPI = 100
SIZES: dict[str, tuple[int, int]] = {  # (width, height) in pixels
    "grand_score": (1400, 520),
    "rula_timeline": (1400, 600),
    "action_levels": (900, 450),
    "targets": (900, 560),
}
CAUSE_COLOURS = {
    Cause.UPPER_ARM_SAGITTAL: "#1f77b4", Cause.UPPER_ARM_CORONAL: "#9467bd",
    Cause.LOWER_ARM_SAGITTAL: "#17becf", Cause.LOWER_ARM_TRANSVERSAL: "#8c564b",
    Cause.WRIST_TRANSVERSAL: "#e377c2", Cause.WRIST_SAGITTAL: "#bcbd22",
}
LEVEL_TEXT = {1: "1 acceptable", 2: "2 investigate", 3: "3 change soon",
              4: "4 change now", 0: "not scored"}
MODE_TEXT = {"human_only": "human only", "robot_assisted": "robot assisted"}
MODE_COLOURS = {"human_only": "#c0504d", "robot_assisted": "#4f81bd"}


def _figure(name: str) -> Figure:
    w, h = SIZES[name]
    return Figure(figsize=(w / DPI, h / DPI), dpi=DPI)


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=DPI, format="png")  # no bbox_inches: keep the stated size
    return path


def rula_timeline(d: RecordingData, path: Path) -> Path:
    """Arm/wrist score over time on action-level bands, the active cause as a strip
    below it, and each decision marked with its cause."""
    fig = _figure("rula_timeline")
    gs = fig.add_gridspec(2, 1, height_ratios=(5, 1), hspace=0.08, left=0.06, right=0.82,
                          top=0.9, bottom=0.1)
    ax = fig.add_subplot(gs[0])
    ax_c = fig.add_subplot(gs[1], sharex=ax)
    t = d.t - d.t0
    score = np.where(d.valid, d.arm_score, np.nan).astype(float)
    top = max(4.0, float(np.nanmax(score)) + 1.0) if np.any(d.valid) else 4.0
    # RULA defines action levels on the grand score only: the arm/wrist score (table A,
    # 1-9) is shown on its own scale, with the assistant's threshold as the one mark.
    ax.axhspan(0.5, d.threshold - 0.5, color=ACTION_LEVEL_COLOURS[1], alpha=0.13, lw=0)
    ax.axhline(d.threshold - 0.5, color="0.35", ls=":", lw=1)
    ax.text(0.0, d.threshold - 0.45, f" assistant threshold: score >= {d.threshold}",
            color="0.35", fontsize=8, va="bottom", transform=ax.get_yaxis_transform())
    if t.size:
        ax.step(t, score, where="post", color="black", lw=1.2, label="arm/wrist score")
        gaps = ~d.valid
        if np.any(gaps):
            ax.fill_between(t, 0, 0.5, where=gaps, step="post", color=NO_DATA_COLOUR,
                            alpha=0.6, lw=0, label="not scored")
    for i, (td, cause) in enumerate(zip(d.decisions.t, d.decisions.cause, strict=True)):
        c = Cause[cause]
        x = td - d.t0
        ax.axvline(x, color=CAUSE_COLOURS[c], lw=1.5, alpha=0.9)
        ax.text(x, top - 0.15 - 0.45 * (i % 3), f" {i + 1}: {CAUSE_LABELS[c]}", fontsize=7.5,
                color=CAUSE_COLOURS[c], va="top", ha="left", rotation=0,
                bbox={"facecolor": "white", "alpha": 0.7, "lw": 0, "pad": 1})
    ax.set_ylim(0, top)
    ax.set_ylabel("RULA arm/wrist score (table A)")
    ax.set_yticks(range(0, int(top) + 1))
    ax.tick_params(labelbottom=False)
    title = f"RULA arm/wrist score (table A, 1-9) over time - {d.path.name}"
    if not d.complete:
        title += " (recording interrupted)"
    ax.set_title(title, fontsize=11)
    # cause strip
    present: list[Cause] = []
    if t.size:
        ends = np.append(t[1:], t[-1] + 0.01)
        for c in Cause:
            on = d.cause == int(c)
            if np.any(on):
                present.append(c)
                ax_c.broken_barh(list(zip(t[on], np.minimum(ends[on] - t[on], 0.25),
                                          strict=True)), (0, 1), color=CAUSE_COLOURS[c], lw=0)
    ax_c.set_yticks([])
    ax_c.set_ylabel("cause", rotation=0, ha="right", va="center", fontsize=9)
    ax_c.set_xlabel("time (s)")
    ax_c.set_xlim(0, max(float(t[-1]) if t.size else 1.0, 1e-3))
    handles = [Patch(color=ACTION_LEVEL_COLOURS[1], alpha=0.35,
                     label=f"below the threshold ({d.threshold})")]
    handles += [Patch(color=CAUSE_COLOURS[c], label=CAUSE_LABELS[c]) for c in present]
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(0.83, 0.5), fontsize=8,
               frameon=False, title="bands / causes", title_fontsize=9)
    return _save(fig, path)


ARM_STYLES = {"right": "-", "left": "--"}


def grand_score(d: RecordingData, path: Path) -> Path:
    """The RULA grand score (table C, 1-7) over time on its action-level bands (1-2, 3-4,
    5-6, 7: McAtamney & Corlett 1993), one line per scored arm."""
    fig = _figure("grand_score")
    ax = fig.add_axes((0.06, 0.12, 0.76, 0.78))
    for lo, hi, lv in ((0.5, 2.5, 1), (2.5, 4.5, 2), (4.5, 6.5, 3), (6.5, 7.5, 4)):
        ax.axhspan(lo, hi, color=ACTION_LEVEL_COLOURS[lv], alpha=0.18, lw=0)
    t = d.t - d.t0
    arms = d.scored_arms() or [None]
    for arm in arms:
        sel = d._arm_mask(arm)
        ok = d.valid & (d.grand > 0) if d.grand.size == d.t.size else np.zeros(t.shape, bool)
        g = np.where(ok, d.grand, np.nan).astype(float)
        if t.size:
            order = np.argsort(t[sel], kind="stable")
            ax.step(t[sel][order], g[sel][order], where="post", color="black", lw=1.3,
                    ls=ARM_STYLES.get(str(arm), "-"), label=f"{arm or ''} arm grand score")
    ax.set_ylim(0, 7.6)
    ax.set_yticks(range(1, 8))
    ax.set_xlim(0, max(float(t.max()) if t.size else 1.0, 1e-3))
    ax.set_ylabel("RULA grand score (table C)")
    ax.set_xlabel("time (s)")
    ax.set_title(f"RULA grand score over time - {d.path.name}", fontsize=11)
    handles = [Patch(color=ACTION_LEVEL_COLOURS[k], alpha=0.45, label=f"action level "
                     f"{LEVEL_TEXT[k]}") for k in (1, 2, 3, 4)]
    lines, _ = ax.get_legend_handles_labels()
    fig.legend(handles=handles + lines, loc="center left", bbox_to_anchor=(0.83, 0.5),
               fontsize=8, frameon=False, title="action levels", title_fontsize=9)
    return _save(fig, path)


def action_levels(d: RecordingData, path: Path) -> Path:
    """Time spent in each action level of the grand score (and not scored)."""
    fig = _figure("action_levels")
    ax = fig.add_axes((0.2, 0.15, 0.72, 0.72))
    per = d.time_per_grand_level()
    total = sum(per.values()) or 1.0
    keys = [1, 2, 3, 4, 0]
    vals = [per[k] for k in keys]
    colours = [ACTION_LEVEL_COLOURS.get(k, NO_DATA_COLOUR) for k in keys]
    y = np.arange(len(keys))[::-1]
    ax.barh(y, vals, color=colours)
    for yi, v in zip(y, vals, strict=True):
        ax.text(v, yi, f" {v:.1f} s ({100 * v / total:.0f}%)", va="center", fontsize=9)
    ax.set_yticks(y, [f"level {LEVEL_TEXT[k]}" if k else LEVEL_TEXT[k] for k in keys])
    ax.set_xlim(0, max(vals) * 1.3 if max(vals) > 0 else 1.0)
    ax.set_xlabel("time (s)")
    ax.set_title("Time per RULA action level (of the grand score)", fontsize=11)
    return _save(fig, path)


def targets(e: ExperimentData, path: Path) -> Path:
    """Mean arm/wrist score per target, human only vs robot assisted (paper, Fig. 9)."""
    fig = _figure("targets")
    ax = fig.add_axes((0.1, 0.13, 0.86, 0.75))
    names = sorted(set(e.mean[MODES[0]]) | set(e.mean[MODES[1]]),
                   key=lambda s: (len(s), s))
    x = np.arange(len(names))
    w = 0.38
    for i, mode in enumerate(MODES):
        vals = [e.mean[mode].get(n, math.nan) for n in names]
        err = [e.spread[mode].get(n, math.nan) for n in names]
        has_err = any(math.isfinite(v) for v in err)
        bars = ax.bar(x + (i - 0.5) * w, vals, w, color=MODE_COLOURS[mode],
                      label=MODE_TEXT[mode],
                      yerr=[0 if not math.isfinite(v) else v for v in err] if has_err else None,
                      capsize=3)
        for b, v in zip(bars, vals, strict=True):
            if math.isfinite(v):
                ax.text(b.get_x() + b.get_width() / 2, v, f"{v:.2f}", ha="center",
                        va="bottom", fontsize=8)
    ax.set_xticks(x, [f"target {n}" for n in names])
    finite = [v for m in MODES for v in e.mean[m].values() if math.isfinite(v)]
    ax.set_ylim(0, max(3.5, (max(finite) if finite else 0) + 0.6))
    ax.set_ylabel("mean RULA arm/wrist score")
    ax.set_title("RULA per target: human only vs robot assisted", fontsize=11)
    ax.legend(frameon=False)
    ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
    return _save(fig, path)


def write_figures(data: RecordingData | ExperimentData, out_dir: Path) -> dict[str, Path]:
    """Every figure that fits the input, as PNGs in ``out_dir``: name -> path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if isinstance(data, ExperimentData):
        return {"targets": targets(data, out_dir / "targets.png")}
    return {"grand_score": grand_score(data, out_dir / "grand_score.png"),
            "rula_timeline": rula_timeline(data, out_dir / "rula_timeline.png"),
            "action_levels": action_levels(data, out_dir / "action_levels.png")}


__all__ = ["SIZES", "action_level_of_score", "action_levels", "grand_score", "rula_timeline",
           "targets",
           "write_figures"]
