"""One command that measures a model honestly and writes ``EVALUATION.md``.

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
from typing import TYPE_CHECKING

import numpy as np

from . import memorisation, metrics
from . import motion_tempo as tempo
from .constants import DIMS_PER_DANCER, FPS, PAIR_DIMS, WINDOW_FRAMES
from .representation import canonicalize, positions_of
from .sampler import EarlyGuidance, ModelDir, sample_song, seeded_noise, window_count

if TYPE_CHECKING:
    from .dataset import Dataset

CLIP_FRAMES = WINDOW_FRAMES  # 5 s: the judged unit of tempo following (one sampler window)
BOOTSTRAP_RESAMPLES = 2000


class EvaluationError(ValueError):
    """Inputs the evaluation cannot score (too short, no beats, missing model files…)."""


@dataclass(frozen=True)
class Performance:
    """A couple dancing to one piece of music.

    motion: [T, 524] world motion (lead | follow, metres, 30 fps);
    beats_s: the beats the couple should step on, seconds from the motion's frame 0: the music's
    beats, with midpoints added or every second one dropped where the data pipeline dances that
    tempo at double or half time (:func:`dance_beats_for`, the dataset's ``dance_beats_s``);
    source: which music set it belongs to (e.g. "held-out takes' music (synthetic)")."""

    name: str
    motion: np.ndarray
    beats_s: np.ndarray
    source: str


@dataclass(frozen=True)
class Clip:
    """5 s of a performance. couple: [2, 150, 22, 3]; beat_frames: its dance beats in clip frames."""

    performance: str
    start_frame: int
    couple: np.ndarray
    beat_frames: np.ndarray

    @property
    def music_bpm(self) -> float:
        """The dance tempo of this clip (bpm) from its median beat interval (drifting tracks too)."""
        return 60.0 * FPS / float(np.median(np.diff(self.beat_frames)))


def couple_positions(motion: np.ndarray) -> np.ndarray:
    """[T, 524] → [2, T, 22, 3] (lead, follow) joint positions."""
    motion = np.asarray(motion)
    if motion.ndim != 2 or motion.shape[1] != PAIR_DIMS:
        raise EvaluationError(f"motion must be [T, {PAIR_DIMS}], got {motion.shape}")
    return np.stack([positions_of(motion[:, :DIMS_PER_DANCER]),
                     positions_of(motion[:, DIMS_PER_DANCER:])]).astype(np.float64)


def cut_clips(performance: Performance, clip_frames: int = CLIP_FRAMES) -> list[Clip]:
    """Non-overlapping clips of ``clip_frames``; a clip with fewer than 3 beats (a pause in the
    music) is skipped, since its tempo and beat phases are undefined."""
    return cut_couple(performance.name, couple_positions(performance.motion), performance.beats_s, clip_frames)


def cut_couple(name: str, couple: np.ndarray, beats_s: np.ndarray, clip_frames: int = CLIP_FRAMES) -> list[Clip]:
    """:func:`cut_clips` of joint positions ``couple`` [2, T, 22, 3] and their music's beats (s)."""
    beat_frames = np.asarray(beats_s, dtype=np.float64) * FPS
    clips = []
    for start in range(0, couple.shape[1] - clip_frames + 1, clip_frames):
        inside = beat_frames[(beat_frames >= start) & (beat_frames < start + clip_frames)] - start
        if inside.size >= 3:
            clips.append(Clip(name, start, couple[:, start:start + clip_frames], inside))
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
    # Per clip: (performance, dance bpm of the music, detected step bpm), for the tempo plot/table.
    clip_tempi: list[tuple[str, float, float]] = field(default_factory=list, repr=False)
    # The geometric features that make FID_g: (feature, share of the diagonal terms, fraction of
    # frames holding it in the reference, in this row), the LEADING_FID_G_FEATURES largest.
    fid_g_leading: list[tuple[str, float, float, float]] = field(default_factory=list, repr=False)

    def as_dict(self) -> dict:
        return asdict(self)


LEADING_FID_G_FEATURES = 3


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

    fid_g_leading = [(metrics.GEOMETRIC_FEATURE_NAMES[dim], share, float(reference.geometric[:, dim].mean()),
                      float(features.geometric[:, dim].mean()))
                     for dim, share in metrics.frechet_diagonal_shares(reference.geometric, features.geometric)
                     [:LEADING_FID_G_FEATURES]]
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
        clip_tempi=[(c.performance, r.music_bpm, r.motion_bpm) for c, r in zip(clips, matched)],
        fid_g_leading=fid_g_leading,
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
    beats_s: its dance beats, seconds (see :class:`Performance`); real_motion: [F, 524] the real
    couple on this music (held-out takes only, else None)."""

    name: str
    source: str
    features: np.ndarray
    beats_s: np.ndarray
    real_motion: np.ndarray | None = None


NOISES_PER_SONG = 1_000  # noise seeds of song i: i · NOISES_PER_SONG + seed, seed < NOISES_PER_SONG


@dataclass(frozen=True)
class Settings:
    """How much to generate. The headline guidance is the first of ``guidances``; 0 is the
    no-music control (only the unconditional row counts: the learned null audio)."""

    steps: int
    guidances: tuple[float, ...]
    seeds: int  # samples per song at the headline guidance (≥ 2 gives multimodality)
    song_seconds: float  # each song is cut to this length before generation
    # first noise of every song: choosing between models (weights, guidance) on noises ≥ the
    # seeds of the reported run keeps the reported numbers from being the draw the choice was made on
    noise_offset: int = 0

    def __post_init__(self):
        if (self.steps < 1 or self.noise_offset < 0 or not 1 <= self.seeds <= NOISES_PER_SONG - self.noise_offset
                or self.song_seconds * FPS < CLIP_FRAMES):
            raise EvaluationError(f"bad settings: {self}")


def noise_seed_of(song_index: int, seed: int) -> int:
    """The noise seed of a song's `seed`-th sample. Every song gets its own noises: with one noise
    for all songs, the no-music rows would be a single motion repeated (same noise, no music) and
    every row's diversity would reflect one draw. The guidances of one (song, seed) share it, which
    the conditioning test (same noise, with vs without music) needs. `seed` < NOISES_PER_SONG
    (checked by Settings)."""
    return song_index * NOISES_PER_SONG + seed


def generate(model: ModelDir, song: Song, seed: int, guidance: float, steps: int) -> np.ndarray:
    """The model's world motion [F, 524] for a song, from seeded noise (the same seed gives the
    same initial noise whatever the guidance, which the conditioning test relies on). The
    manifest's own guidance is sampled with the manifest's schedule (its early guidance), as the
    server samples a request that names no guidance; every other weight is one weight throughout,
    so the controls (1: conditional rows only, 0: no music) stay what they say."""
    sampler_defaults = model.manifest["sampler"]
    eta = float(sampler_defaults["eta"])
    early = EarlyGuidance.from_manifest(sampler_defaults) if guidance == float(sampler_defaults["guidance"]) else None
    noise, step_noise = seeded_noise(seed, window_count(len(song.features)), steps, eta)
    result = sample_song(model.denoiser, song.features, model.normalizer, model.alphas_cumprod,
                         steps=steps, guidance=guidance, eta=eta, noise=noise,
                         step_noise=step_noise, early_guidance=early)
    return result.motion


# ---------------------------------------------------------------------------------------------
# The evaluation
# ---------------------------------------------------------------------------------------------

REAL_LABEL = "real motion (test takes, their music)"
HELD_OUT_TABLE = "held-out takes' music"
ALL_TABLE = "all music"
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
    """Everything the report shows; ``generated`` keeps the motions for the frames picture."""

    model_name: str
    manifest: dict
    settings: Settings
    # HELD_OUT_TABLE, each unseen Song.source, ALL_TABLE → rows, the real-motion row first.
    tables: dict[str, list[RowScores]]
    multimodality: tuple[float, float] | None
    conditioning: Conditioning
    songs: list[Song]
    generated: dict[tuple[str, float, int], np.ndarray]  # (song, guidance, seed) → [F, 524]
    seconds: float
    # With a clean-up (``--cleanup``): the model rows are scored on the cleaned dances, and these
    # are ``duodance cleanup``'s reports of the headline guidance's first seed, one per song.
    cleanup_reports: list[dict] = field(default_factory=list)
    # With a training-clip library: nearest-training-clip distances of the held-out real clips,
    # then of the headline guidance's and the no-music row's clips (memorisation.py).
    memorisation: list[memorisation.NearestClipScores] = field(default_factory=list)


def _trim(song: Song, seconds: float) -> Song:
    frames = min(len(song.features), int(round(seconds * FPS)) + 1)
    real = song.real_motion[:frames] if song.real_motion is not None else None
    return Song(song.name, song.source, song.features[:frames],
                song.beats_s[song.beats_s < frames / FPS], real)


def run_evaluation(model: ModelDir, songs: list[Song], reference_clips: list[Clip],
                   settings: Settings, progress=print, cleanup=None,
                   training_library: np.ndarray | None = None) -> EvaluationResult:
    """Generates every (song, guidance, seed) and scores every row against the reference clips.

    songs: each with ``source``; songs carrying ``real_motion`` give the real-motion row.
    reference_clips: real training clips (the FID reference).
    cleanup: None, or motion [F, 524] → (cleaned positions [2, F, 22, 3], report) (e.g.
    :func:`audio_cli.cleanup`): the model rows then score the cleaned dances.
    training_library: None, or :func:`memorisation.clip_library` of the training split: adds the
    memorisation check."""
    import time

    started = time.perf_counter()
    songs = [_trim(s, settings.song_seconds) for s in songs]
    real_songs = [s for s in songs if s.real_motion is not None]
    if not real_songs:
        raise EvaluationError("no song carries real motion: the ground-truth row needs test takes")
    reference = ClipFeatures.of(reference_clips)
    headline = settings.guidances[0]

    generated: dict[tuple[str, float, int], np.ndarray] = {}
    cleaned: dict[tuple[str, float, int], np.ndarray] = {}  # [2, F, 22, 3] joint positions
    reports: list[dict] = []
    jobs = [(i, g, 0) for i in range(len(songs)) for g in settings.guidances]
    jobs += [(i, headline, seed) for i in range(len(songs)) for seed in range(1, settings.seeds)]
    for index, (song_index, guidance, seed) in enumerate(jobs, 1):
        t0 = time.perf_counter()
        song = songs[song_index]
        noise_seed = noise_seed_of(song_index, settings.noise_offset + seed)
        generated[(song.name, guidance, seed)] = generate(model, song, noise_seed, guidance, settings.steps)
        if cleanup is not None:
            cleaned[(song.name, guidance, seed)], report = cleanup(generated[(song.name, guidance, seed)])
            if guidance == headline and seed == 0:
                reports.append(report)
        progress(f"[{index}/{len(jobs)}] {song.name} guidance {guidance:g} seed {seed}: "
                 f"{time.perf_counter() - t0:.1f} s")

    def clips_of(selected: list[Song], guidance: float | None, seed: int = 0) -> list[Clip]:
        out = []
        for s in selected:
            if guidance is not None and cleanup is not None:
                out += cut_couple(s.name, cleaned[(s.name, guidance, seed)], s.beats_s)
                continue
            motion = s.real_motion if guidance is None else generated[(s.name, guidance, seed)]
            out += cut_clips(Performance(s.name, motion, s.beats_s, s.source))
        return out

    real_row = score_row(REAL_LABEL, clips_of(real_songs, None), reference)
    # The held-out table scores the model on exactly the real row's songs (FID depends on the
    # sample count, so only this table compares like with like); the others add unseen music.
    groups = {HELD_OUT_TABLE: real_songs}
    unseen = [s for s in songs if s.real_motion is None]
    for source in sorted({s.source for s in unseen}):
        groups[source] = [s for s in unseen if s.source == source]
    if unseen:
        groups[ALL_TABLE] = songs
    tables = {}
    for name, selected in groups.items():
        rows = [real_row]
        for guidance in settings.guidances:
            clips = clips_of(selected, guidance)
            if len(clips) < 2:  # FID and the bootstrap need two clips
                progress(f"{name}: only {len(clips)} clip(s), no table")
                break
            rows.append(score_row(row_label(guidance), clips, reference))
        else:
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
    nearest = []
    if training_library is not None:
        def distances(clips: list[Clip]) -> np.ndarray:
            return np.array([memorisation.nearest_distance(c.couple, training_library) for c in clips])

        real_distances = distances(clips_of(real_songs, None))
        real_p10 = float(np.percentile(real_distances, 10))
        nearest.append(memorisation.score_nearest(REAL_LABEL, real_distances, real_p10))
        for guidance in dict.fromkeys((headline, NO_MUSIC_GUIDANCE)):
            if guidance in settings.guidances:
                nearest.append(memorisation.score_nearest(row_label(guidance), distances(clips_of(songs, guidance)),
                                                          real_p10))
        progress(f"memorisation check: {len(training_library)} training windows")
    return EvaluationResult(model.manifest.get("name", "?"), model.manifest, settings, tables, mm,
                            conditioning, songs, generated, time.perf_counter() - started, reports, nearest)


# ---------------------------------------------------------------------------------------------
# Songs: the held-out takes' music and music the model never heard
# ---------------------------------------------------------------------------------------------

# Unseen synthetic music: tempos below, inside and between the training tempos (90–180 bpm; the
# dataset's are 125–215 train, 132–207 test) and seeds outside the dataset's ranges (SEED_BASE in
# dataset.py: 1,000… train, 900,000… test), so no piece was heard in training or is a test pair.
UNSEEN_TEMPOS_BPM = (90.0, 108.0, 126.0, 144.0, 162.0, 180.0)
UNSEEN_SEED_BASE = 7_000_000


def held_out_songs(dataset: "Dataset", feature_set: str, max_songs: int,
                   min_seconds: float) -> list[Song]:
    """The test split's pairs (held-out takes on held-out music: synthetic pieces at tempos between
    the training tempos and real test tracks) of at least ``min_seconds``, real motion included,
    at most ``max_songs`` of them spread evenly over the split (source, then tempo order) so every
    tempo region is represented."""
    from .train import compose_features

    pairs = sorted((p for p in dataset.split("test") if len(p.motion) >= min_seconds * FPS),
                   key=lambda p: (p.source, p.tempo_bpm, p.take))
    if not pairs:
        raise EvaluationError(f"the dataset has no test pairs of {min_seconds:g} s or more")
    if not all(feature_set.split("+")[0] in p.features for p in pairs):
        raise EvaluationError("the dataset was built without features (--skip-features)")
    chosen = [pairs[i] for i in np.unique(np.linspace(0, len(pairs) - 1, max_songs).round().astype(int))]
    return [Song(f"take {p.take} on {p.audio} ({p.tempo_bpm:.0f} bpm)",
                 f"held-out takes' music ({p.source})", compose_features(p.features, feature_set),
                 np.asarray(p.dance_beats_s), np.asarray(p.motion, np.float64))
            for p in chosen]


def training_clips(dataset: "Dataset", max_clips: int, seed: int = 0) -> list[Clip]:
    """Up to ``max_clips`` real clips of the training split, drawn without replacement: the FID
    reference (ground truth = test vs train)."""
    clips = [clip for p in dataset.split("train")
             for clip in cut_clips(Performance(p.take, p.motion, p.dance_beats_s, "train"))]
    if len(clips) > max_clips:
        keep = np.random.default_rng(seed).choice(len(clips), size=max_clips, replace=False)
        clips = [clips[i] for i in sorted(keep)]
    return clips


def real_test_clips(dataset: "Dataset") -> list[Clip]:
    """Every clip of the test split's real (warped) motion against its dance beats."""
    return [clip for p in dataset.split("test")
            for clip in cut_clips(Performance(p.take, p.motion, p.dance_beats_s, "test"))]


