"""The tempo sweep: does a model dance real music at every tempo people bring?

    python -m duodance_train.tempo_sweep ../server/models/NAME            # ~30 min on 2 cores
    python -m duodance_train.tempo_sweep ../server/models/NAME --quick    # seconds, for tests

Songs (all real recordings, ``../shared/music/tracks``):
- :data:`SWEEP_SOURCES` time-stretched, pitch kept (:mod:`stretch`), to two tempi in every 10-bpm
  band from 60 to 199 (:data:`SWEEP_BPM`: a quarter and three quarters into the band), :data:`SONG_SECONDS` each;
- a 3/4 piece at its own tempo, a song whose tempo ramps from 105 to 175 bpm, and the README's demo
  track at its own tempo.

Each song's dance beats come from :func:`pairing.dance_tempo`'s rule (the data pipeline's), from
the original recording's tracked beats mapped through the stretch. A model dances every song at
its manifest guidance and, as a control, without music (``audio_mask = 0``); every 5-s clip is
scored by :mod:`motion_tempo` and :mod:`metrics` as the main evaluation scores its clips:

- **strict tempo**: the clip steps at the rule's dance tempo. The step-tempo detector
  (:func:`motion_tempo.dominant_step_tempo`) reads most real clips at half their tempo (salsa's
  strongest period is the 4-beat half basic), so its tempo must be within 5% of the dance tempo
  or an octave of it, *and* the foot landings per dance beat must lie within the real takes'
  5–95% range (:data:`LANDINGS_PER_BEAT`): that is what tells a couple stepping at 120 from one
  stepping at 240 to 120-bpm music;
- **PLV** of foot landings against the dance beats, and its gap over shuffled music (the same
  clips scored against another clip's beats of the same row, moved by a random fraction of a
  beat: music of that tempo in an unrelated phase) with a paired bootstrap 95% interval. The
  move matters where a row is one song of steady tempo: the README demo's clips are 10 beats
  long, so another clip's grid is its own and, unmoved, the control equals the match;
- **acceleration** against the raw CMU takes' (:func:`evaluation_songs.cmu_take_clips`);
- **bodies**: frames whose partner capsules (constants.BODY_CAPSULES) overlap by more than 2 cm,
  frames with a foot joint more than 2 cm under the floor, and the median horizontal speed of
  foot joints in contact by InterGen's rule, with the CMU takes' values beside them.

Real motion is scored the same way twice: the raw CMU takes against their own beats (what the
acceleration and body criteria compare with), and per band the takes as the data pipeline warped
them onto music of that band (:func:`real_band_rows`, from the built dataset): the yardstick's
own values where the model is judged, which show how far the strict tempo's detector can read
real stepping at each tempo.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import audio_cli, metrics
from . import motion_tempo as tempo
from .constants import CONTACT_JOINTS, FPS
from .dataset import DEFAULT_OUT as DATASET_DIR
from .dataset import DatasetError, load_dataset
from .dataset_build import DEFAULT_MUSIC_DIR as MUSIC_DIR
from .evaluate import generate
from .evaluation_scoring import Clip, EvaluationError, couple_positions, cut_couple
from .evaluation_songs import Song, cmu_take_clips, dance_beats_for
from .pairing import dance_tempo, music_tempo
from .representation import foot_contacts, velocities
from .stretch import ramp_file, stretch_file

# Held-out recordings (the dataset's test split) and the README demo, which the training split
# also holds (stretched to 95–155 bpm): its rows say so.
SWEEP_SOURCES = ("fast_mono_mu-cade_mcd1.ogg", "slow_lmms_alf42red-mauiwowi_48k_60s.ogg",
                 "swing_openmsx_moo-moo-boogie_48k_30s.wav")
DEMO = "swing_openmsx_moo-moo-boogie_48k_30s.wav"
WALTZ = "waltz34_openmsx_boogi-marabi_48k.flac"
RAMP_SOURCE = "slow_lmms_alf42red-mauiwowi_48k_60s.ogg"
# The ramp stays inside the rule's on-the-beat range (pairing.DANCE_TEMPO_BPM), so one dance
# tempo multiplier holds for the whole song: across 100 bpm the rule's dance tempo would jump from
# double to single time, which no couple dances, and one multiplier would ask for steps below the
# range at its start. It takes all of the 60-s source (about 45 s of music, 8 clips).
RAMP_BPM = (105.0, 175.0)
RAMP_SEGMENT_S = 2.0
RAMP_SOURCE_S = 60.0
# Two music tempi in each 10-bpm band from 60 to 199, a quarter and three quarters into it: the
# band sampled across, none on a training tempo (dataset_build's are the band centres) nor on an
# end of the dance rule's range (100, 200: pairing.DANCE_TEMPO_BPM), and twice the clips a band.
SWEEP_BPM = tuple(band + offset for band in range(60, 200, 10) for offset in (2.5, 7.5))
DATASET_PATH = DATASET_DIR / "duodance-salsa-v1.npz"
SONG_SECONDS = 20.0
# Foot landings (ankle and toe onsets, motion_tempo.foot_landings) per dancer per dance beat on
# 5-s clips of the raw CMU takes against their own beat grids: 5th and 95th percentile of 84 clips
# (median 1.38). Stepping at double time doubles it.
LANDINGS_PER_BEAT = (0.44, 1.79)
# Body measures: partner capsules overlapping by more than 2 cm, a foot joint more than 2 cm under the floor.
OVERLAP_M = 0.02
UNDER_FLOOR_M = 0.02


@dataclass(frozen=True)
class SweepSong:
    """A song of the sweep: its features, the beats danced on, and the music tempo it is filed under."""

    song: Song
    music_bpm: float
    group: str  # "stretched", "3/4", "ramp", "demo"


def _song(name: str, group: str, wav: Path, beats_s: np.ndarray, feature_set: str, binary: Path,
          music_bpm: float, workdir: Path) -> SweepSong:
    """Features of ``wav`` (written under ``workdir``, never beside a source recording)."""
    features = audio_cli.features(wav, feature_set, workdir / f"{wav.stem}.{feature_set}.npy", binary)
    duration = len(features) / FPS
    beats_s = beats_s[beats_s < duration]
    tracked = np.asarray(audio_cli.beats(wav, binary)["beats_s"])  # what the service's beat sync hears
    return SweepSong(Song(name, group, features, dance_beats_for(beats_s), music_beats_s=tracked), music_bpm, group)


def stretched_sources(workdir: Path, binary: Path, tempos=SWEEP_BPM, sources=SWEEP_SOURCES,
                      seconds: float = SONG_SECONDS):
    """Each of ``sources`` stretched, pitch kept, to each of ``tempos`` (``seconds`` long, WAV
    under ``workdir``): yields (source, target bpm, WAV path, its beats in s: the source's tracked
    beats carried through the stretch). The source's tempo is the rule's reading of its beats
    (:func:`pairing.music_tempo`), so each stretch's is its target."""
    for source in sources:
        beats = np.asarray(audio_cli.beats(MUSIC_DIR / source, binary)["beats_s"])
        bpm = music_tempo(beats)
        for target in tempos:
            speed = target / bpm
            wav = workdir / f"{Path(source).stem}_{target:g}bpm.wav"
            stretch_file(MUSIC_DIR / source, speed, wav, source_seconds=(seconds + 1.0) * speed)
            yield source, float(target), wav, beats / speed


