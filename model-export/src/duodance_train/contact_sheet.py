"""A PNG a person can check: both dancers as stick figures over time, with the beat grid.

One block per take: a row of snapshots (side view, canonicalised at each snapshot so the lead
stands at 0 facing right, towards the follow; lead blue, follow red) on every fourth beat, labelled with its count, and under
it the summed foot speed with the beats marked (count 1 solid black, the pause counts 4 and 8
dashed grey, other beats dotted).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .constants import DIMS_PER_DANCER, FPS, PARENTS
from .kinematic_beats import BeatGrid, foot_speed
from .representation import canonicalize, positions_of

SNAPSHOTS = 8
COLOURS = {"lead": "tab:blue", "follow": "tab:red"}


def render(takes: list[tuple[str, np.ndarray, BeatGrid]], path: Path) -> None:
    """takes: ``(name, pair motion [T, 524], beat grid)``; writes a PNG to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(16, 3.6 * len(takes)), dpi=80)
    grid_spec = fig.add_gridspec(2 * len(takes), SNAPSHOTS, height_ratios=[2.2, 1] * len(takes), hspace=0.45)
    for row, (name, motion, grid) in enumerate(takes):
        beat_indices = np.nonzero(grid.counts == 1)[0]
        chosen = np.concatenate([[b, b + 4] for b in beat_indices])
        chosen = chosen[chosen < len(grid.beat_frames)][:SNAPSHOTS]
        for col, beat in enumerate(chosen):
            frame = int(grid.beat_frames[beat])
            ax = fig.add_subplot(grid_spec[2 * row, col])
            canon = canonicalize(motion[frame:frame + 1], 0)[0]
            for offset, role in ((0, "lead"), (DIMS_PER_DANCER, "follow")):
                joints = positions_of(canon[offset:offset + DIMS_PER_DANCER])
                for j, parent in enumerate(PARENTS):
                    if parent >= 0:
                        ax.plot(joints[[j, parent], 2], joints[[j, parent], 1], color=COLOURS[role], lw=1.5)
            ax.set_xlim(-0.7, 1.5)
            ax.set_ylim(-0.05, 1.9)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{frame / FPS:.1f} s, count {grid.counts[beat]}", fontsize=8)
        lead, follow = positions_of(motion[:, :DIMS_PER_DANCER]), positions_of(motion[:, DIMS_PER_DANCER:])
        speed = foot_speed([lead, follow])
        ax = fig.add_subplot(grid_spec[2 * row + 1, :])
        t = np.arange(len(speed)) / FPS
        shown = t < 12.0
        ax.plot(t[shown], speed[shown], color="k", lw=0.8)
        for frame, count in zip(grid.beat_frames, grid.counts):
            if frame / FPS >= 12.0:
                break
            style = {1: ("k", "-", 1.2), 4: ("0.5", "--", 1.0), 8: ("0.5", "--", 1.0)}.get(count, ("0.7", ":", 0.8))
            ax.axvline(frame / FPS, color=style[0], ls=style[1], lw=style[2])
        ax.set_xlim(0, 12)
        ax.set_ylabel("foot speed, m/s", fontsize=8)
        ax.set_title(f"take {name}: {grid.tempo_bpm:.1f} bpm; beats = foot landings (solid: count 1, dashed: 4 and 8); "
                     f"pause contrast {grid.pause_contrast:.2f}", fontsize=9)
    fig.suptitle("DuoDance salsa data: lead (blue) and follow (red), side view, lead canonicalised at each snapshot",
                 fontsize=11)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
