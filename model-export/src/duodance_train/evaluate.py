"""One command that measures a model honestly and writes ``EVALUATION.md`` (issue 7, item 5).

    python -m duodance_train.evaluate ../server/models/salsa-mel            # full (~10 min)
    python -m duodance_train.evaluate ../server/models/salsa-mel --quick    # seconds, for tests

What it does:
1. **Real motion** — the dataset's held-out test takes (real motion on the music the data
   pipeline paired it with) are the ceiling of every metric; its training takes are the reference
   set of FID (so the ground-truth FID row is "test vs train", as in the thesis).
2. **Generation** — the model dances (through the reference sampler, i.e. the exported ONNX graph
   in onnxruntime) to (a) the test takes' music and (b) music it never heard: synthesised songs at
   tempos inside and between the training tempos (90–180 bpm, seeds not used in training) and
   real test-split tracks. Controls: no music (guidance 0 = the unconditional row only: the learned
   null audio, ``audio_mask = 0``), the manifest's guidance and variants of it, and shuffled music
   (every clip scored against another clip's music).
3. **Scores** — every row is cut into 5-second clips and scored by the same code
   (:mod:`metrics`, :mod:`motion_tempo`); the report puts the real-motion row beside each model row.

The scoring half (:class:`Performance` → :class:`RowScores`) needs no model and is what the tests
exercise on synthetic and real motion.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from . import metrics
from . import motion_tempo as tempo
from .constants import DIMS_PER_DANCER, FPS, PAIR_DIMS, WINDOW_FRAMES
from .representation import canonicalize, positions_of
from .sampler import ModelDir, sample_song, seeded_noise, window_count

CLIP_FRAMES = WINDOW_FRAMES  # 5 s: the judged unit of tempo following (issue 7)
BOOTSTRAP_RESAMPLES = 2000


class EvaluationError(ValueError):
    """Inputs the evaluation cannot score (too short, no beats, missing model files…)."""


@dataclass(frozen=True)
class Performance:
    """A couple dancing to one piece of music.

    motion: [T, 524] world motion (lead | follow, metres, 30 fps);
    beats_s: the music's beat times in seconds from the motion's frame 0;
    source: which music set it belongs to (e.g. "test-take music", "unseen synthetic")."""

    name: str
    motion: np.ndarray
    beats_s: np.ndarray
    source: str


@dataclass(frozen=True)
class Clip:
    """5 s of a performance. couple: [2, 150, 22, 3]; beat_frames: music beats in clip frames."""

    performance: str
    start_frame: int
    couple: np.ndarray
    beat_frames: np.ndarray

    @property
    def music_bpm(self) -> float:
        """The music's tempo in this clip: from the median beat interval (drifting tracks too)."""
        return 60.0 * FPS / float(np.median(np.diff(self.beat_frames)))


def couple_positions(motion: np.ndarray) -> np.ndarray:
    """[T, 524] → [2, T, 22, 3] (lead, follow) joint positions."""
    motion = np.asarray(motion)
    if motion.ndim != 2 or motion.shape[1] != PAIR_DIMS:
        raise EvaluationError(f"motion must be [T, {PAIR_DIMS}], got {motion.shape}")
    return np.stack([positions_of(motion[:, :DIMS_PER_DANCER]),
                     positions_of(motion[:, DIMS_PER_DANCER:])]).astype(np.float64)


def cut_clips(performance: Performance, clip_frames: int = CLIP_FRAMES) -> list[Clip]:
    """Non-overlapping clips of ``clip_frames``; a clip with fewer than 3 music beats (a pause in
    the music) is skipped, since its tempo and beat phases are undefined."""
    couple = couple_positions(performance.motion)
    beat_frames = np.asarray(performance.beats_s, dtype=np.float64) * FPS
    clips = []
    for start in range(0, couple.shape[1] - clip_frames + 1, clip_frames):
        inside = beat_frames[(beat_frames >= start) & (beat_frames < start + clip_frames)] - start
        if inside.size >= 3:
            clips.append(Clip(performance.name, start, couple[:, start:start + clip_frames], inside))
    return clips


