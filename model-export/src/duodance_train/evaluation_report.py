"""EVALUATION.md and its plots from an :class:`evaluate.EvaluationResult`: every number in the
report comes from the result object, nothing is typed in by hand.

Layout of the report: header (command, commit, model and training card, sampling settings,
machine), the judged criteria (the bar a shipped model meets) with met / not met, where the model
falls short, the conditioning test, then per music set a rhythm table and a quality table with the
real-motion row first, the plots (``tempo.png``: per-clip step tempo against music tempo; ``frames.png``: stick
figures of generated frames beside real ones) and the definitions.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from . import motion_tempo as tempo
from .constants import FPS, PARENTS
from .evaluate import ALL_TABLE, HELD_OUT_TABLE, NO_MUSIC_GUIDANCE, EvaluationResult, row_label
from .evaluation_scoring import BOOTSTRAP_RESAMPLES, RowScores, couple_positions
from .representation import canonicalize


@dataclass(frozen=True)
class Criterion:
    """One judged criterion of a shipped model, checked against the numbers."""

    name: str
    target: str
    measured: str
    met: bool


def _fmt(value: float | None, digits: int = 2) -> str:
    if value is None or not np.isfinite(value):
        return "–"
    return f"{value:.{digits}f}"


def _interval(iv: tempo.Interval) -> str:
    return f"{iv.estimate:+.2f} [{iv.low:+.2f}, {iv.high:+.2f}]"


def _pooled(result: EvaluationResult) -> list[RowScores]:
    return result.tables.get(ALL_TABLE) or result.tables[HELD_OUT_TABLE]


def criteria(result: EvaluationResult) -> list[Criterion]:
    """The evaluation's acceptance criteria (the bar a shipped model meets), each met or not at the
    headline guidance: rhythm on all music pooled; FID, smoothness and partnering on the held-out
    table, whose songs are the real row's songs."""
    table = _pooled(result)
    real, model = table[0], table[1]
    held_out = result.tables[HELD_OUT_TABLE][1]
    no_music = next((r for r in table if r.label == row_label(NO_MUSIC_GUIDANCE)), None)
    out = [
        Criterion("tempo following", "≥ 0.50 of clips", f"{model.tempo_fraction:.2f} "
                  f"(real {real.tempo_fraction:.2f}"
                  + (f", no music {no_music.tempo_fraction:.2f})" if no_music else ")"),
                  model.tempo_fraction >= 0.50),
        Criterion("beat locking (PLV)", "≥ 0.15", f"{model.plv:.3f} (real {real.plv:.3f})",
                  model.plv >= 0.15),
        Criterion("matched beats shuffled music (PLV)", "95% interval of the difference > 0",
                  _interval(model.plv_gap), model.plv_gap.low > 0),
        Criterion("smoothness", "acceleration ≤ 1.5× real",
                  f"{held_out.acceleration:.1f} m/s² = {held_out.acceleration / real.acceleration:.2f}× real",
                  held_out.acceleration <= 1.5 * real.acceleration),
        Criterion("FID_k", "≤ 2× ground truth (test vs train)",
                  f"{held_out.fid_k:.1f} vs {real.fid_k:.1f}", held_out.fid_k <= 2 * real.fid_k),
        Criterion("FID_g", "≤ 2× ground truth (test vs train)",
                  f"{held_out.fid_g:.1f} vs {real.fid_g:.1f}", held_out.fid_g <= 2 * real.fid_g),
        Criterion("hand contact", "within 25% of ground truth",
                  f"{held_out.hand_contact_pct:.1f}% vs {real.hand_contact_pct:.1f}%",
                  abs(held_out.hand_contact_pct - real.hand_contact_pct)
                  <= 0.25 * real.hand_contact_pct),
        Criterion("cross-penetration", "≤ ground truth + 1 point",
                  f"{held_out.penetration_pct:.1f}% vs {real.penetration_pct:.1f}%",
                  held_out.penetration_pct <= real.penetration_pct + 1.0),
    ]
    return out