def sweep_songs(feature_set: str, workdir: Path, binary: Path, tempos=SWEEP_BPM, sources=SWEEP_SOURCES,
                seconds: float = SONG_SECONDS, extras: bool = True) -> list[SweepSong]:
    """The sweep's songs, rendered into ``workdir`` (WAV and features)."""
    songs = [_song(f"{source} at {target:g} bpm", "stretched", wav, beats, feature_set, binary, target, workdir)
             for source, target, wav, beats in stretched_sources(workdir, binary, tempos, sources, seconds)]
    if extras:
        for source, group in ((WALTZ, "3/4"), (DEMO, "demo")):
            original = audio_cli.beats(MUSIC_DIR / source, binary)
            songs.append(_song(f"{source} ({group}, own tempo)", group, MUSIC_DIR / source,
                               np.asarray(original["beats_s"]), feature_set, binary, float(original["tempo_bpm"]),
                               workdir))
        wav, beats = ramp_song(workdir, binary)
        songs.append(_song(f"{RAMP_SOURCE} ramped {RAMP_BPM[0]:g}→{RAMP_BPM[1]:g} bpm", "ramp", wav,
                           beats, feature_set, binary, float(np.mean(RAMP_BPM)), workdir))
    return songs


def ramp_song(workdir: Path, binary: Path) -> tuple[Path, np.ndarray]:
    """The song whose tempo ramps: :data:`RAMP_SOURCE` stretched in :data:`RAMP_SEGMENT_S`
    segments from :data:`RAMP_BPM` 's first tempo to its second over :data:`RAMP_SOURCE_S` of
    the source (pitch kept), written under ``workdir``, and its beats (s): the source's tracked
    beats carried through the stretch."""
    original = audio_cli.beats(MUSIC_DIR / RAMP_SOURCE, binary)
    bpm = music_tempo(np.asarray(original["beats_s"]))
    segments = int(np.ceil(RAMP_SOURCE_S / RAMP_SEGMENT_S))
    speeds = np.linspace(RAMP_BPM[0], RAMP_BPM[1], segments) / bpm
    wav = workdir / f"{Path(RAMP_SOURCE).stem}_ramp.wav"
    knots = ramp_file(MUSIC_DIR / RAMP_SOURCE, speeds, RAMP_SEGMENT_S, wav)
    beats = np.interp(np.asarray(original["beats_s"]), knots[:, 0], knots[:, 1], right=np.inf)
    return wav, beats[np.isfinite(beats)]