# ---------------------------------------------------------------------------------------------
# Feature sets of clips
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ClipFeatures:
    """Per-dancer Bailando features (both dancers pooled as samples) and per-couple duet features.

    kinetic: [2N, 66]; geometric: [2N, 32]; duet: [N, 100]."""

    kinetic: np.ndarray
    geometric: np.ndarray
    duet: np.ndarray

    @staticmethod
    def of(clips: list[Clip]) -> "ClipFeatures":
        if len(clips) < 2:
            raise EvaluationError(f"a feature set needs at least 2 clips, got {len(clips)}")
        dancers = [dancer for clip in clips for dancer in clip.couple]
        return ClipFeatures(
            kinetic=np.stack([metrics.kinetic_features(d) for d in dancers]),
            geometric=np.stack([metrics.geometric_features(d) for d in dancers]),
            duet=np.stack([metrics.duet_features(clip.couple) for clip in clips]),
        )


# ---------------------------------------------------------------------------------------------
# One row of the report
# ---------------------------------------------------------------------------------------------

@dataclass
class RowScores:
    """Every per-row number of EVALUATION.md (units in the report's legend)."""

    label: str
    clips: int
    fid_k: float
    fid_g: float
    div_k: float
    div_g: float
    fid_cd: float
    div_cd: float
    bas: float
    bed: float
    pfc: float
    acceleration: float  # m/s²
    penetration_pct: float
    hand_contact_pct: float
    foot_skating_pct: float
    tempo_fraction: float
    tempo_fraction_shuffled: float
    tempo_gap: tempo.Interval
    plv: float
    plv_shuffled: float
    plv_gap: tempo.Interval
    # Per clip: (music bpm, motion bpm), for the tempo plot.
    tempo_pairs: list[tuple[float, float]] = field(default_factory=list, repr=False)

    def as_dict(self) -> dict:
        return asdict(self)


def score_row(label: str, clips: list[Clip], reference: ClipFeatures,
              shuffle_seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES) -> RowScores:
    """Scores a set of clips against the reference (training) features."""
    features = ClipFeatures.of(clips)
    kinetic = metrics.distribution_scores(reference.kinetic, features.kinetic)
    geometric = metrics.distribution_scores(reference.geometric, features.geometric)
    duet = metrics.distribution_scores(reference.duet, features.duet)

    matched = [tempo.clip_rhythm(c.couple, c.beat_frames, c.music_bpm) for c in clips]
    order = tempo.derangement(len(clips), seed=shuffle_seed)
    shuffled = [tempo.clip_rhythm(c.couple, clips[j].beat_frames, clips[j].music_bpm)
                for c, j in zip(clips, order)]

    def per_dancer_mean(function) -> float:
        return float(np.mean([function(dancer) for clip in clips for dancer in clip.couple]))

    bas = float(np.mean([metrics.beat_align_score(clip.beat_frames,
                                                  metrics.kinematic_velocity_minima(dancer))
                         for clip in clips for dancer in clip.couple]))
    return RowScores(
        label=label,
        clips=len(clips),
        fid_k=kinetic.fid, fid_g=geometric.fid, div_k=kinetic.diversity, div_g=geometric.diversity,
        fid_cd=duet.fid, div_cd=duet.diversity,
        bas=bas,
        bed=float(np.mean([metrics.beat_echo_degree(c.couple) for c in clips])),
        pfc=per_dancer_mean(metrics.physical_foot_contact),
        acceleration=float(np.mean([metrics.mean_joint_acceleration(c.couple) for c in clips])),
        penetration_pct=float(np.mean([metrics.cross_penetration_percent(c.couple) for c in clips])),
        hand_contact_pct=float(np.mean([metrics.hand_contact_percent(c.couple) for c in clips])),
        foot_skating_pct=per_dancer_mean(metrics.foot_skating_percent),
        tempo_fraction=tempo.tempo_fraction(matched),
        tempo_fraction_shuffled=tempo.tempo_fraction(shuffled),
        tempo_gap=tempo.paired_bootstrap_difference(matched, shuffled, tempo.tempo_fraction,
                                                    resamples, seed=shuffle_seed),
        plv=tempo.pooled_plv(matched),
        plv_shuffled=tempo.pooled_plv(shuffled),
        plv_gap=tempo.paired_bootstrap_difference(matched, shuffled, tempo.pooled_plv,
                                                  resamples, seed=shuffle_seed),
        tempo_pairs=[(r.music_bpm, r.motion_bpm) for r in matched],
    )