def observations(result: EvaluationResult) -> list[str]:
    """Weaknesses the judged list does not name, read off the numbers of the pooled table."""
    table = _pooled(result)
    model = table[1]
    no_music = next((r for r in table if r.label == row_label(NO_MUSIC_GUIDANCE)), None)
    notes = []
    if no_music is not None and model is not no_music:
        if model.tempo_fraction <= no_music.tempo_fraction + 0.05:
            notes.append(f"tempo following with music ({model.tempo_fraction:.2f}) is no better than "
                         f"without it ({no_music.tempo_fraction:.2f})")
        if np.isfinite(model.plv) and np.isfinite(no_music.plv) and model.plv <= no_music.plv + 0.02:
            notes.append(f"beat locking with music (PLV {model.plv:.3f}) is no better than without it "
                         f"({no_music.plv:.3f})")
    cond = result.conditioning
    if cond.seed_to_seed_m and np.isfinite(cond.with_vs_without_m) \
            and cond.with_vs_without_m < 0.5 * cond.seed_to_seed_m:
        notes.append(f"the audio moves the motion less ({cond.with_vs_without_m:.3f} m) than half of "
                     f"what the noise does ({cond.seed_to_seed_m:.3f} m): it barely steers")
    if model.bas > table[0].bas + 0.1 and model.acceleration > 1.5 * table[0].acceleration:
        notes.append(f"BAS ({model.bas:.2f} vs real {table[0].bas:.2f}) is inflated by jitter, "
                     "not earned by beat locking")
    return notes


SWEEP_DIR = Path(__file__).resolve().parents[3] / "docs" / "eval"
SERVED_SWEEP_TABLE = "model, served"


def sweep_shortfalls(model_name: str, link: Callable[[Path], str], sweep_dir: Path = SWEEP_DIR) -> list[str]:
    """The report's lines on the model's tempo sweep (real recordings stretched across 60–199 bpm,
    the extra songs: ``tempo_sweep``), from the ``tempo-sweep-NAME.json`` its run wrote: the served
    rows' shortfalls, since this protocol's songs resemble the training pairs and the sweep's do
    not. ``link`` makes a path relative to the report."""
    path = sweep_dir / f"tempo-sweep-{model_name}.json"
    if not path.exists():
        return [f"- No tempo sweep on record for this model (`{path.name}`): this protocol alone does not "
                "show how it dances real music across tempi (`python -m duodance_train.tempo_sweep`)."]
    import json

    tables = json.loads(path.read_text())
    table = SERVED_SWEEP_TABLE if SERVED_SWEEP_TABLE in tables else "model"
    rows = tables[table]
    bands = [r for r in rows if "–" in r["row"]]
    short = [r for r in rows if r["fails"]]
    report = link(path.with_suffix(".md"))
    lines = [f"- **Real music across tempi** ([tempo sweep]({report}), rows `{table}`): every criterion in "
             f"{sum(not r['fails'] for r in bands)} of {len(bands)} 10-bpm bands and "
             f"{sum(not r['fails'] for r in rows if r not in bands)} of {len(rows) - len(bands)} extra songs."]
    lines += [f"  - {r['row']}: {', '.join(r['fails'])}" for r in short]
    return lines


def _table(rows: list[RowScores], columns: list[tuple[str, Callable[[RowScores], str]]]) -> list[str]:
    """A Markdown table: the row label, then one cell per (header, cell of a row) column."""
    lines = ["| row | " + " | ".join(header for header, _ in columns) + " |", "|---|" + "---|" * len(columns)]
    lines += ["| " + " | ".join([r.label] + [cell(r) for _, cell in columns]) + " |" for r in rows]
    return lines


def _rhythm_table(rows: list[RowScores]) -> list[str]:
    return _table(rows, [
        ("clips", lambda r: f"{r.clips}"),
        ("tempo within 5%", lambda r: f"{r.tempo_fraction:.2f}"),
        ("shuffled", lambda r: f"{r.tempo_fraction_shuffled:.2f}"),
        ("matched − shuffled [95% CI]", lambda r: _interval(r.tempo_gap)),
        ("PLV", lambda r: f"{r.plv:.3f}"),
        ("shuffled", lambda r: f"{r.plv_shuffled:.3f}"),
        ("matched − shuffled [95% CI]", lambda r: _interval(r.plv_gap)),
        ("BAS", lambda r: f"{r.bas:.3f}"),
        ("accel m/s²", lambda r: f"{r.acceleration:.1f}"),
    ])