# ---------------------------------------------------------------------------------------------
# Per-clip measures
# ---------------------------------------------------------------------------------------------

def _capsule_overlap_frames(couple: np.ndarray) -> np.ndarray:
    """couple [2, T, 22, 3] → [T] bool: some lead–follow capsule pair overlaps by > OVERLAP_M
    (the training loss's capsule depths, :func:`losses.capsule_depths`)."""
    import torch

    from .losses import capsule_depths

    joints = torch.from_numpy(np.ascontiguousarray(np.moveaxis(couple, 0, 1)[None], dtype=np.float32))
    return (capsule_depths(joints)[0].amax((-1, -2)) > OVERLAP_M).numpy()


def _contact_speeds(dancer: np.ndarray) -> np.ndarray:
    """dancer [T, 22, 3] → horizontal speeds (m/s) of the foot joints in contact by InterGen's rule
    (:func:`representation.foot_contacts`, the training labels)."""
    contact = foot_contacts(dancer) > 0.5  # [T, 4]
    step = velocities(dancer)[:, CONTACT_JOINTS][..., [0, 2]]  # [T, 4, 2] m per frame
    return np.linalg.norm(step[contact], axis=-1) * FPS


@dataclass(frozen=True)
class ClipScore:
    music_bpm: float  # the band's (the song's) music tempo
    dance_bpm: float  # the rule's dance tempo of this clip's beats
    step_bpm: float
    landings_per_beat: float
    strict: bool
    rhythm: tempo.ClipRhythm
    acceleration: float
    overlap_frames: float
    under_floor_frames: float
    contact_speeds: np.ndarray


def score_clip(clip: Clip, music_bpm: float) -> ClipScore:
    rhythm = tempo.clip_rhythm(clip.couple, clip.beat_frames, clip.music_bpm)
    feet = clip.couple[:, :, [7, 8, 10, 11], 1]  # [2, T, 4]
    beats = clip.couple.shape[1] / FPS * clip.music_bpm / 60.0
    per_beat = float(np.mean([len(tempo.foot_landings(dancer)) for dancer in clip.couple])) / beats
    return ClipScore(
        music_bpm, clip.music_bpm, rhythm.motion_bpm, per_beat,
        rhythm.follows_tempo and LANDINGS_PER_BEAT[0] <= per_beat <= LANDINGS_PER_BEAT[1], rhythm,
        metrics.mean_joint_acceleration(clip.couple),
        float(_capsule_overlap_frames(clip.couple).mean()),
        float((feet.min(axis=-1) < -UNDER_FLOOR_M).any(axis=0).mean()),
        np.concatenate([_contact_speeds(dancer) for dancer in clip.couple]),
    )