# ---------------------------------------------------------------------------------------------
# Scores across rows: does the audio steer the motion, how varied are samples
# ---------------------------------------------------------------------------------------------

def mean_joint_distance(motion_a: np.ndarray, motion_b: np.ndarray) -> float:
    """Mean per-joint distance (metres) between two pair motions [T, 524] after putting each in
    its canonical frame (docs/contracts.md §3: the lead's pelvis at the origin facing +Z at frame 0),
    over frames, joints and both dancers — the thesis' conditioning test."""
    if motion_a.shape != motion_b.shape:
        raise EvaluationError(f"motions differ in shape: {motion_a.shape} vs {motion_b.shape}")
    a = couple_positions(canonicalize(np.asarray(motion_a, np.float64)))
    b = couple_positions(canonicalize(np.asarray(motion_b, np.float64)))
    return float(np.linalg.norm(a - b, axis=-1).mean())


def clip_multimodality(samples_per_condition: list[list[Clip]], reference: ClipFeatures
                       ) -> tuple[float, float]:
    """(MM_k, MM_g): mean distance between clips generated for the same music from different
    noise, on reference-normalised kinetic / geometric features (both dancers concatenated)."""
    if not samples_per_condition or min(len(s) for s in samples_per_condition) < 2:
        raise EvaluationError("multimodality needs ≥ 2 samples for every condition")
    results = []
    for extract, ref in ((metrics.kinetic_features, reference.kinetic),
                         (metrics.geometric_features, reference.geometric)):
        raw = np.stack([np.stack([np.stack([extract(d) for d in clip.couple]) for clip in samples])
                        for samples in samples_per_condition])  # [C, S, 2, D]
        conditions, samples, dancers, dims = raw.shape
        normalised = metrics.normalize_by_reference(ref, raw.reshape(-1, dims))[1]
        results.append(metrics.multimodality(normalised.reshape(conditions, samples, -1)))
    return results[0], results[1]


# ---------------------------------------------------------------------------------------------
# Generation
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Song:
    """Music the model dances to.

    features: [F, A] raw features of the model's feature set (as ``duodance features`` writes);
    beats_s: beat times, seconds; real_motion: [F, 524] the real couple on this music (test takes
    only, else None)."""

    name: str
    source: str
    features: np.ndarray
    beats_s: np.ndarray
    real_motion: np.ndarray | None = None


@dataclass(frozen=True)
class Settings:
    """How much to generate. The headline guidance is the first of ``guidances``; 0 is the
    no-music control (only the unconditional row counts: the learned null audio)."""

    steps: int
    guidances: tuple[float, ...]
    seeds: int  # samples per song at the headline guidance (≥ 2 gives multimodality)
    song_seconds: float  # each song is cut to this length before generation

    def __post_init__(self):
        if self.steps < 1 or self.seeds < 1 or self.song_seconds * FPS < CLIP_FRAMES:
            raise EvaluationError(f"bad settings: {self}")


def generate(model: ModelDir, song: Song, seed: int, guidance: float, steps: int) -> np.ndarray:
    """The model's world motion [F, 524] for a song, from seeded noise (the same seed gives the
    same initial noise whatever the guidance, which the conditioning test relies on)."""
    eta = float(model.manifest["sampler"]["eta"])
    noise, step_noise = seeded_noise(seed, window_count(len(song.features)), steps, eta)
    result = sample_song(model.denoise, song.features, model.normalizer, model.alphas_cumprod,
                         steps=steps, guidance=guidance, eta=eta, noise=noise,
                         step_noise=step_noise)
    return result.motion