def dance_beats_for(music_beats_s: np.ndarray) -> np.ndarray:
    """The beats a couple is expected to step on: the music's beats, with their midpoints added
    (double time) or every second one kept (half time) by the data pipeline's music-tempo →
    dance-tempo rule (:func:`pairing.dance_multiplier`). Without this, perfect double-time
    stepping on 90-bpm music would land half on beats and half between: PLV 0."""
    from .pairing import dance_beats, dance_multiplier, music_tempo

    return dance_beats(music_beats_s, None, dance_multiplier(music_tempo(music_beats_s)))[0]


def unseen_synthetic_songs(feature_set: str, seconds: float, workdir,
                           tempos: tuple[float, ...] = UNSEEN_TEMPOS_BPM,
                           binary=None) -> list[Song]:
    """Synthesised latin pieces (``synth_music``) at ``tempos``, features by the ``duodance``
    binary (default: the release build) on the rendered WAV, the front end of training and
    serving."""
    from pathlib import Path

    from . import audio_cli, synth_music

    songs = []
    for index, bpm in enumerate(tempos):
        piece = synth_music.synthesize(bpm, seconds, seed=UNSEEN_SEED_BASE + index)
        wav = Path(workdir) / f"unseen-{bpm:g}bpm.wav"
        synth_music.write_wav(wav, piece.samples)
        features = audio_cli.features(wav, feature_set, wav.with_suffix(".npy"),
                                      binary or audio_cli.DEFAULT_BINARY)
        songs.append(Song(f"synthetic {bpm:g} bpm (seed {UNSEEN_SEED_BASE + index})",
                          "unseen synthetic music", features,
                          dance_beats_for(piece.beats_s)))
    return songs