def _quality_table(rows: list[RowScores]) -> list[str]:
    return _table(rows, [
        ("FID_k↓", lambda r: f"{r.fid_k:.1f}"),
        ("FID_g↓", lambda r: f"{r.fid_g:.1f}"),
        ("Div_k", lambda r: f"{r.div_k:.2f}"),
        ("Div_g", lambda r: f"{r.div_g:.2f}"),
        ("FID_cd↓", lambda r: f"{r.fid_cd:.1f}"),
        ("Div_cd", lambda r: f"{r.div_cd:.2f}"),
        ("PFC↓", lambda r: f"{r.pfc:.2f}"),
        ("BED", lambda r: f"{r.bed:.3f}"),
        ("hand contact %", lambda r: f"{r.hand_contact_pct:.1f}"),
        ("penetration %", lambda r: f"{r.penetration_pct:.1f}"),
        ("foot skating %", lambda r: f"{r.foot_skating_pct:.1f}"),
    ])


def _per_song_tempo_table(rows: list[RowScores]) -> list[str]:
    """One line per song: its dance tempo and each row's median detected step tempo over the
    song's clips, with the fraction of those clips within 5% (½×, 2× allowed)."""
    songs: dict[str, float] = {}
    for row in rows:
        for name, music, _ in row.clip_tempi:
            songs.setdefault(name, music)
    header = "| song | dance bpm | " + " | ".join(r.label for r in rows) + " |"
    lines = [header, "|---|---|" + "---|" * len(rows)]
    for name, music in sorted(songs.items(), key=lambda item: item[1]):
        cells = []
        for row in rows:
            detected = [m for n, _, m in row.clip_tempi if n == name]
            if not detected:
                cells.append("–")
                continue
            hits = np.mean([tempo.tempo_matches(m, music) for m in detected])
            cells.append(f"{np.nanmedian(detected):.0f} ({hits:.2f})")
        lines.append(f"| {name} | {music:.0f} | " + " | ".join(cells) + " |")
    return lines


CLEANUP_MEASURES = (  # duodance_motion::contact_metrics fields, as `duodance cleanup` prints them
    ("under_floor", "frames with a foot joint or sole corner > 1 cm under the floor", 100, "%"),
    ("overlap", "frames with partner capsules overlapping > 1 cm", 100, "%"),
    ("contact_foot_speed_m_s", "median horizontal speed of contact feet (InterGen rule)", 1, " m/s"),
    ("hand_hold", "frames with the wrists within 15 cm", 100, "%"),
    ("mean_acceleration_m_s2", "mean joint acceleration", 1, " m/s²"),
)


def cleanup_means(reports: list[dict]) -> list[tuple[str, float, float, str]]:
    """`duodance cleanup` reports → (measure name, raw mean, cleaned mean, unit) per
    :data:`CLEANUP_MEASURES`, means over the reports, in the table's scale."""
    return [(name, float(np.mean([r["raw"][key] for r in reports])) * scale,
             float(np.mean([r["cleaned"][key] for r in reports])) * scale, unit)
            for key, name, scale, unit in CLEANUP_MEASURES]


def _cleanup_table(reports: list[dict]) -> list[str]:
    """The Rust contact measures of the headline guidance's dances, raw and cleaned, mean over songs."""
    lines = ["## Contact clean-up (Rust `contact_metrics`, headline guidance, mean over songs)", "",
             "| measure | raw | cleaned |", "|---|---|---|"]
    lines += [f"| {name} | {raw:.2f}{unit} | {cleaned:.2f}{unit} |" for name, raw, cleaned, unit in cleanup_means(reports)]
    locked = locked_feet(reports)
    lines += ["", "Locked feet (the clean-up's own footplants, worst song and dancer): "
              f"{100 * locked['still']:.2f}% of their frame steps at most 2 cm/s, the fastest "
              f"{100 * locked['fastest_m_s']:.1f} cm/s; the pelvis lowered for a stretched leg by at most "
              f"{100 * locked['sink_m']:.1f} cm, on {100 * locked['sunk_share']:.2f}% of dancer-frames."]
    return lines