# ---------------------------------------------------------------------------------------------
# The evaluation
# ---------------------------------------------------------------------------------------------

REAL_LABEL = "real motion (test takes, their music)"
NO_MUSIC_GUIDANCE = 0.0


def row_label(guidance: float) -> str:
    if guidance == NO_MUSIC_GUIDANCE:
        return "model, no music (audio_mask = 0)"
    return f"model, guidance {guidance:g}"


@dataclass
class Conditioning:
    """The thesis' test: how far the audio moves the motion, against how far the noise does.

    with_vs_without_m: same noise, headline guidance vs no music (mean per-joint distance, m);
    seed_to_seed_m: same music, headline guidance, two noises (the scale of "different")."""

    with_vs_without_m: float
    seed_to_seed_m: float | None


@dataclass
class EvaluationResult:
    model_name: str
    manifest: dict
    settings: Settings
    # Music set ("test-take music", "unseen music", "all") → rows, the real-motion row first.
    tables: dict[str, list[RowScores]]
    multimodality: tuple[float, float] | None
    conditioning: Conditioning
    songs: list[Song]
    generated: dict[tuple[str, float, int], np.ndarray]  # (song, guidance, seed) → [F, 524]
    seconds: float


def _trim(song: Song, seconds: float) -> Song:
    frames = min(len(song.features), int(round(seconds * FPS)) + 1)
    real = song.real_motion[:frames] if song.real_motion is not None else None
    return Song(song.name, song.source, song.features[:frames],
                song.beats_s[song.beats_s < frames / FPS], real)


def run_evaluation(model: ModelDir, songs: list[Song], reference_clips: list[Clip],
                   settings: Settings, progress=print) -> EvaluationResult:
    """Generates every (song, guidance, seed) and scores every row against the reference clips.

    songs: each with ``source``; songs carrying ``real_motion`` give the real-motion row.
    reference_clips: real training clips (the FID reference)."""
    import time

    started = time.perf_counter()
    songs = [_trim(s, settings.song_seconds) for s in songs]
    real_songs = [s for s in songs if s.real_motion is not None]
    if not real_songs:
        raise EvaluationError("no song carries real motion: the ground-truth row needs test takes")
    reference = ClipFeatures.of(reference_clips)
    headline = settings.guidances[0]

    generated: dict[tuple[str, float, int], np.ndarray] = {}
    jobs = [(s, g, 0) for s in songs for g in settings.guidances]
    jobs += [(s, headline, seed) for s in songs for seed in range(1, settings.seeds)]
    for index, (song, guidance, seed) in enumerate(jobs, 1):
        t0 = time.perf_counter()
        generated[(song.name, guidance, seed)] = generate(model, song, seed, guidance, settings.steps)
        progress(f"[{index}/{len(jobs)}] {song.name} guidance {guidance:g} seed {seed}: "
                 f"{time.perf_counter() - t0:.1f} s")

    def clips_of(selected: list[Song], guidance: float | None, seed: int = 0) -> list[Clip]:
        out = []
        for s in selected:
            motion = s.real_motion if guidance is None else generated[(s.name, guidance, seed)]
            out += cut_clips(Performance(s.name, motion, s.beats_s, s.source))
        return out

    real_row = score_row(REAL_LABEL, clips_of(real_songs, None), reference)
    sources = sorted({s.source for s in songs})
    groups = {source: [s for s in songs if s.source == source] for source in sources}
    if len(sources) > 1:
        groups["all music"] = songs
    tables = {}
    for name, selected in groups.items():
        rows = [real_row]
        for guidance in settings.guidances:
            rows.append(score_row(row_label(guidance), clips_of(selected, guidance), reference))
        tables[name] = rows

    mm = None
    if settings.seeds >= 2:
        per_condition: dict[tuple[str, int], list[Clip]] = {}
        for seed in range(settings.seeds):
            for clip in clips_of(songs, headline, seed):
                per_condition.setdefault((clip.performance, clip.start_frame), []).append(clip)
        mm = clip_multimodality(list(per_condition.values()), reference)

    with_without = []
    seed_to_seed = []
    for s in songs:
        if NO_MUSIC_GUIDANCE in settings.guidances and headline != NO_MUSIC_GUIDANCE:
            with_without.append(mean_joint_distance(generated[(s.name, headline, 0)],
                                                    generated[(s.name, NO_MUSIC_GUIDANCE, 0)]))
        if settings.seeds >= 2:
            seed_to_seed.append(mean_joint_distance(generated[(s.name, headline, 0)],
                                                    generated[(s.name, headline, 1)]))
    conditioning = Conditioning(float(np.mean(with_without)) if with_without else float("nan"),
                                float(np.mean(seed_to_seed)) if seed_to_seed else None)
    return EvaluationResult(model.manifest.get("name", "?"), model.manifest, settings, tables, mm,
                            conditioning, songs, generated, time.perf_counter() - started)