def cmu_take_clips(takes: list[str] | None = None) -> tuple[list[Clip], dict[str, float]]:
    """5-s clips of the raw CMU takes (not warped), each with its own kinematic beat grid
    (:func:`kinematic_beats.beat_grid` on the whole take: the grid the data pipeline warps music
    onto), and each take's tempo by performance name. Independent of the dataset build: the
    detectors' ceiling on untouched real motion."""
    from . import cmu_salsa, kinematic_beats

    clips, take_bpm = [], {}
    for take in takes or cmu_salsa.TAKES:
        pair, dancers = cmu_salsa.take_pair_motion(take)
        grid = kinematic_beats.beat_grid(dancers["lead"].positions, dancers["follow"].positions)
        name = f"take {take}"
        take_bpm[name] = grid.tempo_bpm
        clips += cut_clips(Performance(name, pair, grid.beat_frames / FPS, "cmu takes"))
    return clips, take_bpm


def detector_ceiling(clips: list[Clip], take_bpm: dict[str, float], seed: int = 0) -> dict:
    """The rhythm detectors on real clips: tempo fraction against each clip's local beat-grid
    tempo and against its take's tempo (a constant-tempo song, as the warped dataset pairs are),
    PLV against its own and shuffled beats, and the data pipeline's whole-take period estimator
    run per clip for comparison."""
    from . import kinematic_beats

    matched = [tempo.clip_rhythm(c.couple, c.beat_frames, c.music_bpm) for c in clips]
    order = tempo.derangement(len(clips), seed=seed)
    shuffled = [tempo.clip_rhythm(c.couple, clips[j].beat_frames, clips[j].music_bpm)
                for c, j in zip(clips, order)]
    take_estimator = {}
    for low, high in ((100.0, 200.0), (120.0, 240.0)):
        hits = [tempo.tempo_matches(60.0 * FPS / kinematic_beats.estimate_period(
            tempo.step_speed(c.couple), (low, high)), take_bpm[c.performance]) for c in clips]
        take_estimator[f"kinematic_beats.estimate_period {low:g}-{high:g} bpm"] = float(np.mean(hits))
    take_estimator["motion_tempo.dominant_step_tempo 80-240 bpm"] = float(np.mean(
        [tempo.tempo_matches(r.motion_bpm, take_bpm[c.performance]) for r, c in zip(matched, clips)]))
    return {
        "clips": len(clips),
        "tempo_fraction_vs_clip_grid_tempo": tempo.tempo_fraction(matched),
        "tempo_fraction_shuffled": tempo.tempo_fraction(shuffled),
        "tempo_fraction_vs_take_tempo_by_estimator": take_estimator,
        "plv": tempo.pooled_plv(matched),
        "plv_shuffled": tempo.pooled_plv(shuffled),
        "plv_gap": asdict(tempo.paired_bootstrap_difference(matched, shuffled, tempo.pooled_plv,
                                                            seed=seed)),
        "acceleration_m_s2": float(np.mean([metrics.mean_joint_acceleration(c.couple) for c in clips])),
        "hand_contact_pct": float(np.mean([metrics.hand_contact_percent(c.couple) for c in clips])),
        "penetration_pct": float(np.mean([metrics.cross_penetration_percent(c.couple) for c in clips])),
        "foot_skating_pct": float(np.mean([metrics.foot_skating_percent(d)
                                           for c in clips for d in c.couple])),
    }


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------