@dataclass(frozen=True)
class BandRow:
    label: str
    clips: int
    strict: float
    octave: float  # follows at the tempo, half or double (motion_tempo.tempo_matches)
    landings_per_beat: float  # median over clips
    plv: float
    plv_gap: tempo.Interval
    acceleration: float
    overlap_pct: float
    under_floor_pct: float
    contact_speed_m_s: float
    steps: list[tuple[float, float]]  # (music bpm, step bpm) per clip, for the plot


def band_row(label: str, clips: list[Clip], scores: list[ClipScore], seed: int = 0) -> BandRow:
    """One table row: ``clips`` and their ``scores`` (the same order)."""
    if len(clips) >= 2:
        order = tempo.derangement(len(clips), seed=seed)
        phases = np.random.default_rng(seed).uniform(0.0, 1.0, len(clips))
        shuffled = [tempo.clip_rhythm(c.couple, tempo.phase_shifted_beats(clips[j].beat_frames, phase, c.couple.shape[1]),
                                      clips[j].music_bpm)
                    for c, j, phase in zip(clips, order, phases)]
        gap = tempo.paired_bootstrap_difference([s.rhythm for s in scores], shuffled, tempo.pooled_plv, seed=seed)
    else:
        gap = tempo.Interval(float("nan"), float("nan"), float("nan"))
    speeds = np.concatenate([s.contact_speeds for s in scores])
    return BandRow(
        label, len(clips), float(np.mean([s.strict for s in scores])),
        float(np.mean([s.rhythm.follows_tempo for s in scores])),
        float(np.median([s.landings_per_beat for s in scores])),
        tempo.pooled_plv([s.rhythm for s in scores]), gap,
        float(np.mean([s.acceleration for s in scores])),
        100 * float(np.mean([s.overlap_frames for s in scores])),
        100 * float(np.mean([s.under_floor_frames for s in scores])),
        float(np.median(speeds)) if speeds.size else float("nan"),
        [(s.music_bpm, s.step_bpm) for s in scores],
    )


# ---------------------------------------------------------------------------------------------
# The run and its report
# ---------------------------------------------------------------------------------------------