# ---------------------------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Criterion:
    """One line of issue 7's "How it is judged", checked against the numbers."""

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


def criteria(result: EvaluationResult) -> list[Criterion]:
    """Issue 7's pass/fail list on the pooled table (all music) at the headline guidance."""
    table = result.tables.get("all music") or next(iter(result.tables.values()))
    real, model = table[0], table[1]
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
                  f"{model.acceleration:.1f} m/s² = {model.acceleration / real.acceleration:.2f}× real",
                  model.acceleration <= 1.5 * real.acceleration),
        Criterion("FID_k", "≤ 2× ground truth (test vs train)",
                  f"{model.fid_k:.1f} vs {real.fid_k:.1f}", model.fid_k <= 2 * real.fid_k),
        Criterion("FID_g", "≤ 2× ground truth (test vs train)",
                  f"{model.fid_g:.1f} vs {real.fid_g:.1f}", model.fid_g <= 2 * real.fid_g),
        Criterion("hand contact", "within 25% of ground truth",
                  f"{model.hand_contact_pct:.1f}% vs {real.hand_contact_pct:.1f}%",
                  abs(model.hand_contact_pct - real.hand_contact_pct)
                  <= 0.25 * real.hand_contact_pct),
        Criterion("cross-penetration", "≤ ground truth + 1 point",
                  f"{model.penetration_pct:.1f}% vs {real.penetration_pct:.1f}%",
                  model.penetration_pct <= real.penetration_pct + 1.0),
    ]
    return out


def _rhythm_table(rows: list[RowScores]) -> list[str]:
    lines = ["| row | clips | tempo within 5% | shuffled | matched − shuffled [95% CI] | PLV | "
             "shuffled | matched − shuffled [95% CI] | BAS | accel m/s² |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.label} | {r.clips} | {r.tempo_fraction:.2f} | "
                     f"{r.tempo_fraction_shuffled:.2f} | {_interval(r.tempo_gap)} | {r.plv:.3f} | "
                     f"{r.plv_shuffled:.3f} | {_interval(r.plv_gap)} | {r.bas:.3f} | "
                     f"{r.acceleration:.1f} |")
    return lines


def _quality_table(rows: list[RowScores]) -> list[str]:
    lines = ["| row | FID_k↓ | FID_g↓ | Div_k | Div_g | FID_cd↓ | Div_cd | PFC↓ | BED | "
             "hand contact % | penetration % | foot skating % |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.label} | {r.fid_k:.1f} | {r.fid_g:.1f} | {r.div_k:.2f} | "
                     f"{r.div_g:.2f} | {r.fid_cd:.1f} | {r.div_cd:.2f} | {r.pfc:.2f} | "
                     f"{r.bed:.3f} | {r.hand_contact_pct:.1f} | {r.penetration_pct:.1f} | "
                     f"{r.foot_skating_pct:.1f} |")
    return lines