# --quick: the whole pipeline in seconds (2 songs, 2 DDIM steps): tests the plumbing, not the model.
QUICK = dict(steps=2, held_out_songs=2, unseen_tempos=(), seeds=2, song_seconds=10.0,
             reference_clips=100)
# Full: the 18 held-out pairs of 20 s or more (72 clips) + 6 unseen songs (24 clips), guidances
# manifest/1/0 and a second seed, at the manifest's DDIM steps (what the server samples): 17 min at
# 30 steps, 1 thread, beside a training run (benchmarks/evaluation.md). It was 6 pairs and 6 songs of 10 s (12 + 12 clips) until two noise
# draws of one model differed by more than the criteria's margins (FID_k 59 vs 79, tempo 0.46 vs 0.58, hand contact 11.5% vs 16.8%;
# benchmarks/inference.md, "How much one draw moves the numbers").
FULL = dict(steps=None, held_out_songs=18, unseen_tempos=UNSEEN_TEMPOS_BPM, seeds=2,
            song_seconds=20.0, reference_clips=400)


def _git_commit(repo) -> str:
    import subprocess

    def git(*args: str) -> str:
        done = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)
        return done.stdout.strip() if done.returncode == 0 else ""

    commit = git("rev-parse", "--short=12", "HEAD") or "unknown"
    return commit + (" + uncommitted changes" if git("status", "--porcelain") else "")