def _cleanup_change_table(change) -> list[str]:
    """The judged rhythm and smoothness of the same clips as the service serves them without and
    with the clean-up (:class:`evaluation_scoring.RhythmChange`)."""
    lines = [f"## Contact clean-up: rhythm and smoothness as served, without → with it ({change.clips} clips, "
             "headline guidance, all music)", "",
             "Both columns are the service's decoding of the same sampled dances (forward kinematics of the "
             "rotations fitted to the predicted positions), so the difference is the clean-up's alone. (The "
             "evaluation without `--cleanup` reads the sampler's position channel, which the service does "
             "not serve.) Intervals: paired bootstrap over clips.", "",
             "| measure | decoded, no clean-up | cleaned | cleaned − decoded [95% CI] |", "|---|---|---|---|"]
    for name, (before, after, difference), digits in (("tempo within 5%", change.tempo, 2),
                                                      ("beat locking (PLV)", change.plv, 3),
                                                      ("mean joint acceleration, m/s²", change.acceleration, 2)):
        lines.append(f"| {name} | {before:.{digits}f} | {after:.{digits}f} | {difference.estimate:+.{digits}f} "
                     f"[{difference.low:+.{digits}f}, {difference.high:+.{digits}f}] |")
    return lines


def locked_feet(reports: list[dict]) -> dict:
    """How still the feet the clean-up locks are over `duodance cleanup` reports (`cleanup.lead`
    and `cleanup.follow`; a given lead has none): the lowest share of still frame steps, the
    fastest locked foot (m/s), the deepest pelvis sink (m) and the share of dancer-frames sunk."""
    dancers = [(r["frames"], d) for r in reports for d in (r["cleanup"]["lead"], r["cleanup"]["follow"]) if d]
    return {
        "still": min(d["locked_still"] for _, d in dancers),
        "fastest_m_s": max(d["locked_speed_max_m_s"] for _, d in dancers),
        "sink_m": max(d.get("pelvis_sink_max_m", 0.0) for _, d in dancers),
        "sunk_share": sum(d.get("sunk_frames", 0) for _, d in dancers) / sum(frames for frames, _ in dancers),
    }