def write_report(result: EvaluationResult, out_md, plots_dir, command: str, commit: str,
                 machine: str) -> None:
    """EVALUATION.md (every number from ``result``) and its plots under ``plots_dir``."""
    from pathlib import Path

    out_md, plots_dir = Path(out_md), Path(plots_dir)
    plots_dir.mkdir(parents=True, exist_ok=True)
    plot_tempo(result, plots_dir / "tempo.png")
    plot_frames(result, plots_dir / "frames.png")
    relative = lambda p: Path(p).resolve().relative_to(out_md.parent.resolve()).as_posix()  # noqa: E731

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
        f"{sampler.get('eta', '?')}, guidances {', '.join(f'{g:g}' for g in s.guidances)}; "
        f"{s.seeds} seed(s) per song; songs cut to {s.song_seconds:g} s, scored in 5-s clips",
        f"- songs: " + ", ".join(f"{sum(1 for x in result.songs if x.source == src)} {src}"
                                 for src in sorted({x.source for x in result.songs})),
        f"- wall time {result.seconds / 60:.1f} min on {machine}",
        "",
        "## Judged criteria (issue 7), all music pooled, headline guidance",
        "",
        "| criterion | target | measured | met |",
        "|---|---|---|---|",
    ]
    for c in criteria(result):
        lines.append(f"| {c.name} | {c.target} | {c.measured} | {'yes' if c.met else '**no**'} |")
    shortfalls = [c for c in criteria(result) if not c.met]
    lines += ["", "## Where the model falls short", ""]
    if shortfalls:
        lines += [f"- **{c.name}**: {c.measured}; target {c.target}." for c in shortfalls]
    else:
        lines.append("- Every judged criterion is met on this run (small clip counts: see the intervals).")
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
        "- PLV: phase-locking value of foot landings (ankle speed falling below 0.35 m/s after a swing "
        "above 0.7 m/s) to the music's beats, pooled over clips.",
        "- BAS (Bailando beat-align score): reported, not judged — jittery motion inflates it.",
        "- FID_k/FID_g/Div (Bailando kinetic / geometric features, per dancer), FID_cd/Div_cd (Duolando "
        "duet distance matrix), PFC (EDGE, Y-up), BED (Duolando beat echo), foot skating (Duolando), "
        "penetration (a joint within 1 cm of a partner's bone), hand contact (wrists within 15 cm): "
        "see `metrics.py` for each definition and its source.",
        "- Acceleration: mean joint acceleration magnitude, m/s².",
        "",
    ]
    out_md.write_text("\n".join(lines))


def plot_tempo(result: EvaluationResult, path) -> None:
    """Per-clip dominant step tempo against the music's tempo, real vs headline vs no music."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = result.tables.get("all music") or next(iter(result.tables.values()))
    fig, ax = plt.subplots(figsize=(6.5, 5))
    grid = np.linspace(80, 240, 2)
    for octave in tempo.TEMPO_OCTAVES:
        ax.fill_between(grid, grid * octave * (1 - tempo.TEMPO_TOLERANCE),
                        grid * octave * (1 + tempo.TEMPO_TOLERANCE), color="0.9", zorder=0)
    markers = ["o", "s", "^", "v", "x", "+"]
    for row, marker in zip(table, markers):
        pairs = np.array(row.tempo_pairs)
        if pairs.size:
            ax.scatter(pairs[:, 0], pairs[:, 1], s=18, marker=marker,
                       label=f"{row.label} ({row.tempo_fraction:.2f})", alpha=0.75)
    ax.set_xlim(80, 200)
    ax.set_ylim(tempo.TEMPO_SEARCH_MIN_BPM, tempo.TEMPO_SEARCH_MAX_BPM)
    ax.set_xlabel("music tempo of the clip (bpm)")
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

    from .constants import PARENTS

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