def _machine() -> str:
    import os
    import platform

    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return f"{os.cpu_count()}-core {platform.machine()} ({platform.node()}), load average {load} at the end"


def main(argv: list[str] | None = None) -> int:
    import argparse
    import json
    import sys
    import tempfile
    from pathlib import Path

    from .dataset import DEFAULT_OUT, DatasetError, load_dataset

    repo = Path(__file__).resolve().parents[3]
    parser = argparse.ArgumentParser(prog="python -m duodance_train.evaluate",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("model", nargs="?", type=Path, help="model directory (manifest.json and its two graphs)")
    parser.add_argument("--quick", action="store_true", help="2 songs, 2 DDIM steps: seconds, for tests")
    parser.add_argument("--detectors", action="store_true",
                        help="no model: the rhythm detectors on the raw CMU takes (the ceiling), as JSON")
    parser.add_argument("--dataset", type=Path, default=DEFAULT_OUT / "duodance-salsa-v1.npz")
    parser.add_argument("--steps", type=int,
                        help="DDIM steps (default: the manifest's; --quick 2)")
    parser.add_argument("--guidance", type=float, action="append",
                        help="guidance weights, repeatable; default: the manifest's, 1 and 0 (no music)")
    parser.add_argument("--seeds", type=int, help="noises per song at the headline guidance (≥ 2 for multimodality)")
    parser.add_argument("--noise-offset", type=int, default=0,
                        help="first noise seed per song (model selection on other noises than the report's)")
    parser.add_argument("--out", type=Path, default=repo / "EVALUATION.md")
    parser.add_argument("--plots", type=Path, default=repo / "docs" / "eval")
    parser.add_argument("--threads", type=int, default=2, help="onnxruntime intra-op threads")
    parser.add_argument("--binary", type=Path, default=None,
                        help="the duodance binary for the unseen music's features and --cleanup "
                             "(default: target/release/duodance)")
    parser.add_argument("--cleanup", action="store_true",
                        help="score the model rows after the service's contact clean-up (`duodance cleanup` on every "
                             "generated dance, with the model's skeleton.json); the report adds its measures")
    args = parser.parse_args(argv)

    if args.detectors:
        report = {"raw CMU takes vs their own beat grids": detector_ceiling(*cmu_take_clips())}
        if args.dataset.exists():
            dataset = load_dataset(args.dataset)
            clips = real_test_clips(dataset)
            reference = ClipFeatures.of(training_clips(dataset, FULL["reference_clips"]))
            row = asdict(score_row(REAL_LABEL, clips, reference))
            row.pop("clip_tempi")
            row.pop("fid_g_leading")
            report[f"{args.dataset.name} test pairs vs their dance beats"] = row
        print(json.dumps(report, indent=1, default=float))
        return 0
    if args.model is None:
        parser.error("a model directory is required (or --detectors)")
    plan = dict(QUICK if args.quick else FULL)
    try:
        model = ModelDir.open(args.model, threads=args.threads)
        dataset = load_dataset(args.dataset)
    except (OSError, KeyError, ValueError, DatasetError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    manifest_guidance = float(model.manifest["sampler"]["guidance"])
    default_guidances = (manifest_guidance, NO_MUSIC_GUIDANCE) if args.quick else (manifest_guidance, 1.0, NO_MUSIC_GUIDANCE)
    guidances = tuple(dict.fromkeys(args.guidance or default_guidances))
    # --quick's two steps (never more than the model's own default), else the model's default.
    model_steps = int(model.manifest["sampler"]["steps"])
    steps = args.steps or (min(plan["steps"], model_steps) if plan["steps"] else model_steps)
    settings = Settings(steps=steps, guidances=guidances,
                        seeds=args.seeds or plan["seeds"], song_seconds=plan["song_seconds"],
                        noise_offset=args.noise_offset)
    feature_set = model.manifest["features"]["set"]
    try:
        songs = held_out_songs(dataset, feature_set, plan["held_out_songs"], plan["song_seconds"])
        with tempfile.TemporaryDirectory() as workdir:
            songs += unseen_synthetic_songs(feature_set, plan["song_seconds"] + 1.0, workdir,
                                            plan["unseen_tempos"], args.binary)
        reference = training_clips(dataset, plan["reference_clips"])
        library = memorisation.clip_library(
            (couple_positions(p.motion) for p in dataset.split("train") if len(p.motion) >= CLIP_FRAMES),
            CLIP_FRAMES)
        with tempfile.TemporaryDirectory() as cleanup_dir:
            from . import audio_cli

            binary = args.binary or audio_cli.DEFAULT_BINARY
            cleanup = (lambda motion: audio_cli.cleanup(motion, args.model / "skeleton.json", Path(cleanup_dir), binary)
                       ) if args.cleanup else None
            result = run_evaluation(model, songs, reference, settings,
                                    progress=lambda line: print(line, file=sys.stderr, flush=True), cleanup=cleanup,
                                    training_library=library)
    except (EvaluationError, ValueError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    from .evaluation_report import write_report

    command = "python -m duodance_train.evaluate " + " ".join(argv if argv is not None else sys.argv[1:])
    write_report(result, args.out, args.plots, command, _git_commit(repo), _machine())
    print(f"wrote {args.out} ({result.seconds / 60:.1f} min)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