def write_report(result: EvaluationResult, out_md, plots_dir, command: str, commit: str,
                 machine: str) -> None:
    """EVALUATION.md (every number from ``result``) and its plots under ``plots_dir``."""
    out_md, plots_dir = Path(out_md), Path(plots_dir)
    plots_dir.mkdir(parents=True, exist_ok=True)
    plot_tempo(result, plots_dir / "tempo.png")
    plot_frames(result, plots_dir / "frames.png")

    def relative(path: Path) -> str:  # image links relative to the report
        return Path(os.path.relpath(Path(path).resolve(), out_md.parent.resolve())).as_posix()

    training = result.manifest.get("training", {})
    sampler = result.manifest.get("sampler", {})
    s = result.settings
    lines = [
        f"# Evaluation of `{result.model_name}`",
        "",
        "Generated by the evaluation command; do not edit the numbers by hand.",
        "",
        f"- command: `{command}`",
        f"- commit: `{commit}`",
        f"- model: {result.manifest.get('version', '?')} — features `{result.manifest.get('features', {}).get('set', '?')}`, "
        f"trained {training.get('steps', '?')} steps in {_fmt(training.get('train_minutes'), 1)} min "
        f"(preset `{training.get('preset', '?')}`, dataset {training.get('dataset', '?')})",
        f"- sampling: DDIM {s.steps} steps (manifest default {sampler.get('steps', '?')}), eta "
        f"{sampler.get('eta', '?')}, guidances {', '.join(f'{g:g}' for g in s.guidances)}"
        + (f" (guidance {sampler['guidance']:g} with its early guidance: {sampler['early_guidance']['weight']:g} at the steps "
           f"with t ≥ {sampler['early_guidance']['min_t']})"
           if "early_guidance" in sampler and float(sampler["guidance"]) in s.guidances else "") + "; "
        f"{s.seeds} seed(s) per song" + (f" from noise {s.noise_offset}" if s.noise_offset else "") + f"; songs cut to {s.song_seconds:g} s, scored in 5-s clips",
        "- songs: " + ", ".join(f"{sum(1 for x in result.songs if x.source == src)} {src}"
                                 for src in sorted({x.source for x in result.songs})),
        f"- wall time {result.seconds / 60:.1f} min on {machine}",
        *([f"- model rows scored after the contact clean-up: `duodance cleanup` (the service's own stage) on every "
           "generated dance; its measures are under \"Contact clean-up\""] if result.cleanup_reports else []),
        "",
        "## Judged criteria (the bar a shipped model meets), headline guidance",
        "",
        "Rhythm on all music pooled; FID, smoothness and partnering on the held-out table (the "
        "real row's own songs, so both sides have the same number of clips).",
        "",
        "| criterion | target | measured | met |",
        "|---|---|---|---|",
    ]
    for c in criteria(result):
        lines.append(f"| {c.name} | {c.target} | {c.measured} | {'yes' if c.met else '**no**'} |")
    shortfalls = [c for c in criteria(result) if not c.met]
    lines += ["", "## Where the model falls short", ""]
    lines += [f"- **{c.name}**: {c.measured}; target {c.target}." for c in shortfalls]
    lines += [f"- {note}" for note in observations(result)]
    if not shortfalls:
        lines.append("- Every judged criterion of this protocol is met on this run (small clip counts: see the intervals).")
    lines += sweep_shortfalls(result.model_name, relative)
    cond = result.conditioning
    lines += [
        "",
        "## Does the music steer the motion? (same noise, with vs without audio)",
        "",
        f"Mean per-joint distance after canonicalisation: **{_fmt(cond.with_vs_without_m, 3)} m** "
        "between the headline guidance and no music from the same noise"
        + (f"; {_fmt(cond.seed_to_seed_m, 3)} m between two noises with the same music." if cond.seed_to_seed_m is not None else "."),
        "",
    ]
    if result.multimodality is not None:
        lines += [f"Multimodality (same music, different noise; reference-normalised features): "
                  f"MM_k {result.multimodality[0]:.2f}, MM_g {result.multimodality[1]:.2f}.", ""]
    for name, rows in result.tables.items():
        lines += [f"## {name}: rhythm", ""] + _rhythm_table(rows) + [""]
        lines += [f"## {name}: motion quality and partnering", ""] + _quality_table(rows) + [""]
    held_out = result.tables.get(HELD_OUT_TABLE, [])[:2]  # the real row, the headline guidance
    if held_out:
        lines += ["## What makes FID_g (held-out table)", "",
                  "Geometric features (fractions of frames each holds) with the largest diagonal terms "
                  "`(μa − μb)² + (σa − σb)²` of FID_g after normalising by the training clips' std: a pose "
                  "the training clips almost never hold has a tiny std, so a row holding it a little more "
                  "often is far away.", "",
                  "| row | feature | share of the diagonal terms | training clips | row |", "|---|---|---|---|---|"]
        lines += [f"| {row.label} | {feature} | {share:.0%} | {ref:.2%} | {own:.2%} |"
                  for row in held_out for feature, share, ref, own in row.fid_g_leading]
        lines.append("")
    if result.memorisation:
        lines += ["## Memorisation: distance to the nearest training clip", "",
                  "Each 5-s clip, canonicalised, against every training window of 5 s (every 0.5 s of every "
                  "training pair, canonicalised the same way): mean per-joint distance over both dancers "
                  "at 12 fps (`memorisation.py`). The held-out real takes are new dances of the same style; "
                  "a model replaying its data would sit far below them.", "",
                  "| row | clips | median m | 10th percentile m | share below the real clips' 10th percentile |",
                  "|---|---|---|---|---|"]
        lines += [f"| {r.label} | {r.clips} | {r.median_m:.3f} | {r.p10_m:.3f} | {r.below_real_p10:.2f} |"
                  for r in result.memorisation]
        lines.append("")
    if result.cleanup_reports:
        lines += _cleanup_table(result.cleanup_reports) + [""]
    if result.cleanup_change is not None:
        lines += _cleanup_change_table(result.cleanup_change) + [""]
    pooled = _pooled(result)
    lines += ["## Step tempo per song (median over its clips; fraction within 5%)", ""]
    lines += _per_song_tempo_table(pooled) + [""]
    lines += [
        "## Plots",
        "",
        f"![per-clip step tempo vs music tempo]({relative(plots_dir / 'tempo.png')})",
        "",
        f"![generated frames beside real ones]({relative(plots_dir / 'frames.png')})",
        "",
        "## Definitions",
        "",
        "- Rows are scored on non-overlapping 5-s clips by the same code; the real-motion row is the "
        "ceiling (its music is the music the data pipeline paired it with). FID reference: the "
        "training takes' real clips; features normalised by them.",
        "- Tempo within 5%: the dominant step tempo (ankle-speed autocorrelation, 1/2/4/8-beat comb, "
        "`motion_tempo.py`) within 5% of the clip's music tempo, its half or double. Shuffled: the "
        "same clips scored against another clip's music. Intervals: paired bootstrap over clips, "
        f"{BOOTSTRAP_RESAMPLES} resamples.",
        "- PLV: phase-locking value of foot landings (onsets of the training representation's foot-contact "
        "labels) to the music's beats, pooled over clips.",
        "- BAS (Bailando beat-align score): reported, not judged — jittery motion inflates it.",
        "- FID_k/FID_g/Div (Bailando kinetic / geometric features, per dancer), FID_cd/Div_cd (Duolando "
        "duet distance matrix), PFC (EDGE, Y-up), BED (Duolando beat echo), foot skating (Duolando), "
        "penetration (a joint within 1 cm of a partner's bone), hand contact (wrists within 15 cm): "
        "see `metrics.py` for each definition and its source.",
        "- Acceleration: mean joint acceleration magnitude, m/s².",
        "- Sample sizes are small (see the clips column): FID from a few dozen clips against 66- and "
        "32-d features is a noisy, upward-biased estimate, which is why the FID criteria compare the "
        "model with the real row on the same songs and clip count.",
        "",
    ]
    out_md.write_text("\n".join(lines))