def _band(bpm: float) -> int:
    return int(bpm // 10 * 10)


def run_sweep(model, songs: list[SweepSong], steps: int, guidance: float, no_music: bool = True,
              progress=print, cleanup=None, real_pairs=None) -> tuple[dict[str, list[BandRow]], dict[str, list[dict]]]:
    """Every song danced at ``guidance`` (and at 0 if ``no_music``), scored per band and group.
    cleanup: None, or (motion [F, 524], its :class:`Song`) → :class:`audio_cli.CleanupResult`
    (:func:`audio_cli.cleanup` with the song's tracked beats): the guided dances are also scored
    as the service decodes them ("model, decoded": what it serves without beat sync and the
    clean-up) and as it serves them, after both ("model, served"), and its reports (the
    Rust contact measures, raw and cleaned) are returned per row label. real_pairs: the built
    dataset's pairs, for the real motion's own row per band (:func:`real_band_rows`), or None."""
    real_clips, _ = cmu_take_clips()
    real_scores = [score_clip(c, c.music_bpm) for c in real_clips]
    tables: dict[str, list[BandRow]] = {"real": [band_row("CMU takes (raw, their own beats)", real_clips, real_scores)]}
    if real_pairs is not None:
        tables[REAL_BANDS_LABEL] = real_band_rows(real_pairs)
    groups: dict[str, dict[str, tuple[list[Clip], list[ClipScore]]]] = {}
    reports: dict[str, list[dict]] = {}

    def key_of(sweep_song: SweepSong) -> str:
        return (f"{_band(sweep_song.music_bpm)}–{_band(sweep_song.music_bpm) + 9}"
                if sweep_song.group == "stretched" else sweep_song.song.name)

    def add(label: str, sweep_song: SweepSong, couple: np.ndarray) -> list[ClipScore]:
        clips = cut_couple(sweep_song.song.name, couple, sweep_song.song.beats_s)
        scores = [score_clip(c, sweep_song.music_bpm) for c in clips]
        key = key_of(sweep_song)
        group = groups.setdefault(label, {}).setdefault(key, ([], []))
        group[0].extend(clips)
        group[1].extend(scores)
        return scores

    for label, weight in [("model", guidance)] + ([("no music", 0.0)] if no_music else []):
        for index, sweep_song in enumerate(songs):
            if label == "no music" and not sweep_song.song.name.startswith(SWEEP_SOURCES[0]):
                continue  # without music a song is only its length: one source's lengths make the control
            motion = generate(model, sweep_song.song, index * 1_000, weight, steps)
            scores = add(label, sweep_song, couple_positions(motion))
            if cleanup is not None and label == "model":
                result = cleanup(motion, sweep_song.song)
                add("model, decoded", sweep_song, result.decoded)
                add("model, served", sweep_song, result.cleaned)
                reports.setdefault(key_of(sweep_song), []).append(result.report)
            progress(f"{label}: {sweep_song.song.name}: {len(scores)} clips, strict tempo "
                     f"{np.mean([s.strict for s in scores]) if scores else float('nan'):.2f}")
    for label, per_group in groups.items():
        tables[label] = [band_row(key, clips, scores) for key, (clips, scores) in per_group.items() if clips]
    return tables, reports


REAL_BANDS_LABEL = "real, warped onto each band (dataset pairs)"


def real_band_rows(pairs) -> list[BandRow]:
    """The yardstick's own values per band: the real takes as the data pipeline warped them onto
    music of that band (every pair of the built dataset, both splits: real motion either way),
    each clip scored against the dance beats its motion was warped onto.

    pairs: :class:`dataset.Pair` objects; pairs outside the sweep's bands are left out."""
    groups: dict[int, tuple[list[Clip], list[ClipScore]]] = {}
    for pair in pairs:
        band = _band(pair.tempo_bpm)
        if not _band(SWEEP_BPM[0]) <= band <= _band(SWEEP_BPM[-1]):
            continue
        clips = cut_couple(f"pair {pair.take} {pair.audio}", couple_positions(pair.motion), pair.dance_beats_s)
        group = groups.setdefault(band, ([], []))
        group[0].extend(clips)
        group[1].extend(score_clip(clip, pair.tempo_bpm) for clip in clips)
    return [band_row(f"{band}–{band + 9}", *groups[band]) for band in sorted(groups) if groups[band][0]]


def _judged(row: BandRow, real: BandRow) -> str:
    fails = _fails(row, real)
    return "yes" if not fails else "no: " + ", ".join(fails)


def _fails(row: BandRow, real: BandRow) -> list[str]:
    """The judged criteria ``row`` misses against the raw takes' row ``real``."""
    fails = []
    if row.strict < 0.5:
        fails.append("tempo")
    if not row.plv >= 0.2:
        fails.append("PLV")
    if not row.plv_gap.low > 0:
        fails.append("gap")
    if row.acceleration > 1.5 * real.acceleration:
        fails.append("accel")
    if row.overlap_pct > real.overlap_pct + 1:
        fails.append("overlap")
    if row.under_floor_pct > real.under_floor_pct + 1:
        fails.append("floor")
    if row.contact_speed_m_s > real.contact_speed_m_s:
        fails.append("sliding")
    return fails


def shortfalls(tables: dict[str, list[BandRow]]) -> dict:
    """What the report's "meets" column says of each model row, for the evaluation report to
    quote (`tempo-sweep-NAME.json` beside the sweep's report): per table, each row's failed
    criteria (empty: it meets every one)."""
    real = tables["real"][0]
    return {label: [{"row": row.label, "fails": _fails(row, real)} for row in rows]
            for label, rows in tables.items() if label.startswith("model")}


def _rust_table(reports: dict[str, list[dict]]) -> list[str]:
    """The clean-up's own contact measures (Rust `contact_metrics`, the service's) per row, raw →
    cleaned, mean over the row's songs."""
    from .evaluation_report import CLEANUP_MEASURES, cleanup_means

    lines = ["## Rust contact measures, raw → cleaned (`duodance cleanup`, mean over the row's songs)", "",
             "| rows | " + " | ".join(name for _, name, _, _ in CLEANUP_MEASURES) + " |",
             "|---|" + "---|" * len(CLEANUP_MEASURES)]
    for key, songs in reports.items():
        cells = [f"{raw:.2f} → {cleaned:.2f}{unit}" for _, raw, cleaned, unit in cleanup_means(songs)]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return lines + [""]


def report_text(model_name: str, tables: dict[str, list[BandRow]], command: str, plot: str | None,
                reports: dict[str, list[dict]] | None = None) -> str:
    real = tables["real"][0]
    lines = [f"# Tempo sweep: {model_name}", "", f"Command (from `model-export/src`): `{command}`", "",
             "Per 10-bpm band of music tempo (3 recordings stretched, pitch kept, to two tempi a quarter and three "
             "quarters into the band) and per extra song: strict "
             "tempo = share of 5-s clips that step at the rule's dance tempo (`pairing.dance_tempo`: double time "
             "below 100 bpm, half time from 200): step tempo within 5% of it or an octave of it (octave column) and foot landings per "
             f"dance beat within the real takes' 5–95% range {LANDINGS_PER_BEAT} (landings column: median); PLV of "
             "foot landings on the dance beats and its gap over shuffled music (another clip's beats of the row, moved by a random fraction of a beat; 95% interval); acceleration "
             "(m/s²); partner capsules overlapping > 2 cm and a foot joint > 2 cm under the floor (% of frames); "
             "median horizontal speed of contact feet (InterGen's rule). Judged: strict ≥ 0.5, PLV ≥ 0.2, gap "
             "interval above 0, acceleration ≤ 1.5× real, overlap and floor ≤ real + 1 point, sliding ≤ real. "
             "The model rows read the sampler's position channel; the decoded rows (with `--cleanup`) are the "
             "same dances as the service decodes them (forward kinematics of the fitted rotations) and the served "
             "rows are those as the service serves them, after its beat sync (on the beats its tracker hears in "
             "the song's audio) and its clean-up: their effect is decoded → served.", ""]
    header = ("| rows | clips | strict tempo | octave | landings/beat | PLV | PLV gap [95%] | accel | overlap % "
              "| under floor % | contact speed m/s | meets |")
    for label, rows in tables.items():
        lines += [f"## {label}", "", header, "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for row in rows:
            lines.append(f"| {row.label} | {row.clips} | {row.strict:.2f} | {row.octave:.2f} | "
                         f"{row.landings_per_beat:.2f} | {row.plv:.2f} | "
                         f"{row.plv_gap.estimate:+.2f} [{row.plv_gap.low:+.2f}, {row.plv_gap.high:+.2f}] | "
                         f"{row.acceleration:.1f} ({row.acceleration / real.acceleration:.2f}×) | "
                         f"{row.overlap_pct:.1f} | {row.under_floor_pct:.1f} | {row.contact_speed_m_s:.2f} | "
                         f"{'–' if label == 'real' else _judged(row, real)} |")
        if label == REAL_BANDS_LABEL:
            met = sum(_judged(r, real) == "yes" for r in rows)
            lines += ["", f"Real motion meets every criterion in {met} of {len(rows)} bands: the criteria are "
                      "judged against the same yardstick."]
        lines.append("")
    for label in ("model", "model, decoded", "model, served"):
        bands = [r for r in tables.get(label, []) if "–" in r.label]
        if bands:
            met = sum(_judged(r, real) == "yes" for r in bands)
            lines += [f"{label}: bands meeting every criterion: {met} of {len(bands)}.", ""]
    if reports:
        lines += _rust_table(reports)
    if plot:
        lines += [f"![step tempo against music tempo]({plot})", ""]
    return "\n".join(lines)


def plot_steps(tables: dict[str, list[BandRow]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    grid = np.arange(50, 211)
    rule = [dance_tempo(m) if 50 <= m <= 400 else np.nan for m in grid]
    ax.plot(grid, rule, color="black", lw=1, label="rule: pairing.dance_tempo")
    for label, marker in (("real", "s"), ("model", "o"), ("no music", "x")):
        points = [p for row in tables.get(label, []) for p in row.steps]
        if label == "real":  # the takes dance their own tempo: plotted at it
            points = [(step, step) for _, step in points]
        if points:
            music, step = zip(*points)
            ax.scatter(music, step, s=10, marker=marker, alpha=0.6, label=label)
    ax.set(xlabel="music tempo (bpm)", ylabel="step tempo of 5-s clips (bpm)", xlim=(50, 210), ylim=(60, 250))
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    import argparse
    import tempfile

    from .sampler import ModelDir

    parser = argparse.ArgumentParser(prog="python -m duodance_train.tempo_sweep", description=__doc__.split("\n")[0])
    parser.add_argument("model", type=Path)
    parser.add_argument("--quick", action="store_true", help="one source, two tempi, 2 DDIM steps (for tests)")
    parser.add_argument("--steps", type=int, default=None, help="DDIM steps (default: the manifest's)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--binary", type=Path, default=audio_cli.DEFAULT_BINARY)
    parser.add_argument("--out", type=Path, default=None, help="report (default: docs/eval/tempo-sweep-NAME.md)")
    parser.add_argument("--cleanup", action="store_true",
                        help="also score the guided dances as the service serves them: after its beat sync and contact "
                             "clean-up (`duodance cleanup --beats`)")
    parser.add_argument("--dataset", type=Path, default=DATASET_PATH,
                        help="the built dataset, for the real motion's row per band (skipped with --quick)")
    args = parser.parse_args(argv)
    repo = Path(__file__).resolve().parents[3]
    try:
        model = ModelDir.open(args.model, threads=args.threads)
    except (OSError, KeyError, ValueError) as exc:
        print(f"error: cannot open {args.model}: {exc}", file=sys.stderr)
        return 1
    name = model.manifest.get("name", args.model.name)
    out = args.out or repo / "docs" / "eval" / f"tempo-sweep-{name}.md"
    steps = 2 if args.quick else (args.steps or int(model.manifest["sampler"]["steps"]))
    guidance = float(model.manifest["sampler"]["guidance"])
    try:
        real_pairs = None if args.quick else load_dataset(args.dataset).pairs
    except DatasetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    try:
        with tempfile.TemporaryDirectory() as workdir:
            if args.quick:
                songs = sweep_songs(model.manifest["features"]["set"], Path(workdir), args.binary, tempos=(90, 120),
                                    sources=SWEEP_SOURCES[:1], seconds=10.0, extras=False)
            else:
                songs = sweep_songs(model.manifest["features"]["set"], Path(workdir), args.binary)
            cleanup = (lambda motion, song: audio_cli.cleanup(motion, args.model / "skeleton.json", Path(workdir),
                                                              args.binary, song.music_beats_s)
                       ) if args.cleanup else None
            tables, reports = run_sweep(model, songs, steps, guidance, no_music=not args.quick,
                                        progress=lambda line: print(line, file=sys.stderr, flush=True),
                                        cleanup=cleanup, real_pairs=real_pairs)
    except (EvaluationError, audio_cli.AudioCliError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    out.parent.mkdir(parents=True, exist_ok=True)
    plot = out.with_suffix(".png")
    plot_steps(tables, plot)
    command = "python -m duodance_train.tempo_sweep " + " ".join(argv if argv is not None else sys.argv[1:])
    out.write_text(report_text(name, tables, command, plot.name, reports))
    out.with_suffix(".json").write_text(json.dumps(shortfalls(tables), indent=1, ensure_ascii=False) + "\n")
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