def plot_tempo(result: EvaluationResult, path) -> None:
    """Per-clip dominant step tempo against the music's tempo, real vs headline vs no music."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = _pooled(result)
    fig, ax = plt.subplots(figsize=(6.5, 5))
    grid = np.linspace(80, 230, 2)
    for octave in tempo.TEMPO_OCTAVES:
        ax.fill_between(grid, grid * octave * (1 - tempo.TEMPO_TOLERANCE),
                        grid * octave * (1 + tempo.TEMPO_TOLERANCE), color="0.9", zorder=0)
    markers = ["o", "s", "^", "v", "x", "+"]
    for row, marker in zip(table, markers):
        pairs = np.array([(music, motion) for _, music, motion in row.clip_tempi])
        if pairs.size:
            ax.scatter(pairs[:, 0], pairs[:, 1], s=18, marker=marker,
                       label=f"{row.label} ({row.tempo_fraction:.2f})", alpha=0.75)
    ax.set_xlim(80, 230)
    ax.set_ylim(tempo.TEMPO_SEARCH_MIN_BPM, tempo.TEMPO_SEARCH_MAX_BPM)
    ax.set_xlabel("dance tempo of the clip's music (bpm)")
    ax.set_ylabel("dominant step tempo (bpm)")
    ax.set_title("Tempo following per 5-s clip (grey: within 5% of 1×, ½×, 2×)")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_frames(result: EvaluationResult, path, instants: int = 6) -> None:
    """Stick figures of both dancers at a few instants: real (top) and generated (bottom) on the
    same test-take music, each canonicalised at frame 0 and seen from the side (x, y)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    song = next(s for s in result.songs if s.real_motion is not None)
    headline = result.settings.guidances[0]
    generated = result.generated[(song.name, headline, 0)]
    frames = min(len(song.real_motion), len(generated))
    times = np.linspace(0, frames - 1, instants).astype(int)
    fig, axes = plt.subplots(2, instants, figsize=(2.0 * instants, 4.6), sharey=True)
    for row, (label, motion) in enumerate((("real", song.real_motion[:frames]),
                                           (row_label(headline), generated[:frames]))):
        couple = couple_positions(canonicalize(np.asarray(motion, np.float64)))
        for col, t in enumerate(times):
            ax = axes[row, col]
            for dancer, colour in ((0, "tab:blue"), (1, "tab:red")):
                joints = couple[dancer, t]
                for j, parent in enumerate(PARENTS):
                    if parent >= 0:
                        ax.plot(joints[[j, parent], 2], joints[[j, parent], 1], color=colour, lw=1.5)
            centre = couple[:, t, 0, 2].mean()
            ax.set_xlim(centre - 1.0, centre + 1.0)
            ax.set_ylim(-0.05, 1.9)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_title(f"{label}\n{t / FPS:.1f} s" if col == 0 else f"{t / FPS:.1f} s", fontsize=8)
    fig.suptitle(f"{song.name}: lead blue, follow red (side view, z → right, y up)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
